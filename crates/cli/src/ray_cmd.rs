//! `eval exp1|exp2|first-attempt --ray URL --shards N`: the experiment's
//! shards as jobs of a Ray cluster, watched until they end, then merged
//! into --out as `eval merge` does.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use pa_cluster::{JobStatus, Placement, RayJobs, ShardJob, ShardJobs};
use pa_eval::sweep::{check_resume, Shard, ShardManifest, SweepConfig};

use crate::eval_cmd::{finish, ExperimentArgs};

/// Flags of the submitting command that its jobs do not take (each job
/// gets its own --out and --shard, and --data made absolute).
const SUBMITTER_FLAGS: [&str; 7] = [
    "--ray",
    "--shards",
    "--ray-resources",
    "--ray-cpus",
    "--out",
    "--shard",
    "--data",
];

/// How often the jobs are asked how they are.
const POLL: Duration = Duration::from_secs(1);

/// After this long, a job still pending gets a hint about its resources
/// (`PHYSICAL_AGENT_RAY_PENDING_HINT_S` sets other seconds).
fn pending_hint_after() -> Duration {
    std::env::var("PHYSICAL_AGENT_RAY_PENDING_HINT_S")
        .ok()
        .and_then(|s| s.parse::<f64>().ok())
        .filter(|s| s.is_finite() && *s >= 0.0)
        .map_or(Duration::from_secs(60), Duration::from_secs_f64)
}

/// How long the cluster has to answer before anything is prepared.
const CHECK_WITHIN: Duration = Duration::from_secs(2);

/// Checks the cluster's address and token and the placement flags before
/// any adapter is collected or trained: a wrong one fails in seconds.
pub fn check_cluster(args: &ExperimentArgs, url: &str) -> Result<()> {
    placement(args)?;
    RayJobs::new(url)?.check(CHECK_WITHIN).with_context(|| {
        format!(
            "checking the Ray cluster at {url} (within {} s) before any work starts",
            CHECK_WITHIN.as_secs()
        )
    })?;
    Ok(())
}

/// Where each job goes: the CPUs and custom resources it reserves.
fn placement(args: &ExperimentArgs) -> Result<Placement> {
    if !(args.ray_cpus >= 0.0 && args.ray_cpus.is_finite()) {
        bail!(
            "--ray-cpus must be a non-negative number, got {}",
            args.ray_cpus
        );
    }
    Ok(Placement {
        cpus: args.ray_cpus,
        resources: match &args.ray_resources {
            Some(r) => parse_resources(r)?,
            None => BTreeMap::new(),
        },
    })
}

/// Submits (or finds) the shards' jobs, shows their progress, and merges.
pub fn run_on_ray(
    args: &ExperimentArgs,
    config: &SweepConfig,
    url: &str,
    count: usize,
    started: Instant,
) -> Result<()> {
    let jobs = RayJobs::new(url)?;
    let out = std::path::absolute(&args.out)?;
    let data = std::path::absolute(&args.data)?;
    let cwd = std::env::current_dir()?;
    let exe = std::env::current_exe().context("finding this program's path for the jobs")?;
    let mut command = vec![exe.display().to_string()];
    command.extend(without_flags(own_arguments()?, &SUBMITTER_FLAGS));
    command.push("--data".into());
    command.push(data.display().to_string());
    let placement = placement(args)?;
    let shard_jobs = ShardJobs::new(config, count, &out, command, &cwd, placement)?;
    for dir in shard_jobs.dirs() {
        check_resume(&dir, config)?;
    }
    let mut state = shard_jobs.launch(&jobs)?;
    for job in &state {
        let what = if job.submitted {
            "submitted"
        } else {
            match job.status {
                JobStatus::Succeeded => "already finished",
                _ => "found, still running",
            }
        };
        println!("shard {}: job {} {what}", job.shard, job.id);
    }
    // Off a terminal, a line when an episode finishes or a job changes.
    let progress =
        crate::progress::Progress::new("episodes", shard_jobs.episodes() as u64, Duration::ZERO);
    let bar = progress.bar();
    let watching = Instant::now();
    let hint_after = pending_hint_after();
    let mut hinted = false;
    loop {
        bar.set_position(shard_jobs.finished() as u64);
        bar.set_message(tally(&state));
        if state.iter().all(|j| j.status.is_terminal()) {
            break;
        }
        if !hinted && watching.elapsed() > hint_after {
            if let Some(j) = state.iter().find(|j| j.status == JobStatus::Pending) {
                progress.say(&format!(
                    "shard {} is still pending after {} s: does a node have what it asks for ({} CPU{}{})?",
                    j.shard,
                    hint_after.as_secs_f64(),
                    args.ray_cpus,
                    if args.ray_cpus == 1.0 { "" } else { "s" },
                    args.ray_resources
                        .as_deref()
                        .map(|r| format!(", {r}"))
                        .unwrap_or_default()
                ));
                hinted = true;
            }
        }
        std::thread::sleep(POLL);
        shard_jobs.poll(&jobs, &mut state)?;
    }
    bar.set_position(shard_jobs.finished() as u64);
    progress.finish();
    let unfinished: Vec<&ShardJob> = state
        .iter()
        .filter(|j| j.status != JobStatus::Succeeded)
        .collect();
    if !unfinished.is_empty() {
        for j in &unfinished {
            eprintln!(
                "shard {}: job {} {:?}: {}",
                j.shard,
                j.id,
                j.status,
                j.message.as_deref().unwrap_or("no message")
            );
            if let Ok(logs) = jobs.logs(&j.id) {
                let lines: Vec<&str> = logs.lines().collect();
                for line in &lines[lines.len().saturating_sub(10)..] {
                    eprintln!("  | {line}");
                }
            }
        }
        bail!(
            "{} of {count} shards did not finish; run the same command again to resume them",
            unfinished.len()
        );
    }
    let (config, results) = pa_eval::sweep::merge(&shard_jobs.dirs())?;
    ShardManifest::new(&config, Shard::WHOLE, &config.grid()).write(&out)?;
    finish(
        &config,
        &out,
        &results,
        args.run_pages(),
        Some(started.elapsed()),
    )
}

/// "2 running, 1 pending, 1 done".
fn tally(state: &[ShardJob]) -> String {
    let mut counts: BTreeMap<&str, usize> = BTreeMap::new();
    for j in state {
        let word = match j.status {
            JobStatus::Pending => "pending",
            JobStatus::Running => "running",
            JobStatus::Succeeded => "done",
            JobStatus::Failed => "failed",
            JobStatus::Stopped => "stopped",
        };
        *counts.entry(word).or_default() += 1;
    }
    counts
        .iter()
        .map(|(w, n)| format!("{n} {w}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// This command's arguments after the program's name.
fn own_arguments() -> Result<Vec<String>> {
    std::env::args_os()
        .skip(1)
        .map(|a| {
            a.into_string().map_err(|a| {
                anyhow::anyhow!("--ray passes the arguments on as text: {a:?} is not UTF-8")
            })
        })
        .collect()
}

/// `args` without `flags` and their values (`--flag VALUE` or `--flag=VALUE`).
fn without_flags(args: Vec<String>, flags: &[&str]) -> Vec<String> {
    let mut kept = Vec::with_capacity(args.len());
    let mut words = args.into_iter();
    while let Some(word) = words.next() {
        if flags.contains(&word.as_str()) {
            words.next();
        } else if !flags
            .iter()
            .any(|f| word.strip_prefix(f).is_some_and(|r| r.starts_with('=')))
        {
            kept.push(word);
        }
    }
    kept
}

/// `NAME=AMOUNT,...` as Ray's resources.
fn parse_resources(text: &str) -> Result<BTreeMap<String, f64>> {
    let mut resources = BTreeMap::new();
    for part in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let Some((name, amount)) = part.split_once('=') else {
            bail!("--ray-resources: \"{part}\" is not NAME=AMOUNT");
        };
        let amount: f64 = amount
            .trim()
            .parse()
            .ok()
            .filter(|a: &f64| *a > 0.0 && a.is_finite())
            .with_context(|| {
                format!("--ray-resources: the amount of \"{name}\" must be a positive number")
            })?;
        resources.insert(name.trim().to_string(), amount);
    }
    Ok(resources)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn words(s: &str) -> Vec<String> {
        s.split_whitespace().map(String::from).collect()
    }

    #[test]
    fn the_jobs_get_the_command_without_the_submitters_flags() {
        let args = words("eval exp1 --tasks push_cube --ray http://h:8265 --shards=4 --out o --episodes 2 --data=d");
        assert_eq!(
            without_flags(args, &SUBMITTER_FLAGS),
            words("eval exp1 --tasks push_cube --episodes 2")
        );
    }

    #[test]
    fn resources_are_named_amounts() {
        let r = parse_resources("pa_worker=1, gpu_box=0.5").unwrap();
        assert_eq!(r["pa_worker"], 1.0);
        assert_eq!(r["gpu_box"], 0.5);
        assert!(parse_resources("pa_worker").is_err());
        assert!(parse_resources("pa_worker=-1").is_err());
    }
}
