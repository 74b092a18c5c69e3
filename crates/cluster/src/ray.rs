//! A client of Ray's Job Submission API (REST on the dashboard's port,
//! 8265 by default): submit a job, read its status and logs, stop it.
//! Clusters with token authentication (the default since Ray 2.61) get
//! the token Ray's own clients use: `RAY_AUTH_TOKEN`, else the file
//! `RAY_AUTH_TOKEN_PATH` names, else `~/.ray/auth_token`.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Duration;

use serde::{Deserialize, Serialize};

/// Why a call to the cluster failed.
#[derive(Debug, thiserror::Error)]
pub enum RayError {
    /// No answer from the dashboard.
    #[error("Ray at {address}: {message} (is the head's dashboard reachable there? `ray start --head` serves it on port 8265)")]
    Connect {
        /// The dashboard's address.
        address: String,
        /// What the connection said.
        message: String,
    },
    /// The cluster wants a token that was not given or is not its own.
    #[error("Ray at {address} refused the request ({status}): give the cluster's token in RAY_AUTH_TOKEN (on the head: `ray get-auth-token`)")]
    Unauthorized {
        /// The dashboard's address.
        address: String,
        /// 401 or 403.
        status: u16,
    },
    /// An answer other than success.
    #[error("Ray at {address}: HTTP {status} for {what}: {message}")]
    Http {
        /// The dashboard's address.
        address: String,
        /// The status.
        status: u16,
        /// The request.
        what: String,
        /// The answer's last line (Ray answers a Python traceback).
        message: String,
    },
    /// An answer that is not what the API documents.
    #[error("Ray at {address}: unexpected answer to {what}: {message}")]
    Answer {
        /// The dashboard's address.
        address: String,
        /// The request.
        what: String,
        /// What was wrong.
        message: String,
    },
    /// The token file named could not be read.
    #[error("reading the Ray token from {}: {source}", path.display())]
    Token {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
}

/// A job's state, as Ray names it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "SCREAMING_SNAKE_CASE")]
pub enum JobStatus {
    /// Waiting for a node with the resources asked for.
    Pending,
    /// Running.
    Running,
    /// Stopped by a user.
    Stopped,
    /// Ended with exit status 0.
    Succeeded,
    /// Ended otherwise, or could not start.
    Failed,
}

impl JobStatus {
    /// Whether the job will not change any more.
    pub fn is_terminal(self) -> bool {
        matches!(self, Self::Stopped | Self::Succeeded | Self::Failed)
    }
}

/// What the cluster says of a job.
#[derive(Clone, Debug, Deserialize)]
pub struct JobInfo {
    /// Its state.
    pub status: JobStatus,
    /// Ray's message (why it failed, for instance).
    #[serde(default)]
    pub message: Option<String>,
    /// The entrypoint's exit status, once it ended.
    #[serde(default)]
    pub driver_exit_code: Option<i32>,
}

/// A job to submit.
#[derive(Clone, Debug, Serialize)]
pub struct JobRequest {
    /// The shell command the job runs.
    pub entrypoint: String,
    /// Our name for it, unique in the cluster (resubmitting one is refused).
    pub submission_id: String,
    /// CPUs the entrypoint reserves.
    pub entrypoint_num_cpus: f64,
    /// Custom resources the entrypoint reserves: the job is placed on a
    /// node that has them.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub entrypoint_resources: BTreeMap<String, f64>,
    /// Labels shown on the dashboard.
    pub metadata: BTreeMap<String, String>,
}

/// The Job Submission API of one cluster.
pub struct RayJobs {
    agent: ureq::Agent,
    address: String,
    token: Option<String>,
    /// The deadline of each request as a whole (connect, send, answer).
    deadline: Duration,
}

/// The deadline of a request to the cluster as a whole.
const REQUEST_DEADLINE: Duration = Duration::from_secs(30);

impl std::fmt::Debug for RayJobs {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RayJobs")
            .field("address", &self.address)
            .field("token", &self.token.as_ref().map(|_| "***"))
            .finish()
    }
}

/// An HTTP agent whose every request must be answered whole within `deadline`.
fn agent(deadline: Duration) -> ureq::Agent {
    ureq::Agent::config_builder()
        .http_status_as_error(false)
        .timeout_global(Some(deadline))
        .user_agent(concat!("physical-agent/", env!("CARGO_PKG_VERSION")))
        .build()
        .into()
}

impl RayJobs {
    /// The API at `address` (`http://HEAD:8265`), with the token from the
    /// environment as Ray's clients find it.
    pub fn new(address: &str) -> Result<Self, RayError> {
        Ok(Self::with_token(address, token_from_env()?))
    }

    /// The API at `address` with `token` (or none).
    pub fn with_token(address: &str, token: Option<String>) -> Self {
        let agent = agent(REQUEST_DEADLINE);
        let address = address.trim_end_matches('/');
        let address = if address.contains("://") {
            address.to_string()
        } else {
            format!("http://{address}")
        };
        Self {
            agent,
            address,
            token,
            deadline: REQUEST_DEADLINE,
        }
    }

    /// Whether the API answers, and takes the token, within `within`:
    /// asked before any work starts, so a wrong address or token is found
    /// in seconds, not after the adapters are trained.
    pub fn check(&self, within: Duration) -> Result<(), RayError> {
        let quick = Self {
            agent: agent(within),
            address: self.address.clone(),
            token: self.token.clone(),
            deadline: within,
        };
        let (status, text) = quick.call("GET", "/api/jobs/", None)?;
        quick.expect_ok(status, &text, "the list of jobs")
    }

    /// The dashboard's address.
    pub fn address(&self) -> &str {
        &self.address
    }

    /// Submits `job`.
    pub fn submit(&self, job: &JobRequest) -> Result<(), RayError> {
        let body = serde_json::to_vec(job).map_err(|e| self.answer("a submission", e))?;
        let (status, text) = self.call("POST", "/api/jobs/", Some(body))?;
        self.expect_ok(status, &text, &format!("submitting {}", job.submission_id))
    }

    /// What the cluster says of job `id`; `None` when it has no such job.
    pub fn status(&self, id: &str) -> Result<Option<JobInfo>, RayError> {
        let what = format!("the status of {id}");
        let (status, text) = self.call("GET", &format!("/api/jobs/{id}"), None)?;
        if status == 404 {
            return Ok(None);
        }
        self.expect_ok(status, &text, &what)?;
        serde_json::from_str(&text)
            .map(Some)
            .map_err(|e| self.answer(&what, e))
    }

    /// Job `id`'s output so far.
    pub fn logs(&self, id: &str) -> Result<String, RayError> {
        let what = format!("the logs of {id}");
        let (status, text) = self.call("GET", &format!("/api/jobs/{id}/logs"), None)?;
        self.expect_ok(status, &text, &what)?;
        let v: serde_json::Value =
            serde_json::from_str(&text).map_err(|e| self.answer(&what, e))?;
        Ok(v.get("logs")
            .and_then(|l| l.as_str())
            .unwrap_or_default()
            .to_string())
    }

    /// Stops job `id`.
    pub fn stop(&self, id: &str) -> Result<(), RayError> {
        let (status, text) = self.call("POST", &format!("/api/jobs/{id}/stop"), None)?;
        self.expect_ok(status, &text, &format!("stopping {id}"))
    }

    fn call(
        &self,
        method: &str,
        path: &str,
        body: Option<Vec<u8>>,
    ) -> Result<(u16, String), RayError> {
        let url = format!("{}{path}", self.address);
        let mut request = ureq::http::Request::builder().method(method).uri(&url);
        if let Some(token) = &self.token {
            request = request.header("Authorization", format!("Bearer {token}"));
        }
        if body.is_some() {
            request = request.header("Content-Type", "application/json");
        }
        let request = request
            .body(body.unwrap_or_default())
            .map_err(|e| self.connect(e))?;
        let mut response = self.agent.run(request).map_err(|e| self.connect(e))?;
        let status = response.status().as_u16();
        let text = response
            .body_mut()
            .read_to_string()
            .map_err(|e| self.connect(e))?;
        if status == 401 || status == 403 {
            return Err(RayError::Unauthorized {
                address: self.address.clone(),
                status,
            });
        }
        Ok((status, text))
    }

    fn expect_ok(&self, status: u16, text: &str, what: &str) -> Result<(), RayError> {
        if (200..300).contains(&status) {
            return Ok(());
        }
        let message = text
            .lines()
            .rev()
            .map(str::trim)
            .find(|l| !l.is_empty() && *l != ".")
            .unwrap_or("(no message)")
            .chars()
            .take(300)
            .collect();
        Err(RayError::Http {
            address: self.address.clone(),
            status,
            what: what.to_string(),
            message,
        })
    }

    fn connect(&self, e: impl std::fmt::Display) -> RayError {
        let mut message = e.to_string();
        if message.contains("timeout") || message.contains("timed out") {
            message.push_str(&format!(
                " (no whole answer within the deadline of {} s)",
                self.deadline.as_secs_f64()
            ));
        }
        RayError::Connect {
            address: self.address.clone(),
            message,
        }
    }

    fn answer(&self, what: &str, e: impl std::fmt::Display) -> RayError {
        RayError::Answer {
            address: self.address.clone(),
            what: what.to_string(),
            message: e.to_string(),
        }
    }
}

/// The token as Ray's own clients find it, if any.
fn token_from_env() -> Result<Option<String>, RayError> {
    if let Ok(t) = std::env::var("RAY_AUTH_TOKEN") {
        if !t.trim().is_empty() {
            return Ok(Some(t.trim().to_string()));
        }
    }
    let read = |path: PathBuf| {
        std::fs::read_to_string(&path)
            .map(|t| Some(t.trim().to_string()).filter(|t| !t.is_empty()))
            .map_err(|source| RayError::Token { path, source })
    };
    if let Some(p) = std::env::var_os("RAY_AUTH_TOKEN_PATH") {
        // Named explicitly: unreadable is an error, as it is for Ray.
        return read(PathBuf::from(p));
    }
    match std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".ray/auth_token")) {
        Some(p) if p.exists() => read(p),
        _ => Ok(None),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn statuses_read_as_ray_writes_them() {
        let info: JobInfo = serde_json::from_str(
            r#"{"type": "SUBMISSION", "status": "SUCCEEDED", "message": "Job finished successfully.", "driver_exit_code": 0}"#,
        )
        .unwrap();
        assert_eq!(info.status, JobStatus::Succeeded);
        assert!(info.status.is_terminal());
        assert!(!JobStatus::Pending.is_terminal());
    }

    #[test]
    fn addresses_without_a_scheme_are_http_and_the_token_is_not_printed() {
        let jobs = RayJobs::with_token("127.0.0.1:8265/", Some("s3cret-token".into()));
        assert_eq!(jobs.address(), "http://127.0.0.1:8265");
        assert!(!format!("{jobs:?}").contains("s3cret"));
    }

    #[test]
    fn a_dashboard_that_is_not_there_is_named() {
        // A port nobody listens on: bound, then released.
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port();
        let jobs = RayJobs::with_token(&format!("http://127.0.0.1:{port}"), None);
        let e = jobs.status("x").unwrap_err();
        assert!(matches!(e, RayError::Connect { .. }), "{e}");
        assert!(e.to_string().contains(&port.to_string()), "{e}");
    }
}
