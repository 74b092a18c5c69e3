//! `docs/commands.md`, the reference of every command and flag, is the
//! binary's own `--help`: this renders it, and the test keeps the file
//! the same (`PHYSICAL_AGENT_WRITE_DOCS=1` writes it again).

use clap::CommandFactory;

/// Every command's long help, as a markdown page.
fn commands_page() -> String {
    let mut root = crate::Cli::command();
    root.build();
    let mut page = String::from(
        "# Commands\n\n\
         Every command and flag of `physical-agent`, as its `--help` prints \
         them (this page is generated from the binary's own help: \
         `PHYSICAL_AGENT_WRITE_DOCS=1 cargo test -p physical-agent commands_doc` \
         writes it again; the test fails while it differs). The guide's \
         chapters say when to use each.\n",
    );
    add(&mut root, &mut page);
    page
}

fn add(cmd: &mut clap::Command, page: &mut String) {
    let name = cmd.get_bin_name().unwrap_or(cmd.get_name()).to_string();
    let help = cmd.render_long_help().to_string();
    let help: Vec<&str> = help.lines().map(str::trim_end).collect();
    page.push_str(&format!(
        "\n## `{name}`\n\n```text\n{}\n```\n",
        help.join("\n").trim_end()
    ));
    for sub in cmd.get_subcommands_mut() {
        if sub.get_name() != "help" {
            add(sub, page);
        }
    }
}

#[test]
fn the_commands_page_is_the_binarys_help() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/commands.md");
    let page = commands_page();
    if std::env::var_os("PHYSICAL_AGENT_WRITE_DOCS").is_some() {
        std::fs::write(&path, &page).unwrap();
    }
    let there = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        there == page,
        "docs/commands.md is not the binary's --help: run \
         PHYSICAL_AGENT_WRITE_DOCS=1 cargo test -p physical-agent commands_doc"
    );
    // Every flag of every command is on the page.
    fn flags(cmd: &clap::Command, out: &mut Vec<String>) {
        out.extend(
            cmd.get_arguments()
                .filter_map(|a| a.get_long())
                .map(|l| format!("--{l}")),
        );
        for sub in cmd.get_subcommands() {
            flags(sub, out);
        }
    }
    let mut all = Vec::new();
    flags(&crate::Cli::command(), &mut all);
    assert!(all.len() > 50, "{all:?}");
    for flag in all {
        assert!(page.contains(&flag), "{flag} is not on the commands page");
    }
}

/// Every `physical-agent SUBCOMMAND ... --flag` the README and the guide
/// show uses a flag that subcommand takes, so an example cannot go stale.
#[test]
fn the_guides_examples_use_only_flags_their_commands_take() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut files = vec![root.join("README.md")];
    for entry in std::fs::read_dir(root.join("docs")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "md") && !path.ends_with("commands.md") {
            files.push(path);
        }
    }
    let cli = crate::Cli::command();
    let mut checked = 0;
    for file in files {
        let text = std::fs::read_to_string(&file).unwrap().replace("\\\n", " ");
        for line in text.lines() {
            let Some(at) = line.find("physical-agent ") else {
                continue;
            };
            let words: Vec<&str> = line[at + "physical-agent ".len()..]
                .split_whitespace()
                .collect();
            // The deepest subcommand the line names.
            let mut cmd = &cli;
            let mut named = 0;
            while let Some(sub) = words.get(named).and_then(|w| cmd.find_subcommand(w)) {
                cmd = sub;
                named += 1;
            }
            if named == 0 {
                continue;
            }
            // Up to a comment or the next command.
            let args = words[named..]
                .iter()
                .take_while(|w| !w.starts_with('#') && !["|", "&&", ";"].contains(w));
            for word in args {
                let Some(flag) = word.strip_prefix("--") else {
                    continue;
                };
                let flag: String = flag
                    .chars()
                    .take_while(|c| c.is_ascii_alphanumeric() || *c == '-')
                    .collect();
                if flag.is_empty() || flag == "help" {
                    continue;
                }
                assert!(
                    cmd.get_arguments()
                        .any(|a| a.get_long() == Some(flag.as_str())),
                    "{}: `{}` takes no --{flag}: {line}",
                    file.display(),
                    cmd.get_bin_name().unwrap_or(cmd.get_name())
                );
                checked += 1;
            }
        }
    }
    assert!(checked > 50, "only {checked} flags found in the examples");
}
