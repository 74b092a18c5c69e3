//! An experiment as a grid of episodes (method x embodiment x view x task
//! x seed), split into shards that run apart (other machines, a cluster's
//! jobs) and merged back into the one result an unsharded run gives.
//!
//! Every run of an experiment, sharded or not, writes a [`ShardManifest`]
//! (`shard.json`: the configuration, its digest, which shard, its
//! episodes) beside its `episodes/` folder, so any set of shards of one
//! configuration merges, and shards of different ones are refused.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::experiment::{parse_method, EpisodeResult, ExperimentError, LatencyNote};

/// The manifest's file name in a shard's folder.
pub const MANIFEST: &str = "shard.json";
/// The folder of finished episodes (one JSON file each) in a shard's folder.
pub const EPISODES_DIR: &str = "episodes";

/// Why shards cannot be cut or merged.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// `--shard` that is not `I/N` with `0 <= I < N`.
    #[error("--shard {0:?}: expected I/N with I from 0 to N-1, e.g. 0/4")]
    BadShard(String),
    /// A file could not be read or written.
    #[error("{path}: {message}")]
    File {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// A folder given to merge that no experiment wrote.
    #[error("{} has no {MANIFEST}: it is not the output folder of `eval exp1|exp2|first-attempt`", path.display())]
    NotAShard {
        /// The folder.
        path: PathBuf,
    },
    /// Shards of experiments configured differently.
    #[error("{} and {} ran different configurations ({fields} differ): merge only the shards of one experiment", first.display(), other.display())]
    OtherConfiguration {
        /// The first shard's folder.
        first: PathBuf,
        /// The shard that differs.
        other: PathBuf,
        /// The configuration's fields that differ.
        fields: String,
    },
    /// An output folder that holds another configuration's episodes.
    #[error("{} holds the episodes of an experiment configured otherwise ({fields} differ): give another --out, or remove it to start again", dir.display())]
    OtherRun {
        /// The folder.
        dir: PathBuf,
        /// The configuration's fields that differ.
        fields: String,
    },
    /// The same shard given twice.
    #[error("shard {index}/{count} is given twice: {} and {}", first.display(), second.display())]
    ShardTwice {
        /// Its index.
        index: usize,
        /// The shard count.
        count: usize,
        /// One folder.
        first: PathBuf,
        /// The other.
        second: PathBuf,
    },
    /// An episode found in two shards.
    #[error("episode {id} is in two shards: {} and {}", first.display(), second.display())]
    Duplicated {
        /// The episode.
        id: String,
        /// One shard's folder.
        first: PathBuf,
        /// The other's.
        second: PathBuf,
    },
    /// Episodes of the grid that no shard has finished.
    #[error("{count} of the experiment's {total} episodes are in none of the shards given (not run yet, or their shard is missing): {listed}")]
    Missing {
        /// How many.
        count: usize,
        /// The grid's size.
        total: usize,
        /// The first few, by id.
        listed: String,
    },
    /// A method name that does not parse.
    #[error(transparent)]
    Experiment(#[from] ExperimentError),
}

type Result<T> = std::result::Result<T, SweepError>;

/// One episode of the grid.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub struct EpisodeKey {
    /// Method name (`single`, `iterative+k4`, ...).
    pub method: String,
    /// Embodiment name.
    pub embodiment: String,
    /// Camera view.
    pub view: String,
    /// Task id.
    pub task: String,
    /// Seed (from 1).
    pub seed: u64,
}

impl EpisodeKey {
    /// The episode's file stem under `episodes/` (a policy's address in
    /// the method name loses its slashes and colons).
    pub fn id(&self) -> String {
        format!(
            "{}__{}__{}__{}__{}",
            self.method.replace(['/', ':', '\\'], "_"),
            self.embodiment,
            self.view,
            self.task,
            self.seed
        )
    }
}

/// Everything that decides an experiment's episodes and their results:
/// shards merge only when theirs are equal.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SweepConfig {
    /// `exp1`, `exp2` or `first-attempt`.
    pub experiment: String,
    /// Methods, in the order given.
    pub methods: Vec<String>,
    /// (embodiment, view) cells, in run order.
    pub cells: Vec<(String, String)>,
    /// Task ids, in the order given.
    pub tasks: Vec<String>,
    /// Episodes (seeds 1..=episodes) per method, cell and task.
    pub episodes: usize,
    /// The imagined videos' noise (methods may override it).
    pub noise: f64,
    /// Waits injected into the stand-ins.
    pub latency: LatencyNote,
    /// Everything else that changes results (keypoint source, adapter
    /// samples, injected latencies), by name.
    pub settings: BTreeMap<String, String>,
}

impl SweepConfig {
    /// Every episode, in the order an unsharded run lists its results.
    pub fn grid(&self) -> Vec<EpisodeKey> {
        let mut keys = Vec::new();
        for method in &self.methods {
            for (embodiment, view) in &self.cells {
                for task in &self.tasks {
                    for seed in 1..=self.episodes as u64 {
                        keys.push(EpisodeKey {
                            method: method.clone(),
                            embodiment: embodiment.clone(),
                            view: view.clone(),
                            task: task.clone(),
                            seed,
                        });
                    }
                }
            }
        }
        keys
    }

    /// A short fingerprint of the configuration (FNV-1a of its JSON, hex).
    pub fn digest(&self) -> String {
        let json = serde_json::to_string(self).unwrap_or_default();
        let hash = json.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
            (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)
        });
        format!("{hash:016x}")
    }

    /// The episodes of `shard`, in grid order. Episodes go to shards by
    /// expected cost, longest first, each to the least loaded shard, so
    /// shards take about as long; the same configuration always cuts the
    /// same way.
    pub fn shard(&self, shard: Shard) -> Result<Vec<EpisodeKey>> {
        let grid = self.grid();
        let method_cost = self
            .methods
            .iter()
            .map(|m| Ok((m.as_str(), expected_cost(m)?)))
            .collect::<Result<BTreeMap<&str, f64>>>()?;
        let costs: Vec<f64> = grid
            .iter()
            .map(|k| method_cost[k.method.as_str()])
            .collect();
        let mut order: Vec<usize> = (0..grid.len()).collect();
        order.sort_by(|a, b| costs[*b].total_cmp(&costs[*a]).then(a.cmp(b)));
        let mut load = vec![0.0f64; shard.count];
        let mut owner = vec![0usize; grid.len()];
        for i in order {
            let lightest = (0..shard.count)
                .min_by(|a, b| load[*a].total_cmp(&load[*b]).then(a.cmp(b)))
                .unwrap_or(0);
            load[lightest] += costs[i];
            owner[i] = lightest;
        }
        Ok(grid
            .into_iter()
            .zip(owner)
            .filter(|(_, o)| *o == shard.index)
            .map(|(k, _)| k)
            .collect())
    }
}

/// Expected work of one episode of `method`, in videos: attempts expected
/// (at most 3; most episodes end sooner) times candidates per step, a
/// rehearsal counting as another video each, a critic as half a round more.
fn expected_cost(method: &str) -> Result<f64> {
    let m = parse_method(method)?;
    let attempts = m.max_attempts.clamp(1, 3) as f64;
    // A rehearsal costs about a video; a critic's regenerations about half
    // a round more on average.
    let judged = if m.rehearse {
        2.0
    } else if m.critic.is_some() {
        1.5
    } else {
        1.0
    };
    let per_step = m.candidates.max(1) as f64 * judged;
    Ok(attempts * per_step)
}

/// Which part of the grid a run takes: `index` of `count`, from 0.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// From 0 to `count - 1`.
    pub index: usize,
    /// How many shards the grid is cut into.
    pub count: usize,
}

impl Shard {
    /// The whole grid.
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };
}

impl std::str::FromStr for Shard {
    type Err = SweepError;

    fn from_str(s: &str) -> Result<Self> {
        let bad = || SweepError::BadShard(s.to_string());
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let index: usize = i.trim().parse().map_err(|_| bad())?;
        let count: usize = n.trim().parse().map_err(|_| bad())?;
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// What a run of an experiment wrote into its folder, beside `episodes/`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ShardManifest {
    /// The configuration.
    pub config: SweepConfig,
    /// Its digest.
    pub digest: String,
    /// Which shard (`0/1` for an unsharded run).
    pub shard: Shard,
    /// The shard's episodes, by id.
    pub episodes: Vec<String>,
}

impl ShardManifest {
    /// The manifest of `shard` of `config`, with its episodes.
    pub fn new(config: &SweepConfig, shard: Shard, keys: &[EpisodeKey]) -> Self {
        Self {
            config: config.clone(),
            digest: config.digest(),
            shard,
            episodes: keys.iter().map(EpisodeKey::id).collect(),
        }
    }

    /// Writes `shard.json` into `dir`.
    pub fn write(&self, dir: &Path) -> Result<()> {
        let path = dir.join(MANIFEST);
        let json = serde_json::to_string_pretty(self).map_err(|e| SweepError::File {
            path: path.clone(),
            message: e.to_string(),
        })?;
        std::fs::write(&path, json).map_err(|e| SweepError::File {
            path,
            message: e.to_string(),
        })
    }

    /// Reads `dir`'s manifest.
    pub fn read(dir: &Path) -> Result<Self> {
        let path = dir.join(MANIFEST);
        let text = match std::fs::read_to_string(&path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                return Err(SweepError::NotAShard {
                    path: dir.to_path_buf(),
                })
            }
            Err(e) => {
                return Err(SweepError::File {
                    path,
                    message: e.to_string(),
                })
            }
        };
        serde_json::from_str(&text).map_err(|e| SweepError::File {
            path,
            message: format!("not a shard manifest: {e}"),
        })
    }
}

/// Refuses to run `config` into `dir` when `dir` holds episodes run with
/// other settings (noise, latencies, keypoint source, adapter samples):
/// they would be taken as finished episodes of this run. A new folder, a
/// resumed run, or a grid grown or cut (methods, cells, tasks, episodes)
/// over the same settings is fine: its finished episodes are still valid.
pub fn check_resume(dir: &Path, config: &SweepConfig) -> Result<()> {
    let before = match ShardManifest::read(dir) {
        Ok(m) => m.config,
        Err(SweepError::NotAShard { .. }) => return Ok(()),
        Err(e) => return Err(e),
    };
    let same_episodes = before.noise == config.noise
        && before.latency == config.latency
        && before.settings == config.settings;
    if same_episodes {
        return Ok(());
    }
    let fields = differing_fields(&before, config)
        .into_iter()
        .filter(|f| f.starts_with("noise") || f.starts_with("latency") || f.starts_with("settings"))
        .collect();
    Err(SweepError::OtherRun {
        dir: dir.to_path_buf(),
        fields: listed(fields),
    })
}

/// The finished episode `key` in the experiment folder `dir`, if there is
/// one (a file cut short by a stopped run counts as not finished).
pub fn finished(dir: &Path, key: &EpisodeKey) -> Option<EpisodeResult> {
    let text = std::fs::read_to_string(episode_path(dir, key)).ok()?;
    serde_json::from_str(&text).ok()
}

/// Where the finished episode `key` is kept in the experiment folder `dir`
/// (written whole, by a rename, when the episode ends).
pub fn episode_path(dir: &Path, key: &EpisodeKey) -> PathBuf {
    dir.join(EPISODES_DIR).join(format!("{}.json", key.id()))
}

/// The configuration of `shards` and all their episodes in grid order:
/// refused when they ran different configurations, when a shard is given
/// twice, when an episode is in two of them or in none.
pub fn merge(shards: &[PathBuf]) -> Result<(SweepConfig, Vec<EpisodeResult>)> {
    let Some(first_dir) = shards.first() else {
        return Err(SweepError::Missing {
            count: 0,
            total: 0,
            listed: "no shard folder was given".into(),
        });
    };
    let manifests = shards
        .iter()
        .map(|dir| ShardManifest::read(dir))
        .collect::<Result<Vec<_>>>()?;
    let first = &manifests[0];
    let mut seen: BTreeMap<usize, &PathBuf> = BTreeMap::new();
    for (dir, m) in shards.iter().zip(&manifests) {
        if m.digest != first.digest || m.config != first.config {
            return Err(SweepError::OtherConfiguration {
                first: first_dir.clone(),
                other: dir.clone(),
                fields: listed(differing_fields(&first.config, &m.config)),
            });
        }
        if m.shard.count == first.shard.count {
            if let Some(before) = seen.insert(m.shard.index, dir) {
                return Err(SweepError::ShardTwice {
                    index: m.shard.index,
                    count: m.shard.count,
                    first: before.clone(),
                    second: dir.clone(),
                });
            }
        }
    }
    let grid = first.config.grid();
    let mut results = Vec::with_capacity(grid.len());
    let mut missing = Vec::new();
    for key in &grid {
        let mut found: Option<(&PathBuf, EpisodeResult)> = None;
        for dir in shards {
            if let Some(r) = finished(dir, key) {
                if let Some((before, _)) = &found {
                    return Err(SweepError::Duplicated {
                        id: key.id(),
                        first: (*before).clone(),
                        second: dir.clone(),
                    });
                }
                found = Some((dir, r));
            }
        }
        match found {
            Some((_, r)) => results.push(r),
            None => missing.push(key.id()),
        }
    }
    if !missing.is_empty() {
        let shown: Vec<&str> = missing.iter().take(5).map(String::as_str).collect();
        let more = missing.len().saturating_sub(shown.len());
        return Err(SweepError::Missing {
            count: missing.len(),
            total: grid.len(),
            listed: if more > 0 {
                format!("{} and {more} more", shown.join(", "))
            } else {
                shown.join(", ")
            },
        });
    }
    Ok((first.config.clone(), results))
}

/// `fields` for a message: comma-separated, or "the digest" when none is
/// named (configurations equal field by field, digests not).
fn listed(fields: Vec<String>) -> String {
    if fields.is_empty() {
        "the digest".into()
    } else {
        fields.join(", ")
    }
}

/// The fields in which two configurations differ (a table's keys as
/// `table.key`).
fn differing_fields(a: &SweepConfig, b: &SweepConfig) -> Vec<String> {
    let (a, b) = (
        serde_json::to_value(a).unwrap_or_default(),
        serde_json::to_value(b).unwrap_or_default(),
    );
    let mut fields: Vec<String> = Vec::new();
    if let (Some(a), Some(b)) = (a.as_object(), b.as_object()) {
        for (k, v) in a {
            if b.get(k) != Some(v) {
                match (v.as_object(), b.get(k).and_then(|w| w.as_object())) {
                    (Some(x), Some(y)) => {
                        for (kk, vv) in x {
                            if y.get(kk) != Some(vv) {
                                fields.push(format!("{k}.{kk}"));
                            }
                        }
                        for kk in y.keys().filter(|kk| !x.contains_key(*kk)) {
                            fields.push(format!("{k}.{kk}"));
                        }
                    }
                    _ => fields.push(k.clone()),
                }
            }
        }
    }
    fields
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config() -> SweepConfig {
        SweepConfig {
            experiment: "exp1".into(),
            methods: vec!["single".into(), "iterative".into()],
            cells: vec![("ur3-bimanual".into(), "third-person".into())],
            tasks: vec!["pick_cube".into(), "push_cube".into(), "lift_ball".into()],
            episodes: 5,
            noise: 1.0,
            latency: LatencyNote::default(),
            settings: BTreeMap::from([("keypoints".into(), "markers".into())]),
        }
    }

    #[test]
    fn shards_cover_the_grid_once_and_balance_its_cost() {
        let c = config();
        let grid = c.grid();
        assert_eq!(grid.len(), 2 * 3 * 5);
        for count in [1, 2, 3, 4, 7, 40] {
            let shards: Vec<Vec<EpisodeKey>> = (0..count)
                .map(|index| c.shard(Shard { index, count }).unwrap())
                .collect();
            let mut all: Vec<EpisodeKey> = shards.iter().flatten().cloned().collect();
            all.sort();
            let mut sorted = grid.clone();
            sorted.sort();
            assert_eq!(all, sorted, "{count} shards");
            // Each shard keeps grid order.
            for s in &shards {
                let positions: Vec<usize> = s
                    .iter()
                    .map(|k| grid.iter().position(|g| g == k).unwrap())
                    .collect();
                assert!(positions.windows(2).all(|w| w[0] < w[1]));
            }
            // Iterative episodes cost 3, single ones 1: loads within one
            // episode's cost of each other.
            let loads: Vec<f64> = shards
                .iter()
                .map(|s| {
                    s.iter()
                        .map(|k| if k.method == "single" { 1.0 } else { 3.0 })
                        .sum()
                })
                .collect();
            let (lo, hi) = loads
                .iter()
                .fold((f64::INFINITY, 0.0f64), |(l, h), v| (l.min(*v), h.max(*v)));
            assert!(hi - lo <= 3.0, "{count} shards: loads {loads:?}");
        }
        // The same configuration cuts the same way.
        let s = Shard { index: 1, count: 3 };
        assert_eq!(c.shard(s).unwrap(), c.shard(s).unwrap());
    }

    #[test]
    fn shard_flags_are_read_and_bad_ones_refused() {
        assert_eq!(
            "2/4".parse::<Shard>().unwrap(),
            Shard { index: 2, count: 4 }
        );
        for bad in ["4/4", "1/0", "x/2", "3", "-1/2", ""] {
            let e = bad.parse::<Shard>().unwrap_err().to_string();
            assert!(e.contains("I/N"), "{bad}: {e}");
        }
    }

    #[test]
    fn a_folder_resumes_over_the_same_settings_only() {
        let dir = tempfile::tempdir().unwrap();
        let c = config();
        check_resume(dir.path(), &c).unwrap();
        ShardManifest::new(&c, Shard::WHOLE, &c.grid())
            .write(dir.path())
            .unwrap();
        // More seeds and another method: the episodes run are still valid.
        let mut grown = config();
        grown.episodes = 9;
        grown.methods.push("iterative+k4".into());
        check_resume(dir.path(), &grown).unwrap();
        // Other noise or another keypoint source: they are not.
        let mut noisier = config();
        noisier.noise = 2.0;
        noisier
            .settings
            .insert("keypoints".into(), "learned".into());
        let e = check_resume(dir.path(), &noisier).unwrap_err().to_string();
        assert!(e.contains("noise, settings.keypoints differ"), "{e}");
    }

    #[test]
    fn a_changed_setting_changes_the_digest_and_is_named() {
        let a = config();
        let mut b = config();
        b.settings.insert("keypoints".into(), "learned".into());
        assert_ne!(a.digest(), b.digest());
        assert_eq!(differing_fields(&a, &b), ["settings.keypoints"]);
        b.episodes = 6;
        assert_eq!(differing_fields(&a, &b), ["episodes", "settings.keypoints"]);
    }
}
