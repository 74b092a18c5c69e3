//! The simulated world as a [`Robot`]: observed through the third-person
//! camera, commanded with joint trajectories that the physics tracks.

use std::sync::{Arc, Mutex, MutexGuard};

use pa_core::embodiment::NamedCamera;
use pa_core::{
    Error, ExecutionReport, JointState, Observation, Result, Robot, RobotFailure, Trajectory,
};

use crate::render::{render, RenderOptions};
use crate::world::{SimWorld, STEP_S};

/// The one simulator shared by the robot, the oracle and the imagination model.
pub type SharedWorld = Arc<Mutex<SimWorld>>;

/// Locks the shared world, turning a poisoned lock into an error.
pub fn lock(world: &SharedWorld) -> Result<MutexGuard<'_, SimWorld>> {
    world.lock().map_err(|_| {
        Error::robot(
            RobotFailure::Internal,
            "the simulator panicked earlier; its state is lost",
        )
    })
}

/// Time the scene is left to settle after a trajectory ends, seconds.
pub const SETTLE_S: f64 = 0.4;
/// Rate at which executed joint positions are recorded, hertz.
pub const RECORD_HZ: f64 = 30.0;

/// The simulated bimanual robot.
pub struct SimRobot {
    world: SharedWorld,
    camera: NamedCamera,
    render_options: RenderOptions,
}

impl SimRobot {
    /// A robot over `world`, seen by `camera` (one of its embodiment's).
    pub fn new(world: SharedWorld, camera: NamedCamera, render_options: RenderOptions) -> Self {
        Self {
            world,
            camera,
            render_options,
        }
    }
}

impl Robot for SimRobot {
    fn name(&self) -> String {
        let name = self
            .world
            .lock()
            .map(|w| w.embodiment().name.clone())
            .unwrap_or_default();
        format!("simulated {name}")
    }

    fn joint_names(&self) -> Vec<String> {
        self.world
            .lock()
            .map(|w| w.embodiment().joint_names())
            .unwrap_or_default()
    }

    fn observe(&mut self) -> Result<Observation> {
        let w = lock(&self.world)?;
        let scene = w.snapshot();
        Ok(Observation {
            image: render(
                w.embodiment(),
                &scene,
                &w.embodiment().place_camera(&self.camera, &scene.joints),
                self.render_options,
            ),
            joints: JointState {
                names: w.embodiment().joint_names(),
                positions: scene.joints,
            },
        })
    }

    fn execute(&mut self, trajectory: &Trajectory) -> Result<ExecutionReport> {
        trajectory.validate()?;
        if trajectory
            .positions
            .iter()
            .flatten()
            .any(|v| !v.is_finite())
        {
            return Err(Error::robot(
                RobotFailure::Refused,
                "a joint target is not a finite number",
            ));
        }
        let mut w = lock(&self.world)?;
        let report = play(&mut w, trajectory)?;
        follow_check(w.embodiment(), trajectory, report)
    }
}

/// The execution monitor over what the simulated arms did: the same check a
/// real robot's driver makes (the arm joints followed within the path
/// tolerance and reached the goal), so a command the simulator could not
/// follow (one beyond its velocity limits) is an execution fault here too.
/// Grippers close on objects and the torso is not simulated as moving:
/// neither is monitored.
fn follow_check(
    e: &pa_core::Embodiment,
    commanded: &Trajectory,
    report: ExecutionReport,
) -> Result<ExecutionReport> {
    let names = e.joint_names();
    let tolerances = pa_core::Tolerances::default();
    let joints = (0..e.arms.len())
        .flat_map(|a| {
            let o = e.arm_offset(a);
            (o..o + e.arms[a].joint_names.len()).map(move |k| (a, k))
        })
        .map(|(a, k)| pa_core::MonitoredJoint {
            column: k,
            name: names[k].clone(),
            arm: e.arms[a].name.clone(),
            source: "the simulator".into(),
            tolerance: tolerances.of(&names[k]),
        })
        .collect();
    let monitor = pa_core::ExecutionMonitor::new(commanded, joints, &tolerances);
    let fault = report
        .executed
        .times_s
        .iter()
        .zip(&report.executed.positions)
        .find_map(|(t, q)| monitor.check_path(*t, q).err().map(|f| (*t, f)));
    let fault = fault.or_else(|| {
        let last = report.executed.positions.last()?;
        monitor
            .check_goal(f64::INFINITY, last)
            .err()
            .map(|f| (report.executed.duration_s(), f))
    });
    match fault {
        None => Ok(report),
        Some((at, f)) => {
            let keep = report.executed.times_s.partition_point(|t| *t <= at);
            let mut executed = report.executed;
            executed.times_s.truncate(keep);
            executed.positions.truncate(keep);
            Err(ExecutionReport::failed(executed, report.events, f))
        }
    }
}

/// Runs `trajectory` on `w` to its end (plus a short settling time) and
/// reports the measured joints and grasp events.
pub fn play(w: &mut SimWorld, trajectory: &Trajectory) -> Result<ExecutionReport> {
    let names = w.embodiment().joint_names();
    if trajectory.joint_names != names {
        return Err(Error::robot(
            RobotFailure::Refused,
            format!(
                "trajectory joints {:?} do not match the robot's {:?}",
                trajectory.joint_names, names
            ),
        ));
    }
    let t0 = trajectory.times_s.first().copied().unwrap_or(0.0);
    let duration = trajectory.duration_s() + SETTLE_S;
    let steps = (duration / STEP_S).ceil() as usize;
    let record_every = (1.0 / (RECORD_HZ * STEP_S)).round().max(1.0) as usize;
    let mut executed = Trajectory {
        joint_names: names,
        ..Default::default()
    };
    let mut events = Vec::new();
    for k in 0..=steps {
        if k % record_every == 0 {
            executed.times_s.push(k as f64 * STEP_S);
            executed.positions.push(w.joints().to_vec());
        }
        let command = trajectory.sample(t0 + k as f64 * STEP_S);
        let t = w.time_s();
        events.extend(
            w.step(&command)
                .into_iter()
                .map(|e| format!("t={t:.2}s {e}")),
        );
    }
    Ok(ExecutionReport::completed(executed, events))
}
