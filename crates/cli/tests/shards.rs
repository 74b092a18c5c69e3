//! An experiment cut into shards (`--shard I/N`) and merged (`eval merge`)
//! gives what one unsharded run gives; shards that do not belong together
//! are refused.

use std::path::Path;
use std::process::{Command, Output};

mod common;
use common::{ok, results};

fn eval(data: &Path, out: &Path, extra: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_physical-agent"))
        .args(["eval", "exp1", "--tasks", "push_cube,pick_cube"])
        .args(["--methods", "single,iterative", "--episodes", "2"])
        .args(["--adapter-samples", "400", "--data"])
        .arg(data)
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .unwrap()
}

fn merge(out: &Path, shards: &[&Path]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_physical-agent"))
        .args(["eval", "merge", "--out"])
        .arg(out)
        .args(shards)
        .output()
        .unwrap()
}

fn refused(o: &Output) -> String {
    assert!(!o.status.success(), "accepted");
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn two_shards_merged_give_the_unsharded_results_and_strays_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let (whole, a, b, merged) = (
        dir.path().join("whole"),
        dir.path().join("a"),
        dir.path().join("b"),
        dir.path().join("merged"),
    );
    ok(&eval(&data, &whole, &[]));
    let first = eval(&data, &a, &["--shard", "0/2"]);
    ok(&first);
    let said = String::from_utf8_lossy(&first.stdout);
    assert!(
        said.contains("shard 0/2") && said.contains("eval merge"),
        "{said}"
    );
    // A shard writes its episodes, not the experiment's report.
    assert!(!a.join("results.json").exists());
    ok(&eval(&data, &b, &["--shard", "1/2"]));
    let episodes = |d: &Path| std::fs::read_dir(d.join("episodes")).unwrap().count();
    assert_eq!(episodes(&a) + episodes(&b), episodes(&whole));
    assert_eq!(episodes(&whole), 8);

    // One shard alone is missing the other's episodes.
    let e = refused(&merge(&merged, &[&a]));
    assert!(e.contains("4 of the experiment's 8 episodes"), "{e}");
    // The same shard twice.
    let e = refused(&merge(&merged, &[&a, &a]));
    assert!(e.contains("shard 0/2 is given twice"), "{e}");
    // A shard of another configuration.
    let other = dir.path().join("other");
    ok(&eval(&data, &other, &["--shard", "1/2", "--noise", "2"]));
    let e = refused(&merge(&merged, &[&a, &other]));
    assert!(
        e.contains("noise") && e.contains("different configurations"),
        "{e}"
    );
    // An episode in two shards: the unsharded run's folder holds all of them.
    let e = refused(&merge(&merged, &[&a, &whole]));
    assert!(e.contains("is in two shards"), "{e}");
    // Into one of the shards (it would lose its manifest).
    let e = refused(&merge(&a, &[&a, &b]));
    assert!(e.contains("is one of the shards"), "{e}");
    // Not an experiment's folder.
    let e = refused(&merge(&merged, &[&data]));
    assert!(e.contains("shard.json"), "{e}");

    // A folder of another configuration is not resumed into (its episodes
    // would pass for this one's); the same configuration resumes.
    let e = refused(&eval(&data, &whole, &["--noise", "2"]));
    assert!(
        e.contains("configured otherwise") && e.contains("noise"),
        "{e}"
    );
    ok(&eval(&data, &whole, &[]));

    ok(&merge(&merged, &[&b, &a]));
    assert_eq!(results(&merged), results(&whole));
    for f in ["results.csv", "report.md", "index.html"] {
        assert!(merged.join(f).exists(), "{f} missing");
    }
    let report = |d: &Path| std::fs::read_to_string(d.join("report.md")).unwrap();
    assert_eq!(report(&merged), report(&whole));
}
