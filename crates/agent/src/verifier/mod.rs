//! The verifier run before every execution. A candidate trajectory is
//! refused, and never executed, when it breaks a joint limit
//! ([`limits`]), collides with the table or itself or leaves the workspace
//! ([`collision`]), or comes from a video that cannot be trusted
//! ([`video`]). The findings go into the record and back to the reasoner.

pub mod collision;
pub mod limits;
pub mod video;

pub use collision::Workspace;
pub use limits::LimitsVerifier;
pub use video::VideoRules;

use pa_core::{Embodiment, Evidence, Trajectory, VerificationReport, Verifier};

use crate::conditioning::JointModel;

/// Every rule for one embodiment.
pub struct SafetyVerifier {
    embodiment: Embodiment,
    limits: LimitsVerifier,
    workspace: Option<Workspace>,
    video: VideoRules,
    keypoint_names: Vec<String>,
}

impl SafetyVerifier {
    /// The limit, self-collision and video rules for `embodiment` at
    /// `speed_scale` of its speed limits; [`Self::with_workspace`] adds the
    /// table and the workspace bounds.
    pub fn new(embodiment: &Embodiment, speed_scale: f64) -> Self {
        Self {
            limits: LimitsVerifier::new(JointModel::of(embodiment), speed_scale),
            keypoint_names: embodiment
                .keypoints
                .iter()
                .map(|k| k.name.clone())
                .collect(),
            embodiment: embodiment.clone(),
            workspace: None,
            video: VideoRules::default(),
        }
    }

    /// Also checks the table and the workspace bounds.
    pub fn with_workspace(mut self, workspace: Workspace) -> Self {
        self.workspace = Some(workspace);
        self
    }

    /// Other thresholds for the video rules.
    pub fn with_video_rules(mut self, rules: VideoRules) -> Self {
        self.video = rules;
        self
    }
}

impl Verifier for SafetyVerifier {
    fn check(&self, t: &Trajectory, evidence: &Evidence) -> VerificationReport {
        let mut findings = video::findings(evidence, &self.keypoint_names, &self.video);
        findings.extend(self.limits.findings(t));
        // Geometry needs a well-formed trajectory of this robot's joints.
        let well_formed = t.validate().is_ok()
            && t.joint_names == self.embodiment.joint_names()
            && t.positions.iter().flatten().all(|v| v.is_finite());
        if well_formed {
            let far = Workspace {
                table_top_z_m: f64::NEG_INFINITY,
                table_x_m: (0.0, 0.0),
                table_y_m: (0.0, 0.0),
                table_tolerance_m: 0.0,
                bounds_min_m: [f64::NEG_INFINITY; 3],
                bounds_max_m: [f64::INFINITY; 3],
            };
            let w = self.workspace.as_ref().unwrap_or(&far);
            findings.extend(collision::findings(&self.embodiment, t, w));
        }
        VerificationReport {
            accepted: findings.is_empty(),
            findings,
        }
    }
}
