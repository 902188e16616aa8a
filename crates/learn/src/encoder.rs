//! Joint-state encoders: the rows a value network reads, from the robot's full state, its
//! goal, the humans' observable states and the robot's kinematics.
//!
//! An [`Encoder`] turns one joint state into `rows × row_dim` f32 values (at least one row),
//! and the lookahead's candidates (the robot after each action, the humans predicted after
//! it) into one batch. Each network kind has its encoder (`ModelConfig::encoder`):
//! - [`Rotate`]: SARL's and CADRL's 13-value robot-centric rows (paper eq. 1,
//!   `herd_sim::observe::rotate_into`), one per human in the world's order.
//!
//! A world with no humans is encoded as one placeholder human at rest
//! [`PLACEHOLDER_DISTANCE`] behind the robot (away from the goal, radius 0.3): every network
//! needs at least one row per sample, and a distant human is the in-distribution way of
//! saying "nobody near".

use herd_sim::observe::{ROW, rotate_into};
use herd_sim::state::norm;
use herd_sim::{FullState, Kinematics, ObservableState, Observation};

/// Distance (m) of the placeholder human used when the world has no humans.
pub const PLACEHOLDER_DISTANCE: f64 = 10.0;

/// Turns joint states into a value network's rows.
pub trait Encoder: Send + Sync + std::fmt::Debug {
    /// Values per row.
    fn row_dim(&self) -> usize;

    /// The rows of (robot, humans) for `goal`, appended to `out`; returns the number of rows
    /// (at least 1).
    fn encode(
        &self,
        robot: &FullState,
        goal: (f64, f64),
        humans: &[ObservableState],
        out: &mut Vec<f32>,
    ) -> usize;

    /// The rows of every lookahead candidate k — the robot `robots[k]` (for its own goal) and
    /// the humans `humans[k·n..(k+1)·n]` predicted after action k — appended to `out` in
    /// order; returns the rows per candidate. `now` is the observation decided from (the
    /// encoders that order or map humans by the present state read it).
    fn encode_candidates(
        &self,
        _now: &Observation,
        robots: &[FullState],
        humans: &[ObservableState],
        out: &mut Vec<f32>,
    ) -> usize {
        let n = humans.len() / robots.len().max(1);
        let mut rows = 0;
        for (k, r) in robots.iter().enumerate() {
            rows = self.encode(r, (r.gx, r.gy), &humans[k * n..(k + 1) * n], out);
        }
        rows
    }
}

/// The one placeholder human of a world without humans, for `robot` heading to `goal`.
pub fn placeholder(robot: &FullState, goal: (f64, f64)) -> ObservableState {
    let gx = goal.0 - robot.px;
    let gy = goal.1 - robot.py;
    let d = norm(gx, gy);
    let (ux, uy) = if d > 0.0 {
        (gx / d, gy / d)
    } else {
        (0.0, 1.0)
    };
    ObservableState {
        px: robot.px - PLACEHOLDER_DISTANCE * ux,
        py: robot.py - PLACEHOLDER_DISTANCE * uy,
        vx: 0.0,
        vy: 0.0,
        radius: 0.3,
    }
}

/// SARL's (and CADRL's) encoder: one 13-value robot-centric row per human, in the world's
/// order; `θ' = θ − rot` for a unicycle robot, 0 for a holonomic one.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Rotate {
    pub kinematics: Kinematics,
}

impl Encoder for Rotate {
    fn row_dim(&self) -> usize {
        ROW
    }

    fn encode(
        &self,
        robot: &FullState,
        goal: (f64, f64),
        humans: &[ObservableState],
        out: &mut Vec<f32>,
    ) -> usize {
        let unicycle = self.kinematics == Kinematics::Unicycle;
        if humans.is_empty() {
            rotate_into(robot, goal, &[placeholder(robot, goal)], unicycle, out);
            1
        } else {
            rotate_into(robot, goal, humans, unicycle, out);
            humans.len()
        }
    }
}
