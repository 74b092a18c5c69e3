//! The simulated world as a [`Robot`]: observed through the third-person
//! camera, commanded with joint trajectories that the physics tracks.

use std::sync::{Arc, Mutex, MutexGuard};

use pa_core::embodiment::NamedCamera;
use pa_core::{
    Error, ExecutionReport, JointState, Observation, Result, Robot, RobotFailure, Trajectory, Video,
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
    /// Frames per second its camera films each execution at, if it does.
    film_fps: Option<f64>,
    filmed: Option<Video>,
}

impl SimRobot {
    /// A robot over `world`, seen by `camera` (one of its embodiment's).
    pub fn new(world: SharedWorld, camera: NamedCamera, render_options: RenderOptions) -> Self {
        Self {
            world,
            camera,
            render_options,
            film_fps: None,
            filmed: None,
        }
    }

    /// The same robot filming each execution with its camera at `fps`
    /// (rendering costs about as much as imagining a video).
    pub fn filming(mut self, fps: f64) -> Self {
        self.film_fps = Some(fps);
        self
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
            cameras: Vec::new(),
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
        let film = self
            .film_fps
            .map(|fps| Film::new(&self.camera, self.render_options, fps));
        let (report, video) = play_filmed(&mut w, trajectory, film)?;
        self.filmed = video;
        follow_check(w.embodiment(), trajectory, report)
    }

    fn take_execution_video(&mut self) -> Option<Video> {
        self.filmed.take()
    }
}

/// A camera filming an execution.
pub struct Film<'a> {
    camera: &'a NamedCamera,
    options: RenderOptions,
    fps: f64,
}

impl<'a> Film<'a> {
    /// `camera` filming at `fps`.
    pub fn new(camera: &'a NamedCamera, options: RenderOptions, fps: f64) -> Self {
        Self {
            camera,
            options,
            fps,
        }
    }

    fn frame(&self, w: &SimWorld) -> pa_core::Image {
        let scene = w.snapshot();
        render(
            w.embodiment(),
            &scene,
            &w.embodiment().place_camera(self.camera, &scene.joints),
            self.options,
        )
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
    play_filmed(w, trajectory, None).map(|(report, _)| report)
}

/// [`play`], with `film` (when given) rendering the camera at its rate
/// from the first instant on: the video of what was executed.
pub fn play_filmed(
    w: &mut SimWorld,
    trajectory: &Trajectory,
    film: Option<Film<'_>>,
) -> Result<(ExecutionReport, Option<Video>)> {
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
    let mut frames = Vec::new();
    for k in 0..=steps {
        if k % record_every == 0 {
            executed.times_s.push(k as f64 * STEP_S);
            executed.positions.push(w.joints().to_vec());
        }
        if let Some(f) = &film {
            // A frame for every 1/fps that has begun.
            if (frames.len() as f64) / f.fps <= k as f64 * STEP_S + 1e-9 {
                frames.push(f.frame(w));
            }
        }
        let command = trajectory.sample(t0 + k as f64 * STEP_S);
        let t = w.time_s();
        events.extend(
            w.step(&command)
                .into_iter()
                .map(|e| format!("t={t:.2}s {e}")),
        );
    }
    let video = film.map(|f| Video { frames, fps: f.fps });
    Ok((ExecutionReport::completed(executed, events), video))
}
