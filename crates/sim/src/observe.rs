//! The robot-centric joint state (paper eq. 1; CrowdNav's `rotate`), in f32.
//!
//! With `rot = atan2(g_y − p_y, g_x − p_x)` and `R(−rot)` turning world vectors into the frame
//! whose x-axis points at the goal, each human i gives one row of 13 values:
//! `[d_g, v_pref, θ', r, v'_x, v'_y, p'^i_x, p'^i_y, v'^i_x, v'^i_y, r^i, d^i, r + r^i]`,
//! where `v' = (v_x cos + v_y sin, v_y cos − v_x sin)` (likewise for the human's velocity and
//! its position relative to the robot), `θ' = 0` for a holonomic robot (`θ − rot` for a
//! unicycle), `d_g = ‖g − p‖` and `d^i = ‖p − p^i‖`. The first 6 values are the robot's self
//! state. Every input is rounded to f32 first and the arithmetic is f32, as CrowdNav's torch
//! code does. It is a pure function of (world-frame joint state, goal), which is what lets
//! hindsight relabelling recompute states for a new goal.

use crate::state::{FullState, ObservableState};

/// Values per row.
pub const ROW: usize = 13;
/// Values of the robot's self state at the start of each row.
pub const SELF_DIM: usize = 6;

/// Robot-centric rows of (robot, humans) for the goal `(gx, gy)`, appended to `out`
/// (`humans.len()` rows of [`ROW`] values). `unicycle` selects θ' = θ − rot.
pub fn rotate_into(
    robot: &FullState,
    goal: (f64, f64),
    humans: &[ObservableState],
    unicycle: bool,
    out: &mut Vec<f32>,
) {
    let px = robot.px as f32;
    let py = robot.py as f32;
    let dx = goal.0 as f32 - px;
    let dy = goal.1 as f32 - py;
    let rot = dy.atan2(dx);
    let (sin, cos) = (rot.sin(), rot.cos());
    let dg = (dx * dx + dy * dy).sqrt();
    let vx0 = robot.vx as f32;
    let vy0 = robot.vy as f32;
    let vx = vx0 * cos + vy0 * sin;
    let vy = vy0 * cos - vx0 * sin;
    let radius = robot.radius as f32;
    let theta = if unicycle {
        robot.theta as f32 - rot
    } else {
        0.0
    };
    let v_pref = robot.v_pref as f32;
    for h in humans {
        let hx = h.px as f32;
        let hy = h.py as f32;
        let hvx = h.vx as f32;
        let hvy = h.vy as f32;
        let r1 = h.radius as f32;
        let vx1 = hvx * cos + hvy * sin;
        let vy1 = hvy * cos - hvx * sin;
        let px1 = (hx - px) * cos + (hy - py) * sin;
        let py1 = (hy - py) * cos - (hx - px) * sin;
        let ax = px - hx;
        let ay = py - hy;
        let da = (ax * ax + ay * ay).sqrt();
        out.extend_from_slice(&[
            dg,
            v_pref,
            theta,
            radius,
            vx,
            vy,
            px1,
            py1,
            vx1,
            vy1,
            r1,
            da,
            radius + r1,
        ]);
    }
}

/// [`rotate_into`] for the robot's own goal, into a fresh vector.
pub fn rotate(robot: &FullState, humans: &[ObservableState], unicycle: bool) -> Vec<f32> {
    let mut out = Vec::with_capacity(humans.len() * ROW);
    rotate_into(robot, (robot.gx, robot.gy), humans, unicycle, &mut out);
    out
}

/// The robot's self state alone, for a world with no humans (the 6 values every row starts
/// with, computed as in [`rotate_into`]).
pub fn self_state(robot: &FullState, goal: (f64, f64), unicycle: bool) -> [f32; SELF_DIM] {
    let dummy = [ObservableState {
        px: robot.px,
        py: robot.py,
        vx: 0.0,
        vy: 0.0,
        radius: 0.0,
    }];
    let mut row = Vec::with_capacity(ROW);
    rotate_into(robot, goal, &dummy, unicycle, &mut row);
    let mut s = [0.0; SELF_DIM];
    s.copy_from_slice(&row[..SELF_DIM]);
    s
}
