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

use pa_core::embodiment::NamedCamera;
use pa_core::{Embodiment, Evidence, Trajectory, VerificationReport, Verifier};

use crate::conditioning::JointModel;

/// Every rule for one embodiment.
pub struct SafetyVerifier {
    embodiment: Embodiment,
    limits: LimitsVerifier,
    workspace: Option<Workspace>,
    video: VideoRules,
    keypoint_names: Vec<String>,
    /// The camera the videos are seen through, when known: the video rule
    /// then counts as missing only keypoints it could see.
    camera: Option<NamedCamera>,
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
            camera: None,
        }
    }

    /// Also checks the table and the workspace bounds.
    pub fn with_workspace(mut self, workspace: Workspace) -> Self {
        self.workspace = Some(workspace);
        self
    }

    /// The camera the videos come through (the embodiment's camera for the
    /// view): a keypoint it cannot see at a frame's joints (outside the
    /// image, behind it, or under the table top) is not counted as missing.
    pub fn with_camera(mut self, camera: NamedCamera) -> Self {
        self.camera = Some(camera);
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
        // Geometry needs a well-formed trajectory of this robot's joints.
        let well_formed = t.validate().is_ok()
            && t.joint_names == self.embodiment.joint_names()
            && t.positions.iter().flatten().all(|v| v.is_finite());
        // The trajectory checked is the conditioned one: a first waypoint
        // (where the robot is) and one per frame, so the frames' joints are
        // its last rows.
        let in_view = match (&self.camera, well_formed) {
            (Some(camera), true) if !t.positions.is_empty() => {
                let frames = evidence.keypoints_px.len();
                let n = t.positions.len();
                let rows: Vec<Vec<f64>> = (0..frames)
                    .map(|k| t.positions[(n.saturating_sub(frames) + k).min(n - 1)].clone())
                    .collect();
                Some(video::keypoints_in_view(
                    &self.embodiment,
                    camera,
                    &rows,
                    self.workspace.as_ref(),
                ))
            }
            _ => None,
        };
        let mut findings = video::findings(
            evidence,
            &self.keypoint_names,
            &self.video,
            in_view.as_deref(),
        );
        findings.extend(self.limits.findings(t));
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
