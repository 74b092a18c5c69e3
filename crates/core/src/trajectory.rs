//! Named joint vectors, limits and time-stamped trajectories.

use serde::{Deserialize, Serialize};

use crate::{Error, Result};

/// Joint positions with the names of the joints they belong to.
/// Revolute joints in radians, prismatic joints (gripper openings) in metres.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct JointState {
    /// Joint names, one per position.
    pub names: Vec<String>,
    /// Positions in radians or metres.
    pub positions: Vec<f64>,
}

impl JointState {
    /// The position of the joint called `name`.
    pub fn get(&self, name: &str) -> Option<f64> {
        self.names
            .iter()
            .position(|n| n == name)
            .map(|i| self.positions[i])
    }
}

/// Position, velocity and acceleration limits of one joint.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct JointLimits {
    /// Lowest position (rad or m).
    pub lower: f64,
    /// Highest position (rad or m).
    pub upper: f64,
    /// Largest speed (rad/s or m/s).
    pub velocity: f64,
    /// Largest acceleration (rad/s^2 or m/s^2).
    pub acceleration: f64,
}

/// Joint positions over time.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Trajectory {
    /// Joint names, one per column of `positions`.
    pub joint_names: Vec<String>,
    /// Time of each waypoint in seconds from the start, increasing.
    pub times_s: Vec<f64>,
    /// One row of joint positions per waypoint.
    pub positions: Vec<Vec<f64>>,
}

impl Trajectory {
    /// Checks that rows and names agree and that time increases.
    pub fn validate(&self) -> Result<()> {
        if self.times_s.len() != self.positions.len() {
            return Err(Error::Invalid(format!(
                "{} times but {} waypoints",
                self.times_s.len(),
                self.positions.len()
            )));
        }
        if let Some(row) = self
            .positions
            .iter()
            .find(|r| r.len() != self.joint_names.len())
        {
            return Err(Error::Invalid(format!(
                "a waypoint has {} positions for {} joints",
                row.len(),
                self.joint_names.len()
            )));
        }
        if self.times_s.windows(2).any(|w| w[1] <= w[0]) {
            return Err(Error::Invalid("waypoint times do not increase".into()));
        }
        Ok(())
    }

    /// Duration in seconds (0 for fewer than two waypoints).
    pub fn duration_s(&self) -> f64 {
        match (self.times_s.first(), self.times_s.last()) {
            (Some(a), Some(b)) => b - a,
            _ => 0.0,
        }
    }

    /// Joint positions at time `t_s`, linearly interpolated and held at the ends.
    pub fn sample(&self, t_s: f64) -> Vec<f64> {
        let n = self.times_s.len();
        if n == 0 {
            return Vec::new();
        }
        if t_s <= self.times_s[0] {
            return self.positions[0].clone();
        }
        if t_s >= self.times_s[n - 1] {
            return self.positions[n - 1].clone();
        }
        let k = self.times_s.partition_point(|&t| t <= t_s);
        let (t0, t1) = (self.times_s[k - 1], self.times_s[k]);
        let a = (t_s - t0) / (t1 - t0);
        self.positions[k - 1]
            .iter()
            .zip(&self.positions[k])
            .map(|(p0, p1)| p0 + a * (p1 - p0))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sample_interpolates_and_holds_ends() {
        let t = Trajectory {
            joint_names: vec!["a".into()],
            times_s: vec![0.0, 1.0, 3.0],
            positions: vec![vec![0.0], vec![1.0], vec![-1.0]],
        };
        t.validate().unwrap();
        assert_eq!(t.sample(-1.0), vec![0.0]);
        assert_eq!(t.sample(0.5), vec![0.5]);
        assert_eq!(t.sample(2.0), vec![0.0]);
        assert_eq!(t.sample(9.0), vec![-1.0]);
        assert_eq!(t.duration_s(), 3.0);
    }

    #[test]
    fn validate_rejects_bad_shapes() {
        let mut t = Trajectory {
            joint_names: vec!["a".into()],
            times_s: vec![0.0, 0.0],
            positions: vec![vec![0.0], vec![1.0]],
        };
        assert!(t.validate().is_err());
        t.times_s[1] = 1.0;
        t.positions[1].push(2.0);
        assert!(t.validate().is_err());
    }
}
