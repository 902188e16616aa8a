//! Action sets (SPEC §5).
//!
//! - Paper (default): 9 actions — stop, then speed `v_pref` at world-frame headings
//!   0°, 45°, …, 315°.
//! - CrowdNav: stop, then 5 speeds `(e^{(i+1)/5} − 1)/(e − 1)·v_pref` × 16 headings
//!   `2πk/16`, rotation-major (all speeds of heading 0 first… as CrowdNav's
//!   `build_action_space` iterates `for rotation … for speed …`), 81 in all.
//! - CrowdNav unicycle: `Rot(0, 0)`, then the same 5 speeds × 16 turns
//!   `linspace(−π/4, π/4, 16)` (endpoints included), rotation-major: 81 in all.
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
}

impl ActionSpace {
    /// The name used in configs.
    pub fn as_str(self) -> &'static str {
        match self {
            ActionSpace::Paper => "paper",
            ActionSpace::Crowdnav => "crowdnav",
            ActionSpace::CrowdnavUnicycle => "crowdnav_unicycle",
        }
    }

    /// The kinematics the set is made for.
    pub fn kinematics(self) -> Kinematics {
        match self {
            ActionSpace::Paper | ActionSpace::Crowdnav => Kinematics::Holonomic,
            ActionSpace::CrowdnavUnicycle => Kinematics::Unicycle,
        }
    }

    /// `Err` (naming both fields and the fix) when the set does not fit a robot of
    /// `kinematics`.
    pub fn check(self, kinematics: Kinematics, field: &str) -> Result<(), String> {
        if self.kinematics() == kinematics {
            return Ok(());
        }
        let fix = match kinematics {
            Kinematics::Unicycle => "use \"crowdnav_unicycle\"",
            Kinematics::Holonomic => {
                "use \"paper\" or \"crowdnav\", or set env.kinematics = \"unicycle\""
            }
        };
        Err(format!(
            "{field} = \"{}\" is a {} action set but env.kinematics = \"{}\": {fix}",
            self.as_str(),
            self.kinematics().as_str(),
            kinematics.as_str()
        ))
    }

    /// The stop action of the set's kinematics.
    pub fn stop(self) -> Action {
        match self.kinematics() {
            Kinematics::Holonomic => Action::STOP,
            Kinematics::Unicycle => Action::Rot { v: 0.0, r: 0.0 },
        }
    }

    /// The actions for a robot of preferred speed `v_pref` (m/s), stop first.
    pub fn build(self, v_pref: f64) -> Vec<Action> {
        let mut actions = vec![self.stop()];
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
