//! How the robot moves under an action: one propagation for the world and for every
//! lookahead, so a prediction and the step it predicts cannot disagree.
//!
//! - Holonomic: `p ← p + a·dt`, `v ← a` (the paper's robot). A unicycle command
//!   `Rot { v, r }` given to a holonomic robot moves it at speed v along `θ + r` without
//!   turning it (CrowdNav's `ActionRot.velocity` read by a holonomic agent).
//! - Unicycle (CrowdNav's `ActionRot`): turn first, `θ ← θ + r` with `|r| ≤ π/4`, then move
//!   `p ← p + v·(cos θ, sin θ)·dt`; `v ← v·(cos θ, sin θ)`; θ is kept modulo 2π. A turn beyond
//!   ±π/4 is clamped to it: the robot cannot turn faster, whatever it is asked. A holonomic
//!   command `XY` given to a unicycle robot becomes the nearest command it can follow: turn
//!   toward the velocity (clamped to ±π/4) and drive at its speed ([`Kinematics::fit`]).

use serde::{Deserialize, Serialize};

use crate::state::{Action, FullState};

/// The largest turn of a unicycle robot in one step (rad): CrowdNav's rotation range is
/// `[−π/4, π/4]`.
pub const MAX_TURN: f64 = std::f64::consts::FRAC_PI_4;

/// Robot kinematics.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Kinematics {
    /// `p ← p + a·dt, v ← a` (the paper's robot).
    Holonomic,
    /// `θ ← θ + Δθ`, then move at speed v along θ (CrowdNav's `ActionRot`).
    Unicycle,
}

impl Kinematics {
    /// The name used in configs.
    pub fn as_str(self) -> &'static str {
        match self {
            Kinematics::Holonomic => "holonomic",
            Kinematics::Unicycle => "unicycle",
        }
    }

    /// `action` as a command this robot can follow, from heading `theta`: unchanged for a
    /// holonomic robot; for a unicycle robot, `Rot` with its turn clamped to ±π/4, and `XY`
    /// turned into `Rot { v: ‖a‖, r: clamp(atan2(a_y, a_x) − θ) }` (stop stays stop).
    pub fn fit(self, action: &Action, theta: f64) -> Action {
        match (self, *action) {
            (Kinematics::Holonomic, a) => a,
            (Kinematics::Unicycle, Action::Rot { v, r }) => Action::Rot {
                v,
                r: r.clamp(-MAX_TURN, MAX_TURN),
            },
            (Kinematics::Unicycle, Action::XY { vx, vy }) => {
                let v = vx.hypot(vy);
                if v == 0.0 {
                    return Action::Rot { v: 0.0, r: 0.0 };
                }
                let turn = wrap_angle(vy.atan2(vx) - theta);
                Action::Rot {
                    v,
                    r: turn.clamp(-MAX_TURN, MAX_TURN),
                }
            }
        }
    }

    /// The robot's state after `action` for one step of `dt` (s). Only position, velocity
    /// and heading change.
    pub fn propagate(self, robot: &FullState, action: &Action, dt: f64) -> FullState {
        let mut next = *robot;
        match self.fit(action, robot.theta) {
            Action::Rot { v, r } if self == Kinematics::Unicycle => {
                let theta = robot.theta + r;
                next.px = robot.px + theta.cos() * v * dt;
                next.py = robot.py + theta.sin() * v * dt;
                next.theta = theta.rem_euclid(std::f64::consts::TAU);
                next.vx = v * next.theta.cos();
                next.vy = v * next.theta.sin();
            }
            a => {
                let (vx, vy) = a.velocity(robot.theta);
                next.px = robot.px + vx * dt;
                next.py = robot.py + vy * dt;
                next.vx = vx;
                next.vy = vy;
            }
        }
        next
    }
}

/// `a` wrapped into `(−π, π]`.
pub fn wrap_angle(a: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    let w = a.rem_euclid(TAU);
    if w > PI { w - TAU } else { w }
}
