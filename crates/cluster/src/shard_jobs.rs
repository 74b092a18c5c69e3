//! An experiment's shards as jobs of a Ray cluster: each job runs the same
//! command with `--shard I/N` into its own folder under the experiment's,
//! on storage every node sees. Job names come from the configuration's
//! digest, so running the same experiment again finds its jobs: finished
//! shards are kept, running ones are watched, failed or stopped ones are
//! submitted again (and resume from their finished episodes).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use pa_eval::sweep::{episode_path, EpisodeKey, Shard, SweepConfig};

use crate::ray::{JobInfo, JobRequest, JobStatus, RayError, RayJobs};

/// The folder of shard `index` inside the experiment folder `out`.
pub fn shard_dir(out: &Path, index: usize) -> PathBuf {
    out.join("shards").join(index.to_string())
}

/// Where and how the shards' jobs run.
#[derive(Clone, Debug)]
pub struct Placement {
    /// CPUs each job reserves on its node.
    pub cpus: f64,
    /// Custom resources each job reserves (the job goes to a node that has them).
    pub resources: BTreeMap<String, f64>,
}

impl Default for Placement {
    fn default() -> Self {
        Self {
            cpus: 1.0,
            resources: BTreeMap::new(),
        }
    }
}

/// One shard's job as last seen.
#[derive(Clone, Debug)]
pub struct ShardJob {
    /// Which shard.
    pub shard: Shard,
    /// The job's submission id.
    pub id: String,
    /// Its state.
    pub status: JobStatus,
    /// Ray's message, when it gave one.
    pub message: Option<String>,
    /// Whether this run submitted it (rather than finding it).
    pub submitted: bool,
}

/// The jobs of one experiment cut into `count` shards.
pub struct ShardJobs {
    name: String,
    experiment: String,
    out: PathBuf,
    plans: Vec<Vec<EpisodeKey>>,
    command: Vec<String>,
    cwd: PathBuf,
    placement: Placement,
}

/// Retries of one shard looked for before giving up on finding a free id.
const MAX_RETRIES: usize = 100;

impl ShardJobs {
    /// The jobs of `config` in `count` shards under `out`; each runs
    /// `command` (the program and its arguments, without `--out` and
    /// `--shard`) in `cwd`.
    pub fn new(
        config: &SweepConfig,
        count: usize,
        out: &Path,
        command: Vec<String>,
        cwd: &Path,
        placement: Placement,
    ) -> Result<Self, pa_eval::sweep::SweepError> {
        let plans = (0..count)
            .map(|index| config.shard(Shard { index, count }))
            .collect::<Result<Vec<_>, _>>()?;
        let digest = config.digest();
        Ok(Self {
            name: format!(
                "physical-agent-{}-{}",
                config.experiment,
                &digest[..digest.len().min(12)]
            ),
            experiment: config.experiment.clone(),
            out: out.to_path_buf(),
            plans,
            command,
            cwd: cwd.to_path_buf(),
            placement,
        })
    }

    /// How many shards.
    pub fn count(&self) -> usize {
        self.plans.len()
    }

    /// The shards' folders, in order.
    pub fn dirs(&self) -> Vec<PathBuf> {
        (0..self.count()).map(|i| shard_dir(&self.out, i)).collect()
    }

    /// Episodes in all shards.
    pub fn episodes(&self) -> usize {
        self.plans.iter().map(Vec::len).sum()
    }

    /// Episodes finished so far, over all shards (read from the shared folders).
    pub fn finished(&self) -> usize {
        self.plans
            .iter()
            .enumerate()
            .map(|(i, plan)| self.finished_in(i, plan))
            .sum()
    }

    fn finished_in(&self, index: usize, plan: &[EpisodeKey]) -> usize {
        let dir = shard_dir(&self.out, index);
        plan.iter()
            .filter(|k| episode_path(&dir, k).exists())
            .count()
    }

    /// The job id of shard `index`'s `retry`th submission.
    pub fn job_id(&self, index: usize, retry: usize) -> String {
        let base = format!("{}-{index}of{}", self.name, self.count());
        if retry == 0 {
            base
        } else {
            format!("{base}-r{retry}")
        }
    }

    /// The shell command shard `index` runs.
    pub fn entrypoint(&self, index: usize) -> String {
        let shard = Shard {
            index,
            count: self.count(),
        };
        let mut words: Vec<String> = self.command.clone();
        words.push("--shard".into());
        words.push(shard.to_string());
        words.push("--out".into());
        words.push(shard_dir(&self.out, index).display().to_string());
        let command: Vec<String> = words.iter().map(|w| shell_quote(w)).collect();
        format!(
            "cd {} && exec {}",
            shell_quote(&self.cwd.display().to_string()),
            command.join(" ")
        )
    }

    /// Finds each shard's latest job, submitting one where there is none,
    /// where the last one failed or was stopped, or where it succeeded but
    /// its folder lacks episodes (removed since).
    pub fn launch(&self, jobs: &RayJobs) -> Result<Vec<ShardJob>, RayError> {
        (0..self.count())
            .map(|i| self.launch_one(jobs, i))
            .collect()
    }

    fn launch_one(&self, jobs: &RayJobs, index: usize) -> Result<ShardJob, RayError> {
        let shard = Shard {
            index,
            count: self.count(),
        };
        for retry in 0..MAX_RETRIES {
            let id = self.job_id(index, retry);
            match jobs.status(&id)? {
                None => {
                    jobs.submit(&self.request(index, &id))?;
                    return Ok(ShardJob {
                        shard,
                        id,
                        status: JobStatus::Pending,
                        message: None,
                        submitted: true,
                    });
                }
                Some(JobInfo { status, .. })
                    if status == JobStatus::Failed || status == JobStatus::Stopped => {}
                Some(JobInfo { status, .. })
                    if status == JobStatus::Succeeded
                        && self.finished_in(index, &self.plans[index])
                            < self.plans[index].len() => {}
                Some(info) => {
                    return Ok(ShardJob {
                        shard,
                        id,
                        status: info.status,
                        message: info.message,
                        submitted: false,
                    })
                }
            }
        }
        Err(RayError::Answer {
            address: jobs.address().to_string(),
            what: format!("shard {shard}"),
            message: format!("{MAX_RETRIES} jobs of this shard already ended without finishing it"),
        })
    }

    fn request(&self, index: usize, id: &str) -> JobRequest {
        JobRequest {
            entrypoint: self.entrypoint(index),
            submission_id: id.to_string(),
            entrypoint_num_cpus: self.placement.cpus,
            entrypoint_resources: self.placement.resources.clone(),
            metadata: BTreeMap::from([
                ("physical_agent_experiment".into(), self.experiment.clone()),
                (
                    "physical_agent_shard".into(),
                    format!("{index}/{}", self.count()),
                ),
                ("physical_agent_out".into(), self.out.display().to_string()),
            ]),
        }
    }

    /// Reads every job's state again.
    pub fn poll(&self, jobs: &RayJobs, shard_jobs: &mut [ShardJob]) -> Result<(), RayError> {
        for job in shard_jobs.iter_mut() {
            if job.status.is_terminal() {
                continue;
            }
            match jobs.status(&job.id)? {
                Some(info) => {
                    job.status = info.status;
                    job.message = info.message;
                }
                None => {
                    job.status = JobStatus::Failed;
                    job.message = Some("the cluster no longer knows this job".into());
                }
            }
        }
        Ok(())
    }
}

/// `word` as one word of a POSIX shell command.
pub fn shell_quote(word: &str) -> String {
    let plain = !word.is_empty()
        && word
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_./=,:@%+".contains(c));
    if plain {
        word.to_string()
    } else {
        format!("'{}'", word.replace('\'', r"'\''"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn words_are_quoted_for_the_shell() {
        assert_eq!(shell_quote("push_cube,pick_cube"), "push_cube,pick_cube");
        assert_eq!(shell_quote("pick the cube"), "'pick the cube'");
        assert_eq!(shell_quote("it's"), r"'it'\''s'");
        assert_eq!(shell_quote(""), "''");
    }
}
