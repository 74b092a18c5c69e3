//! A real robot with a simulated twin: the embedded stand-in models see
//! and imagine the simulated scene, so every trajectory runs on the real
//! robot first and then in the twin, and the two must agree.

use pa_core::{
    Embodiment, ExecutionFault, ExecutionReport, FaultKind, Observation, Robot, Trajectory,
};

/// A real robot with the simulated world as its twin, for the embedded
/// stand-in models (which see and imagine the simulated scene): each
/// trajectory runs on the real robot first (its driver checks it and may
/// refuse it, ending the run), then in the twin. An observation is the
/// twin's frame with the real robot's joints (the grippers' from the twin,
/// whose grasps the stand-in models judge; the real grippers' openings are
/// in the executed records), so every trajectory starts where the
/// real robot is.
pub struct TwinRobot {
    real: Box<dyn Robot>,
    twin: Box<dyn Robot>,
    embodiment: Embodiment,
    /// Columns taken from the twin (the grippers).
    twin_columns: Vec<usize>,
    observed: bool,
}

/// Largest distance between the real robot's joints and its twin's after a
/// motion before the attempt is an execution failure, radians.
pub const TWIN_TOLERANCE_RAD: f64 = 0.1;

impl TwinRobot {
    /// `real`, mirrored by `twin`, for embodiment `e`.
    pub fn new(real: Box<dyn Robot>, twin: Box<dyn Robot>, e: &Embodiment) -> Self {
        let twin_columns = (0..e.arms.len())
            .map(|a| e.arm_offset(a) + e.arms[a].joint_names.len())
            .collect();
        Self {
            real,
            twin,
            embodiment: e.clone(),
            twin_columns,
            observed: false,
        }
    }
}

impl Robot for TwinRobot {
    fn name(&self) -> String {
        format!("{} (twin: {})", self.real.name(), self.twin.name())
    }

    fn joint_names(&self) -> Vec<String> {
        self.twin.joint_names()
    }

    fn observe(&mut self) -> pa_core::Result<Observation> {
        let real = self.real.observe()?;
        let mut twin = self.twin.observe()?;
        let apart = real
            .joints
            .positions
            .iter()
            .zip(&twin.joints.positions)
            .enumerate()
            .filter(|(k, _)| !self.twin_columns.contains(k))
            .map(|(k, (r, s))| (k, *r, *s))
            .max_by(|a, b| (a.1 - a.2).abs().total_cmp(&(b.1 - b.2).abs()));
        if let Some((k, r, s)) =
            apart.filter(|(_, r, s)| (r - s).abs() > crate::ahead::START_TOLERANCE_RAD)
        {
            let name = &twin.joints.names[k];
            if !self.observed {
                return Err(pa_core::Error::robot(
                    pa_core::RobotFailure::NotReady,
                    format!("the robot's {name} is at {r:.3} rad, its simulated twin's at {s:.3}: move the robot to the embodiment's ready pose first"),
                ));
            }
            tracing::warn!(
                "the robot and its twin differ by {:.3} rad at {name}",
                (r - s).abs()
            );
        }
        self.observed = true;
        // The twin's frame drives the embedded models; the robot's own
        // cameras' frames go into the record beside it.
        twin.cameras = real.cameras;
        for (k, q) in twin.joints.positions.iter_mut().enumerate() {
            if !self.twin_columns.contains(&k) {
                *q = real.joints.positions[k];
            }
        }
        Ok(twin)
    }

    /// The real robot first (a fault there ends the attempt before the
    /// twin moves), then the twin; robot and twin must end within
    /// [`TWIN_TOLERANCE_RAD`] of each other, or the attempt is an execution
    /// failure: the twin's scene no longer shows the robot's.
    fn execute(&mut self, t: &Trajectory) -> pa_core::Result<ExecutionReport> {
        let real = self.real.execute(t)?;
        let twin = self.twin.execute(t)?;
        let mut events: Vec<String> = twin.events;
        events.extend(real.events.iter().map(|e| format!("robot: {e}")));
        let executed = if real.executed.times_s.is_empty() {
            twin.executed.clone()
        } else {
            real.executed.clone()
        };
        let apart = match (
            real.executed.positions.last(),
            twin.executed.positions.last(),
        ) {
            (Some(r), Some(s)) => (0..r.len().min(s.len()))
                .filter(|k| !self.twin_columns.contains(k))
                .map(|k| (k, r[k], s[k]))
                .max_by(|a, b| (a.1 - a.2).abs().total_cmp(&(b.1 - b.2).abs())),
            _ => None,
        };
        if let Some((k, r, s)) = apart.filter(|(_, r, s)| (r - s).abs() > TWIN_TOLERANCE_RAD) {
            let e = &self.embodiment;
            let arm = (0..e.arms.len())
                .find(|&a| {
                    (e.arm_offset(a)..=e.arm_offset(a) + e.arms[a].joint_names.len()).contains(&k)
                })
                .map_or_else(|| "torso".to_string(), |a| e.arms[a].name.clone());
            let fault = ExecutionFault {
                kind: FaultKind::TwinMismatch,
                arm: Some(arm),
                source: Some(self.real.name()),
                joint: Some(t.joint_names[k].clone()),
                commanded_rad: Some(s),
                measured_rad: Some(r),
                at_s: Some(real.executed.duration_s()),
                message: format!(
                    "the robot and its simulated twin ended {:.3} rad apart (at most {TWIN_TOLERANCE_RAD} rad); the twin's scene no longer shows the robot's",
                    (r - s).abs()
                ),
            };
            return Err(ExecutionReport::failed(executed, events, fault));
        }
        Ok(ExecutionReport::completed(executed, events))
    }
}
