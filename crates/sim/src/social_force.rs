//! The CrowdNav family's social force (`crowd_nav/policy/social_force.py` of DS-RNN,
//! CrowdNav++ and HEIGHT, identical in all three; WORLDS.md §2): one human's next velocity
//! from the state at t.
//!
//! For human i at p with velocity v, goal g, preferred speed v_pref, radius r_i, and step Δt:
//! - e = (g − p)/‖g − p‖ and v_des = v_pref·e;
//! - driving = KI·(v_des − v);
//! - repulsion = Σ_j A·exp((r_i + r_j − d_ij)/B)·(p_i − p_j)/d_ij over every agent the human
//!   observes (the other humans; the robot only when it is visible), d_ij the distance of the
//!   centres;
//! - v' = v + Δt·(driving + repulsion), scaled to length v_pref when longer (then p += v'·Δt,
//!   as for every human, in [`crate::CrowdEnv::step`]);
//! - A = 2, B = 1, KI = 1 (CrowdNav++'s `config.sf`); no obstacle term.
//!
//! f64, with CrowdNav's operations in CrowdNav's order (`(dx/‖d‖)·v_pref`,
//! `A·exp(…)·(dx/d)`, `v + (driving + repulsion)·Δt`, `(v'_x/‖v'‖)·v_pref`), the observed
//! agents summed in CrowdNav's order (the other humans by index, then the robot); `exp` is
//! the platform libm's, where numpy's own SIMD `exp` may differ in a last bit. Read from
//! CrowdNav++ (Shuijing725/CrowdNav_Prediction_AttnGraph:
//! `crowd_nav/policy/social_force.py`, `crowd_nav/configs/config.py`, `get_human_actions`
//! in `crowd_sim/envs/crowd_sim.py`).
//! Where herd differs, both for inputs where CrowdNav's numbers are NaN:
//! - a human exactly at its goal (‖g − p‖ = 0) divides 0 by 0 in CrowdNav; here its desired
//!   velocity is zero, so the driving force brakes it (`KI·(0 − v)`);
//! - two agents at exactly one spot (d_ij = 0) divide by zero in CrowdNav; here that pair
//!   adds no repulsion (its direction is undefined).
//!
//! The code comment beside `A` in CrowdNav++ says 1.5; the value it uses is 2. For an
//! agent a human does not detect (`detect_visible` false), CrowdNav++ puts a "dummy" agent
//! far away in its observation, which still repels a little; herd's humans see every
//! agent they observe at all (CrowdNav++'s humans have a 2π field of view), so that case
//! does not arise until a world has a field of view for humans.

use crate::state::{FullState, ObservableState, norm};

/// Strength A of the repulsion (m/s²).
pub const A: f64 = 2.0;
/// Range B of the repulsion (m).
pub const B: f64 = 1.0;
/// KI, the inverse of the relaxation time of the driving force (1/s).
pub const KI: f64 = 1.0;

/// The velocity (m/s, world frame) human `me` takes for the next `time_step` (s), among the
/// agents it observes.
pub fn social_force_velocity<'a>(
    me: &FullState,
    others: impl Iterator<Item = &'a ObservableState>,
    time_step: f64,
) -> (f64, f64) {
    let (dx, dy) = (me.gx - me.px, me.gy - me.py);
    let dist_to_goal = norm(dx, dy);
    let (desired_vx, desired_vy) = if dist_to_goal > 0.0 {
        (
            (dx / dist_to_goal) * me.v_pref,
            (dy / dist_to_goal) * me.v_pref,
        )
    } else {
        (0.0, 0.0)
    };
    let driving_x = KI * (desired_vx - me.vx);
    let driving_y = KI * (desired_vy - me.vy);
    let (mut rep_x, mut rep_y) = (0.0, 0.0);
    for o in others {
        let (dx, dy) = (me.px - o.px, me.py - o.py);
        let d = norm(dx, dy);
        if d > 0.0 {
            let strength = A * ((me.radius + o.radius - d) / B).exp();
            rep_x += strength * (dx / d);
            rep_y += strength * (dy / d);
        }
    }
    let new_vx = me.vx + (driving_x + rep_x) * time_step;
    let new_vy = me.vy + (driving_y + rep_y) * time_step;
    let speed = norm(new_vx, new_vy);
    if speed > me.v_pref {
        (new_vx / speed * me.v_pref, new_vy / speed * me.v_pref)
    } else {
        (new_vx, new_vy)
    }
}
