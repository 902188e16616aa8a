//! Action sets (SPEC §5).
//!
//! - Paper (default): 9 actions — stop, then speed `v_pref` at world-frame headings
//!   0°, 45°, …, 315°.
//! - CrowdNav: stop, then 5 speeds `(e^{(i+1)/5} − 1)/(e − 1)·v_pref` × 16 headings
//!   `2πk/16`, rotation-major (all speeds of heading 0 first… as CrowdNav's
//!   `build_action_space` iterates `for rotation … for speed …`), 81 in all.
//! - CrowdNav unicycle: `Rot(0, 0)`, then the same 5 speeds × 16 turns
//!   `linspace(−π/4, π/4, 16)` (endpoints included), rotation-major: 81 in all.
//! - TurtleBot (HEIGHT's `action_convert`): 9 changes `Delta { dv, dr: Δω }`, Δv-major in
//!   HEIGHT's order, `(Δv, Δω) ∈ {+0.05, 0, −0.05} m/s × {+0.1, 0, −0.1} rad/s`: index
//!   `3·i + j` for the i-th Δv and the j-th Δω, so `(0, 0)` (keep the present motion) is
//!   index 4 and no action stops the robot at once.
//!
//! DS-RNN's and CrowdNav++'s unicycles have no discrete set: both act continuously
//! (`batch::continuous_action`), and a grid of their changes would put Δθ = 0 in it, which
//! by their quirk ([`crate::kinematics::DSRNN_STILL_TURN`]) holds the robot still.
//!
//! Each set is made for one kinematics ([`ActionSpace::kinematics`]); a config that pairs a
//! set with a robot of the other kinematics is refused ([`ActionSpace::check`]).

use serde::{Deserialize, Serialize};

use crate::kinematics::{Kinematics, MAX_TURN};
use crate::state::Action;

/// Which discrete action set.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ActionSpace {
    /// The paper's 9 actions.
    Paper,
    /// CrowdNav's 81 holonomic actions.
    Crowdnav,
    /// CrowdNav's 81 unicycle actions (turn, then drive).
    CrowdnavUnicycle,
    /// HEIGHT's 9 TurtleBot actions (changes of speed and angular velocity).
    Turtlebot,
}

/// HEIGHT's TurtleBot speed changes (m/s), in its order.
pub const TURTLEBOT_DV: [f64; 3] = [0.05, 0.0, -0.05];

/// HEIGHT's TurtleBot angular-velocity changes (rad/s), in its order.
pub const TURTLEBOT_DOMEGA: [f64; 3] = [0.1, 0.0, -0.1];

impl ActionSpace {
    /// The name used in configs.
    pub fn as_str(self) -> &'static str {
        match self {
            ActionSpace::Paper => "paper",
            ActionSpace::Crowdnav => "crowdnav",
            ActionSpace::CrowdnavUnicycle => "crowdnav_unicycle",
            ActionSpace::Turtlebot => "turtlebot",
        }
    }

    /// The kinematics the set is made for.
    pub fn kinematics(self) -> Kinematics {
        match self {
            ActionSpace::Paper | ActionSpace::Crowdnav => Kinematics::Holonomic,
            ActionSpace::CrowdnavUnicycle => Kinematics::Unicycle,
            ActionSpace::Turtlebot => Kinematics::Turtlebot,
        }
    }

    /// `Err` (naming both fields and the fix) when the set does not fit a robot of
    /// `kinematics`.
    pub fn check(self, kinematics: Kinematics, field: &str) -> Result<(), String> {
        if self.kinematics() == kinematics {
            return Ok(());
        }
        let fix = match kinematics {
            Kinematics::Unicycle => "use \"crowdnav_unicycle\"".to_string(),
            Kinematics::Turtlebot => "use \"turtlebot\"".to_string(),
            Kinematics::Holonomic => format!(
                "use \"paper\" or \"crowdnav\", or set env.kinematics = \"{}\"",
                self.kinematics().as_str()
            ),
            Kinematics::DsrnnUnicycle | Kinematics::CrowdnavPpUnicycle => format!(
                "it has no discrete action set: use continuous commands (Python: \
                 continuous=True), or set env.kinematics = \"{}\"",
                self.kinematics().as_str()
            ),
        };
        Err(format!(
            "{field} = \"{}\" is a {} action set but env.kinematics = \"{}\": {fix}",
            self.as_str(),
            self.kinematics().as_str(),
            kinematics.as_str()
        ))
    }

    /// The stop action of the set's kinematics. A TurtleBot cannot stop within a step: its
    /// stop is [`Action::STOP`], which its kinematics fits to braking at its limits
    /// ([`Kinematics::fit_state`]); it is not one of the set's actions.
    pub fn stop(self) -> Action {
        match self.kinematics() {
            Kinematics::Unicycle => Action::Rot { v: 0.0, r: 0.0 },
            _ => Action::STOP,
        }
    }

    /// The actions for a robot of preferred speed `v_pref` (m/s), stop first (the
    /// TurtleBot's 9 changes in HEIGHT's order, which do not depend on `v_pref`).
    pub fn build(self, v_pref: f64) -> Vec<Action> {
        let mut actions = match self {
            ActionSpace::Turtlebot => Vec::with_capacity(9),
            _ => vec![self.stop()],
        };
        match self {
            ActionSpace::Paper => {
                for k in 0..8 {
                    let h = k as f64 * std::f64::consts::FRAC_PI_4;
                    actions.push(Action::XY {
                        vx: h.cos() * v_pref,
                        vy: h.sin() * v_pref,
                    });
                }
            }
            ActionSpace::Crowdnav => {
                let speeds = crowdnav_speeds(v_pref);
                // numpy's linspace(0, 2π, 16, endpoint=False): k · (2π / 16).
                let step = 2.0 * std::f64::consts::PI / 16.0;
                for k in 0..16 {
                    let rot = k as f64 * step;
                    for &s in &speeds {
                        actions.push(Action::XY {
                            vx: s * rot.cos(),
                            vy: s * rot.sin(),
                        });
                    }
                }
            }
            ActionSpace::CrowdnavUnicycle => {
                let speeds = crowdnav_speeds(v_pref);
                // numpy's linspace(−π/4, π/4, 16): start + k·step, the last exactly π/4.
                let (lo, hi) = (-MAX_TURN, MAX_TURN);
                let step = (hi - lo) / 15.0;
                for k in 0..16 {
                    let r = if k == 15 { hi } else { lo + k as f64 * step };
                    for &v in &speeds {
                        actions.push(Action::Rot { v, r });
                    }
                }
            }
            ActionSpace::Turtlebot => {
                for dv in TURTLEBOT_DV {
                    for dr in TURTLEBOT_DOMEGA {
                        actions.push(Action::Delta { dv, dr });
                    }
                }
            }
        }
        actions
    }
}

/// CrowdNav's 5 exponentially spaced speeds `(e^{(i+1)/5} − 1)/(e − 1)·v_pref`.
fn crowdnav_speeds(v_pref: f64) -> Vec<f64> {
    let e = std::f64::consts::E;
    (0..5)
        .map(|i| ((((i + 1) as f64) / 5.0).exp() - 1.0) / (e - 1.0) * v_pref)
        .collect()
}
