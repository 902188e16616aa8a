//! CrowdNav's `ORCA.predict`: one agent's ORCA action given what it sees.
//!
//! CrowdNav builds an RVO2 simulator per agent with the agent itself as agent 0 (radius
//! `r + 0.01 + safety_space`, max speed its own `v_pref`) and every agent it sees after it
//! (radius `r_i + 0.01 + safety_space`, max speed 1), neighbour distance 10 m, at most 10
//! neighbours, τ = τo = 5 s, and returns agent 0's new velocity after one `doStep`. The
//! preferred velocity is `g − p`, divided by its norm when that exceeds 1 (not scaled by
//! v_pref), computed in f64 and rounded to f32 at the API boundary, as Python-RVO2 does.
//! Only agent 0's velocity is used, and it depends only on the others' current positions and
//! velocities (and the world's static obstacles, RVO2's obstacle lines with τo = 5 s, in
//! worlds that have them), so herd computes that one solve directly ([`herd_orca::compute_new_velocity`])
//! instead of stepping a whole simulator: the same numbers, bit for bit.

use herd_orca::{
    AgentParams, Neighbor, Obstacle, PolygonBox, Scratch, Vector2, add_obstacle,
    compute_new_velocity, insert_neighbor, obstacle_neighbors_boxed,
};

use crate::state::{FullState, ObservableState, norm};

/// A world's static obstacles as ORCA sees them: RVO2's vertex list (f32) and each
/// polygon's bounding box, so a neighbour search passes over far polygons
/// ([`herd_orca::obstacle_neighbors_boxed`]: the same edges as RVO2's search).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct OrcaObstacles {
    pub edges: Vec<Obstacle>,
    pub boxes: Vec<PolygonBox>,
}

impl OrcaObstacles {
    /// Adds one polygon (2 vertices: a segment), as RVO2's `addObstacle`.
    pub fn push(&mut self, vertices: &[Vector2]) {
        let first = self.edges.len();
        if add_obstacle(&mut self.edges, vertices).is_some() {
            self.boxes
                .push(PolygonBox::of(&self.edges, first, self.edges.len()));
        }
    }

    pub fn is_empty(&self) -> bool {
        self.edges.is_empty()
    }
}

/// CrowdNav's ORCA parameters.
pub const NEIGHBOR_DIST: f32 = 10.0;
pub const MAX_NEIGHBORS: usize = 10;
pub const TIME_HORIZON: f32 = 5.0;
/// CrowdNav adds this to every radius in ORCA (m).
pub const RADIUS_MARGIN: f64 = 0.01;
/// Max speed CrowdNav gives every agent but the one deciding (m/s).
pub const OTHERS_MAX_SPEED: f32 = 1.0;

/// Reusable buffers for [`orca_velocity`].
#[derive(Clone, Debug, Default)]
pub struct OrcaScratch {
    positions: Vec<Vector2>,
    list: Vec<(f32, usize)>,
    neighbors: Vec<Neighbor>,
    obstacle_neighbors: Vec<usize>,
    /// The obstacle neighbours' squared distances (the sort's keys).
    obstacle_keys: Vec<f32>,
    solver: Scratch,
}

/// The ORCA velocity (m/s, world frame, f32 widened to f64) that `me` picks among `others`.
pub fn orca_velocity<'a>(
    me: &FullState,
    others: impl Iterator<Item = &'a ObservableState>,
    safety_space: f64,
    time_step: f64,
    obstacles: &OrcaObstacles,
    scratch: &mut OrcaScratch,
) -> (f64, f64) {
    let p = Vector2::new(me.px as f32, me.py as f32);
    let v = Vector2::new(me.vx as f32, me.vy as f32);
    let params = AgentParams {
        radius: (me.radius + RADIUS_MARGIN + safety_space) as f32,
        max_speed: me.v_pref as f32,
        neighbor_dist: NEIGHBOR_DIST,
        max_neighbors: MAX_NEIGHBORS,
        time_horizon: TIME_HORIZON,
        time_horizon_obst: TIME_HORIZON,
    };
    scratch.neighbors.clear();
    scratch.list.clear();
    scratch.positions.clear();
    let mut range_sq = NEIGHBOR_DIST * NEIGHBOR_DIST;
    // Candidates in agent order, as RVO2's kd-tree offers them while it is one leaf
    // (≤ 10 agents); with more, only exactly equidistant ties could be ordered differently.
    let mut all: Vec<Neighbor> = std::mem::take(&mut scratch.neighbors);
    for (j, o) in others.enumerate() {
        let q = Vector2::new(o.px as f32, o.py as f32);
        let nb = Neighbor {
            position: q,
            velocity: Vector2::new(o.vx as f32, o.vy as f32),
            radius: (o.radius + RADIUS_MARGIN + safety_space) as f32,
            id: j as u32 + 1,
        };
        all.push(nb);
        insert_neighbor(
            &mut scratch.list,
            MAX_NEIGHBORS,
            (p - q).abs_sq(),
            j,
            &mut range_sq,
        );
    }
    let n_all = all.len();
    for k in 0..scratch.list.len() {
        let j = scratch.list[k].1;
        all.push(all[j]);
    }
    let pref = pref_velocity(me);
    scratch.obstacle_neighbors.clear();
    if !obstacles.is_empty() {
        near_obstacles(p, &params, obstacles, scratch);
    }
    let nv = compute_new_velocity(
        p,
        v,
        pref,
        &params,
        0,
        &all[n_all..],
        &obstacles.edges,
        &scratch.obstacle_neighbors,
        time_step as f32,
        &mut scratch.solver,
    );
    all.clear();
    scratch.neighbors = all;
    (nv.x as f64, nv.y as f64)
}

/// The obstacle edges within RVO2's obstacle range of `p` (`(τo·maxSpeed + r)²`), into
/// `scratch.obstacle_neighbors`. Kept out of line, so that the loop of [`orca_velocity`]
/// stays small in worlds without obstacles (CrowdNav's).
#[inline(never)]
fn near_obstacles(
    p: Vector2,
    params: &AgentParams,
    obstacles: &OrcaObstacles,
    scratch: &mut OrcaScratch,
) {
    let range = params.time_horizon_obst * params.max_speed + params.radius;
    obstacle_neighbors_boxed(
        p,
        range * range,
        &obstacles.edges,
        &obstacles.boxes,
        &mut scratch.obstacle_neighbors,
        &mut scratch.obstacle_keys,
    );
}

/// CrowdNav's preferred velocity: `g − p`, clipped to norm 1, in f64, rounded to f32.
pub fn pref_velocity(me: &FullState) -> Vector2 {
    let dx = me.gx - me.px;
    let dy = me.gy - me.py;
    let speed = norm(dx, dy);
    if speed > 1.0 {
        Vector2::new((dx / speed) as f32, (dy / speed) as f32)
    } else {
        Vector2::new(dx as f32, dy as f32)
    }
}
