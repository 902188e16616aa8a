//! How the robot moves under an action: one propagation for the world and for every
//! lookahead, so a prediction and the step it predicts cannot disagree.
//!
//! The robot's signed speed is `s = vx·cos θ + vy·sin θ` (m/s) and its angular velocity
//! `FullState::omega` (rad/s); the kinematics that steer by changes ([`Action::Delta`]) read
//! their present motion from them, so they need no state beyond [`FullState`].
//!
//! - Holonomic: `p ← p + a·dt`, `v ← a` (the paper's robot). A unicycle command
//!   `Rot { v, r }` given to a holonomic robot moves it at speed v along `θ + r` without
//!   turning it (CrowdNav's `ActionRot.velocity` read by a holonomic agent). A change
//!   `Delta { dv, dr }` sets the speed to `clamp(‖v‖ + dv, 0, v_pref)` along the direction of
//!   motion (θ at rest) turned by `dr`; θ does not change.
//! - Unicycle (CrowdNav's `ActionRot`): turn first, `θ ← θ + r` with `|r| ≤ π/4`, then move
//!   `p ← p + v·(cos θ, sin θ)·dt`; `v ← v·(cos θ, sin θ)`; θ is kept modulo 2π. A turn beyond
//!   ±π/4 is clamped to it: the robot cannot turn faster, whatever it is asked. A holonomic
//!   command `XY` given to a unicycle robot becomes the nearest command it can follow: turn
//!   toward the velocity (clamped to ±π/4) and drive at its speed ([`Kinematics::fit`]). A
//!   change `Delta { dv, dr }` becomes `Rot { v: clamp(s + dv, ±v_pref), r: dr }`.
//! - DS-RNN's unicycle (`dsrnn_unicycle`, `crowd_sim/envs/utils/agent.py`): `Δv, Δθ` each
//!   clipped to ±0.1, `v ← clip(s + Δv, −v_pref, v_pref)` (DS-RNN clips to ±v_pref, which is 1
//!   in its configs), then the exact arc `p ← p + R·(sin(θ + Δθ) − sin θ, cos θ − cos(θ + Δθ))`
//!   with `R = v / (Δθ/dt)`; `θ ← (θ + Δθ) mod 2π`, `v ← v·(cos θ, sin θ)`, `ω ← Δθ/dt`. Its
//!   quirk is kept: for `|Δθ| <` [`DSRNN_STILL_TURN`] (1e-4 rad) R is 0 and the robot does not
//!   move (it still turns by Δθ and reports speed v), so it never drives a straight line.
//! - CrowdNav++'s unicycle (`crowdnav_pp_unicycle`): as DS-RNN's with `Δv ∈ [−0.1, 0.087]`
//!   and `Δθ ∈ ±0.06`. CrowdNav++ then passes the command through `smooth_action` (wheel
//!   speeds with a random delay, mimicking its TurtleBot for sim2real); herd does not.
//! - HEIGHT's TurtleBot 2 (`turtlebot`): `v ← clip(s + Δv, ±0.5)`, `ω ← clip(ω + Δω, ±1)`
//!   (changes limited to HEIGHT's discrete steps, `Δv ∈ ±0.05`, `Δω ∈ ±0.1`), then exact
//!   differential-drive motion over dt: `θ' = θ + ω·dt`, `p ← p + v·dt·sinc(ω·dt/2)·(cos,
//!   sin)(θ + ω·dt/2)` (the arc of radius v/ω, a straight line at ω = 0); `θ ← θ' mod 2π`,
//!   `v ← v·(cos θ, sin θ)`. HEIGHT moves its robot in PyBullet (wheel speeds (2v ∓ 0.23ω)/0.07
//!   clipped to ±11.5 rad/s, wheel noise, no motion in the first two steps); herd models the
//!   kinematics, not the physics engine.
//!
//! A command a robot cannot follow is fitted to the nearest one it can
//! ([`Kinematics::fit_state`]): an `XY` (or `Rot`) command given to a robot of changes turns
//! it toward the velocity and changes its speed toward the velocity's norm, within the limits
//! (so ORCA, social force and the linear policy drive every robot).

use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

use crate::state::{Action, FullState};

/// The largest turn of a unicycle robot in one step (rad): CrowdNav's rotation range is
/// `[−π/4, π/4]`.
pub const MAX_TURN: f64 = std::f64::consts::FRAC_PI_4;

/// DS-RNN's and CrowdNav++'s `epsilon` (rad): a unicycle turn `|Δθ|` below it gives the arc
/// radius 0, so the robot turns but does not move (their `compute_position`; kept).
pub const DSRNN_STILL_TURN: f64 = 1e-4;

/// HEIGHT's TurtleBot speed limit (m/s): `robot.v_max` = −`robot.v_min` = 0.5.
pub const TURTLEBOT_MAX_SPEED: f64 = 0.5;

/// HEIGHT's TurtleBot angular-velocity limit (rad/s): `robot.w_max` = −`robot.w_min` = 1.
pub const TURTLEBOT_MAX_OMEGA: f64 = 1.0;

/// Robot kinematics.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Kinematics {
    /// `p ← p + a·dt, v ← a` (the paper's robot).
    Holonomic,
    /// `θ ← θ + Δθ`, then move at speed v along θ (CrowdNav's `ActionRot`).
    Unicycle,
    /// DS-RNN's unicycle: `Delta { dv, dr: Δθ }` (each ±0.1), exact arcs (module doc).
    DsrnnUnicycle,
    /// CrowdNav++'s unicycle: as DS-RNN's with `Δv ∈ [−0.1, 0.087]`, `Δθ ∈ ±0.06`.
    CrowdnavPpUnicycle,
    /// HEIGHT's TurtleBot 2: `Delta { dv, dr: Δω }`, differential drive (module doc).
    Turtlebot,
}

/// The per-step limits of a robot that steers by changes ([`Action::Delta`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DeltaLimits {
    /// Smallest and largest change of speed in one step (m/s).
    pub dv: (f64, f64),
    /// Largest `|dr|`: a change of heading (rad) or, for the TurtleBot, of angular velocity
    /// (rad/s).
    pub dr: f64,
}

impl Kinematics {
    /// The name used in configs.
    pub fn as_str(self) -> &'static str {
        match self {
            Kinematics::Holonomic => "holonomic",
            Kinematics::Unicycle => "unicycle",
            Kinematics::DsrnnUnicycle => "dsrnn_unicycle",
            Kinematics::CrowdnavPpUnicycle => "crowdnav_pp_unicycle",
            Kinematics::Turtlebot => "turtlebot",
        }
    }

    /// Whether the robot has a heading that its motion follows (every kinematics but the
    /// holonomic one).
    pub fn has_heading(self) -> bool {
        self != Kinematics::Holonomic
    }

    /// The limits of [`Action::Delta`] for the kinematics that steer by changes; `None` for
    /// the holonomic and CrowdNav's unicycle robots.
    pub fn delta_limits(self) -> Option<DeltaLimits> {
        match self {
            Kinematics::Holonomic | Kinematics::Unicycle => None,
            Kinematics::DsrnnUnicycle => Some(DeltaLimits {
                dv: (-0.1, 0.1),
                dr: 0.1,
            }),
            Kinematics::CrowdnavPpUnicycle => Some(DeltaLimits {
                dv: (-0.1, 0.087),
                dr: 0.06,
            }),
            Kinematics::Turtlebot => Some(DeltaLimits {
                dv: (-0.05, 0.05),
                dr: 0.1,
            }),
        }
    }

    /// `action` as a command this robot can follow, from heading `theta` alone: unchanged
    /// for a holonomic robot; for a unicycle robot, `Rot` with its turn clamped to ±π/4, and
    /// `XY` turned into `Rot { v: ‖a‖, r: clamp(atan2(a_y, a_x) − θ) }` (stop stays stop);
    /// for a robot of changes, `Delta` clipped to its limits. What needs the robot's speed
    /// (a `Delta` for the unicycle, `XY` and `Rot` for a robot of changes) is left as it is:
    /// [`Kinematics::propagate`] fits it with [`Kinematics::fit_state`].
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
            (k, Action::Delta { dv, dr }) => match k.delta_limits() {
                Some(l) => Action::Delta {
                    dv: dv.clamp(l.dv.0, l.dv.1),
                    dr: dr.clamp(-l.dr, l.dr),
                },
                None => Action::Delta { dv, dr },
            },
            (_, a) => a,
        }
    }

    /// `action` as the command this robot follows from state `robot` over a step of `dt`
    /// (s): [`Kinematics::fit`], and what needs the robot's speed (module doc). A holonomic
    /// robot gets `XY` or `Rot`, a unicycle `Rot`, a robot of changes a `Delta` within its
    /// limits. `XY` and `Rot` given to a robot of changes turn it toward the velocity
    /// (`Rot { v, r }`: toward θ + r at speed v) and change its speed toward its norm: see
    /// [`Kinematics::steer_toward`].
    pub fn fit_state(self, action: &Action, robot: &FullState, dt: f64) -> Action {
        let theta = robot.theta;
        match (self, *action) {
            (Kinematics::Holonomic, Action::Delta { dv, dr }) => {
                let speed = robot.vx.hypot(robot.vy);
                let heading = if speed > 0.0 {
                    robot.vy.atan2(robot.vx)
                } else {
                    theta
                };
                let v = (speed + dv).clamp(0.0, robot.v_pref.max(0.0));
                let h = heading + dr;
                Action::XY {
                    vx: v * h.cos(),
                    vy: v * h.sin(),
                }
            }
            (Kinematics::Unicycle, Action::Delta { dv, dr }) => {
                let vmax = robot.v_pref.max(0.0);
                Action::Rot {
                    v: (signed_speed(robot) + dv).clamp(-vmax, vmax),
                    r: dr.clamp(-MAX_TURN, MAX_TURN),
                }
            }
            (Kinematics::Holonomic | Kinematics::Unicycle, a) => self.fit(&a, theta),
            (_, Action::Delta { .. }) => self.fit(action, theta),
            (_, Action::XY { vx, vy }) => {
                let v = vx.hypot(vy);
                let turn = if v == 0.0 {
                    0.0
                } else {
                    wrap_angle(vy.atan2(vx) - theta)
                };
                self.steer_toward(v, turn, robot, dt)
            }
            (_, Action::Rot { v, r }) => self.steer_toward(v, wrap_angle(r), robot, dt),
        }
    }

    /// The `Delta` that brings a robot of changes nearest to speed `v` (m/s) and a heading
    /// `turn` (rad) from its own, within one step's limits (`Delta { 0, 0 }` for the other
    /// kinematics).
    ///
    /// - Speed: `Δv = clip(v − s)`.
    /// - DS-RNN's and CrowdNav++'s unicycles: `Δθ = clip(turn)`; where that is below
    ///   [`DSRNN_STILL_TURN`] while the robot is to move (the new speed is not 0), the turn
    ///   becomes ±[`DSRNN_STILL_TURN`] (the sign of `turn`, + at 0): the nearest command that
    ///   moves the robot at all.
    /// - TurtleBot: the angular velocity that turns by `turn` and can still be braked to 0 at
    ///   the limits, `ω* = sign(turn)·min(|turn|/dt, √(2·α·|turn|), 1)` with `α = 0.1/dt`
    ///   rad/s², and `Δω = clip(ω* − ω)`.
    pub fn steer_toward(self, v: f64, turn: f64, robot: &FullState, dt: f64) -> Action {
        let Some(l) = self.delta_limits() else {
            return Action::Delta { dv: 0.0, dr: 0.0 };
        };
        let s = signed_speed(robot);
        let dv = (v - s).clamp(l.dv.0, l.dv.1);
        if self == Kinematics::Turtlebot {
            let alpha = l.dr / dt;
            let target = (turn.abs() / dt)
                .min((2.0 * alpha * turn.abs()).sqrt())
                .min(TURTLEBOT_MAX_OMEGA)
                .copysign(turn);
            let dr = (target - robot.omega).clamp(-l.dr, l.dr);
            return Action::Delta { dv, dr };
        }
        let mut dr = turn.clamp(-l.dr, l.dr);
        let (lo, hi) = self.speed_range(robot.v_pref);
        if dr.abs() < DSRNN_STILL_TURN && (s + dv).clamp(lo, hi) != 0.0 {
            dr = if turn < 0.0 {
                -DSRNN_STILL_TURN
            } else {
                DSRNN_STILL_TURN
            };
        }
        Action::Delta { dv, dr }
    }

    /// The range of the signed speed (m/s) a robot of changes keeps: ±v_pref for DS-RNN's
    /// and CrowdNav++'s unicycles, ±0.5 for the TurtleBot, `(−v_pref, v_pref)` otherwise.
    pub fn speed_range(self, v_pref: f64) -> (f64, f64) {
        let v = match self {
            Kinematics::Turtlebot => TURTLEBOT_MAX_SPEED,
            _ => v_pref.max(0.0),
        };
        (-v, v)
    }

    /// The robot's state after `action` for one step of `dt` (s). Position, velocity and
    /// heading change, and the angular velocity of the robots of changes.
    pub fn propagate(self, robot: &FullState, action: &Action, dt: f64) -> FullState {
        let mut next = *robot;
        match (self, self.fit_state(action, robot, dt)) {
            (Kinematics::Unicycle, Action::Rot { v, r }) => {
                let theta = robot.theta + r;
                next.px = robot.px + theta.cos() * v * dt;
                next.py = robot.py + theta.sin() * v * dt;
                next.theta = theta.rem_euclid(TAU);
                next.vx = v * next.theta.cos();
                next.vy = v * next.theta.sin();
            }
            (
                Kinematics::DsrnnUnicycle | Kinematics::CrowdnavPpUnicycle,
                Action::Delta { dv, dr },
            ) => self.arc(robot, dv, dr, dt, &mut next),
            (Kinematics::Turtlebot, Action::Delta { dv, dr }) => {
                differential_drive(robot, dv, dr, dt, &mut next)
            }
            (_, a) => {
                let (vx, vy) = a.velocity(robot.theta);
                next.px = robot.px + vx * dt;
                next.py = robot.py + vy * dt;
                next.vx = vx;
                next.vy = vy;
            }
        }
        next
    }

    /// The robot's motion in the step from `robot` to `next` under `action` (as
    /// [`Kinematics::propagate`] was given it), as the protocols' motion penalties read it
    /// ([`crate::RewardConfig::heading_change_penalty`]): the commanded signed speed, turn
    /// and angular velocity of the fitted command ([`Kinematics::fit_state`]), computed as
    /// `propagate` computes them.
    pub fn step_motion(
        self,
        robot: &FullState,
        action: &Action,
        next: &FullState,
        dt: f64,
    ) -> StepMotion {
        match (self, self.fit_state(action, robot, dt)) {
            (Kinematics::Unicycle, Action::Rot { v, r }) => StepMotion {
                speed: v,
                turn: r,
                omega: r / dt,
            },
            (
                Kinematics::DsrnnUnicycle | Kinematics::CrowdnavPpUnicycle,
                Action::Delta { dv, dr },
            ) => {
                let (lo, hi) = self.speed_range(robot.v_pref);
                StepMotion {
                    speed: (signed_speed(robot) + dv).clamp(lo, hi),
                    turn: dr,
                    omega: next.omega,
                }
            }
            (Kinematics::Turtlebot, Action::Delta { dv, .. }) => StepMotion {
                speed: (signed_speed(robot) + dv).clamp(-TURTLEBOT_MAX_SPEED, TURTLEBOT_MAX_SPEED),
                turn: next.omega * dt,
                omega: next.omega,
            },
            _ => StepMotion {
                speed: next.vx.hypot(next.vy),
                turn: 0.0,
                omega: 0.0,
            },
        }
    }

    /// DS-RNN's `compute_position` and `step` for the (fitted) change `dv`, `dr` (Δθ).
    fn arc(self, robot: &FullState, dv: f64, dr: f64, dt: f64, next: &mut FullState) {
        let (lo, hi) = self.speed_range(robot.v_pref);
        let v = (signed_speed(robot) + dv).clamp(lo, hi);
        let radius = if dr.abs() < DSRNN_STILL_TURN {
            0.0
        } else {
            v / (dr / dt)
        };
        let (th, th1) = (robot.theta, robot.theta + dr);
        next.px = robot.px - radius * th.sin() + radius * th1.sin();
        next.py = robot.py + radius * th.cos() - radius * th1.cos();
        next.theta = th1.rem_euclid(TAU);
        next.vx = v * next.theta.cos();
        next.vy = v * next.theta.sin();
        next.omega = dr / dt;
    }
}

/// The robot's motion in one step ([`Kinematics::step_motion`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepMotion {
    /// Signed speed along the heading (m/s; the holonomic robot's is its speed, ≥ 0).
    pub speed: f64,
    /// Change of heading (rad; 0 for the holonomic robot).
    pub turn: f64,
    /// Angular velocity (rad/s; 0 for the holonomic robot).
    pub omega: f64,
}

/// The TurtleBot's step for the (fitted) change `dv`, `dr` (Δω): exact differential drive.
fn differential_drive(robot: &FullState, dv: f64, dr: f64, dt: f64, next: &mut FullState) {
    let v = (signed_speed(robot) + dv).clamp(-TURTLEBOT_MAX_SPEED, TURTLEBOT_MAX_SPEED);
    let w = (robot.omega + dr).clamp(-TURTLEBOT_MAX_OMEGA, TURTLEBOT_MAX_OMEGA);
    let half = w * dt / 2.0;
    // The chord of the arc: 2·(v/ω)·sin(ω·dt/2), stable as ω → 0.
    let chord = if half == 0.0 {
        v * dt
    } else {
        v * dt * (half.sin() / half)
    };
    let mid = robot.theta + half;
    next.px = robot.px + chord * mid.cos();
    next.py = robot.py + chord * mid.sin();
    next.theta = (robot.theta + w * dt).rem_euclid(TAU);
    next.vx = v * next.theta.cos();
    next.vy = v * next.theta.sin();
    next.omega = w;
}

/// An agent's signed speed along its heading, `vx·cos θ + vy·sin θ` (m/s).
pub fn signed_speed(agent: &FullState) -> f64 {
    agent.vx * agent.theta.cos() + agent.vy * agent.theta.sin()
}

/// `a` wrapped into `(−π, π]`.
pub fn wrap_angle(a: f64) -> f64 {
    use std::f64::consts::PI;
    let w = a.rem_euclid(TAU);
    if w > PI { w - TAU } else { w }
}
