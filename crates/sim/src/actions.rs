//! Action sets (SPEC §5).
//!
//! - Paper (default): 9 actions — stop, then speed `v_pref` at world-frame headings
//!   0°, 45°, …, 315°.
//! - CrowdNav: stop, then 5 speeds `(e^{(i+1)/5} − 1)/(e − 1)·v_pref` × 16 headings
//!   `2πk/16`, rotation-major (all speeds of heading 0 first… as CrowdNav's
//!   `build_action_space` iterates `for rotation … for speed …`), 81 in all.

use serde::{Deserialize, Serialize};

use crate::state::Action;

/// Which discrete action set.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ActionSpace {
    /// The paper's 9 actions.
    Paper,
    /// CrowdNav's 81 holonomic actions.
    Crowdnav,
}

impl ActionSpace {
    /// The actions for a robot of preferred speed `v_pref` (m/s), stop first.
    pub fn build(self, v_pref: f64) -> Vec<Action> {
        let mut actions = vec![Action::STOP];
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
                let e = std::f64::consts::E;
                let speeds: Vec<f64> = (0..5)
                    .map(|i| ((((i + 1) as f64) / 5.0).exp() - 1.0) / (e - 1.0) * v_pref)
                    .collect();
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
        }
        actions
    }
}
