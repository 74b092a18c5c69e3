//! Which robot executes an episode: the simulated world, a real driver
//! alone (remote models see its camera), or a real driver with the
//! simulated world as its twin (the embedded models imagine and judge in
//! the twin).

use pa_agent::TwinRobot;
use pa_core::{Cancel, Embodiment, Robot};
use pa_robots::open::DriverRequest;
use pa_robots::safety::FIRST_USE_SPEED_SCALE;
use pa_robots::RobotError;

use crate::EpisodeError;

/// The robot of an episode: the simulated world (no driver) or a real one.
#[derive(Clone, Debug, Default)]
pub struct RobotChoice {
    /// The driver, when a real robot executes.
    pub driver: Option<DriverRequest>,
}

impl RobotChoice {
    /// Whether a real driver executes.
    pub fn is_real(&self) -> bool {
        self.driver.is_some()
    }

    /// Whether the real driver only checks and logs.
    pub fn dry_run(&self) -> bool {
        self.driver.as_ref().is_some_and(|d| d.dry_run)
    }

    /// The speed scale when none is given: the limits in full in the
    /// simulator, a quarter of them on a real robot.
    pub fn default_speed_scale(&self) -> f64 {
        if self.is_real() {
            FIRST_USE_SPEED_SCALE
        } else {
            1.0
        }
    }

    /// What can be checked before any work starts (the camera source, the
    /// settings file).
    pub fn preflight(&self, e: &Embodiment) -> Result<(), RobotError> {
        match &self.driver {
            Some(d) => d.preflight(e),
            None => Ok(()),
        }
    }
}

impl RobotChoice {
    /// The driver, connected (or set up for its dry run), or `None` for
    /// the simulated robot.
    pub fn connect(
        &self,
        e: &Embodiment,
        speed_scale: f64,
        cancel: &Cancel,
    ) -> Result<Option<Box<dyn Robot>>, EpisodeError> {
        let Some(request) = &self.driver else {
            return Ok(None);
        };
        request
            .open(e, speed_scale, cancel)
            .map(Some)
            .map_err(|source| EpisodeError::Connect {
                address: request.address.describe(),
                source,
            })
    }
}

/// The loop's robot: `sim` when no driver is chosen; else the driver,
/// connected (or set up for its dry run), alone or with `sim` as its twin
/// when the embedded world model imagines in the simulated world.
pub fn loop_robot(
    choice: &RobotChoice,
    e: &Embodiment,
    sim: Box<dyn Robot>,
    embedded_world_model: bool,
    speed_scale: f64,
    cancel: &Cancel,
) -> Result<Box<dyn Robot>, EpisodeError> {
    let Some(driver) = choice.connect(e, speed_scale, cancel)? else {
        return Ok(sim);
    };
    Ok(if embedded_world_model {
        Box::new(TwinRobot::new(driver, sim, e))
    } else {
        driver
    })
}
