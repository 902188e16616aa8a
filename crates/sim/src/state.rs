//! Agent states and actions, in CrowdNav's terms and world-frame units (m, m/s, rad).

use serde::{Deserialize, Serialize};

use std::sync::Arc;

use crate::kinematics::Kinematics;
use crate::sensing::Obstacle;

/// Everything about an agent: CrowdNav's `FullState`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FullState {
    pub px: f64,
    pub py: f64,
    pub vx: f64,
    pub vy: f64,
    /// Disc radius (m).
    pub radius: f64,
    pub gx: f64,
    pub gy: f64,
    /// Preferred speed (m/s).
    pub v_pref: f64,
    /// Heading (rad); every kinematics but the holonomic one moves along it.
    pub theta: f64,
    /// Angular velocity (rad/s): the state of kinematics that steer by changing it (HEIGHT's
    /// TurtleBot); 0 for every other agent, and then not written, so records and
    /// observations keep their bytes.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub omega: f64,
}

fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

impl FullState {
    /// What other agents may see of this one.
    pub fn observable(&self) -> ObservableState {
        ObservableState {
            px: self.px,
            py: self.py,
            vx: self.vx,
            vy: self.vy,
            radius: self.radius,
        }
    }

    /// Distance to the goal (m).
    pub fn goal_distance(&self) -> f64 {
        norm(self.gx - self.px, self.gy - self.py)
    }
}

/// What an agent sees of another: CrowdNav's `ObservableState`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObservableState {
    pub px: f64,
    pub py: f64,
    pub vx: f64,
    pub vy: f64,
    pub radius: f64,
}

/// What a robot policy decides from: the robot's own full state (goal, v_pref and heading
/// included), what it sees of the humans, the time step and its kinematics. Any world can
/// give one (herd's [`crate::CrowdEnv::observation`], a Python env, another simulator).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Observation {
    pub robot: FullState,
    pub humans: Vec<ObservableState>,
    /// Δt (s).
    pub time_step: f64,
    pub kinematics: Kinematics,
    /// The world's static obstacles and walls this episode (shared with the world, not
    /// copied per step; empty in CrowdNav's worlds): the lookahead's predicted collisions
    /// with them. Not serialised.
    #[serde(skip)]
    pub obstacles: Arc<Vec<Obstacle>>,
}

impl Observation {
    /// No robot state yet (all zeros), no humans.
    pub fn empty(time_step: f64, kinematics: Kinematics) -> Observation {
        Observation {
            robot: FullState::default(),
            humans: Vec::new(),
            time_step,
            kinematics,
            obstacles: Arc::default(),
        }
    }

    /// Whether every number is finite (a NaN in a scene must be refused, not propagated).
    pub fn is_finite(&self) -> bool {
        let r = &self.robot;
        let robot = [
            r.px, r.py, r.vx, r.vy, r.radius, r.gx, r.gy, r.v_pref, r.theta, r.omega,
        ];
        robot
            .into_iter()
            .chain([self.time_step])
            .chain(
                self.humans
                    .iter()
                    .flat_map(|h| [h.px, h.py, h.vx, h.vy, h.radius]),
            )
            .all(f64::is_finite)
    }
}

/// A robot action.
///
/// `XY` is a holonomic velocity command (m/s, world frame). `Rot` is the unicycle command of
/// CrowdNav's `ActionRot`: speed `v` (m/s) along the heading after turning by `r` (rad).
/// `Delta` is a change of the robot's present motion: of its signed speed by `dv` (m/s) and,
/// by kinematics, of its heading by `dr` (Δθ, rad: DS-RNN's and CrowdNav++'s unicycles) or of
/// its angular velocity by `dr` (Δω, rad/s: HEIGHT's TurtleBot); see [`crate::kinematics`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Action {
    XY { vx: f64, vy: f64 },
    Rot { v: f64, r: f64 },
    Delta { dv: f64, dr: f64 },
}

impl Action {
    /// The stop action.
    pub const STOP: Action = Action::XY { vx: 0.0, vy: 0.0 };

    /// The world-frame velocity this action gives an agent of heading `theta`. A `Delta`
    /// changes a motion that the heading alone does not tell: this is the velocity it gives
    /// an agent at rest, `dv` along `θ + dr` (`dr` read as a turn);
    /// [`Action::velocity_from`] starts from the agent's speed, and the velocity a robot
    /// ends its step with, within its limits, is [`crate::Kinematics::propagate`]'s.
    pub fn velocity(&self, theta: f64) -> (f64, f64) {
        match *self {
            Action::XY { vx, vy } => (vx, vy),
            Action::Rot { v, r } => {
                let th = theta + r;
                (v * th.cos(), v * th.sin())
            }
            Action::Delta { dv, dr } => {
                let th = theta + dr;
                (dv * th.cos(), dv * th.sin())
            }
        }
    }

    /// The world-frame velocity this action gives `agent`: [`Action::velocity`] of its
    /// heading for `XY` and `Rot`; for `Delta`, speed `s + dv` along `θ + dr`, with `s` the
    /// agent's signed speed `vx·cos θ + vy·sin θ` (no limits, `dr` read as a turn).
    pub fn velocity_from(&self, agent: &FullState) -> (f64, f64) {
        match *self {
            Action::Delta { dv, dr } => {
                let v = crate::kinematics::signed_speed(agent) + dv;
                let th = agent.theta + dr;
                (v * th.cos(), v * th.sin())
            }
            a => a.velocity(agent.theta),
        }
    }

    /// True when every component is finite.
    pub fn is_finite(&self) -> bool {
        match *self {
            Action::XY { vx, vy } => vx.is_finite() && vy.is_finite(),
            Action::Rot { v, r } => v.is_finite() && r.is_finite(),
            Action::Delta { dv, dr } => dv.is_finite() && dr.is_finite(),
        }
    }
}

/// Euclidean norm of (x, y) as numpy's `linalg.norm` computes it: `sqrt(x·x + y·y)`.
#[inline]
pub fn norm(x: f64, y: f64) -> f64 {
    (x * x + y * y).sqrt()
}
