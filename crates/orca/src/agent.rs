//! One agent's ORCA solve: its ORCA lines and its new velocity (RVO2's `computeNewVelocity`).
//!
//! For a neighbour j, with relative position `P = p_j − p_i`, relative velocity
//! `V = v_i − v_j` and combined radius `R = r_i + r_j`, the velocity obstacle for time horizon
//! τ is the cone from the origin tangent to the disc `D(P, R)`, truncated by the cut-off disc
//! `D(P/τ, R/τ)`. `u` is the smallest change of `V` that leaves the obstacle, and agent i takes
//! half of it: its ORCA line passes through `v_i + u/2`, along the obstacle's boundary. When
//! the agents already overlap, the cut-off uses the simulator's time step instead of τ.

use crate::lp::{Line, linear_program2, linear_program3};
use crate::obstacle::{Obstacle, obstacle_lines};
use crate::vector::{Vector2, det};

/// The parameters of one agent, in RVO2's units (metres, seconds, metres per second).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AgentParams {
    /// Radius of the agent's disc (m).
    pub radius: f32,
    /// Largest speed the agent may choose (m/s): the radius of the speed disk.
    pub max_speed: f32,
    /// Only agents closer than this (m, strict) are neighbours.
    pub neighbor_dist: f32,
    /// At most this many nearest neighbours are considered.
    pub max_neighbors: usize,
    /// Time horizon τ for other agents (s).
    pub time_horizon: f32,
    /// Time horizon τo for obstacles (s).
    pub time_horizon_obst: f32,
}

impl Default for AgentParams {
    /// CrowdNav's ORCA defaults: every agent within 10 m, at most 10 of them, τ = τo = 5 s.
    fn default() -> Self {
        AgentParams {
            radius: 0.3,
            max_speed: 1.0,
            neighbor_dist: 10.0,
            max_neighbors: 10,
            time_horizon: 5.0,
            time_horizon_obst: 5.0,
        }
    }
}

/// What an agent needs to know of a neighbour: its current position, velocity and radius,
/// and an identifier used only to break RVO2's unguarded degenerate case (see
/// [`agent_line`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Neighbor {
    pub position: Vector2,
    pub velocity: Vector2,
    pub radius: f32,
    pub id: u32,
}

/// Reusable buffers for one solve, so that a step allocates nothing once warmed up.
#[derive(Clone, Debug, Default)]
pub struct Scratch {
    /// The ORCA lines of the last solve, in construction order (obstacles first).
    pub lines: Vec<Line>,
    proj: Vec<Line>,
}

/// The ORCA line that agent `(p, v, r)` with id `self_id` gets from neighbour `nb`.
///
/// Degenerate cases RVO2 does not guard (its `w / |w|` is 0/0 there): in the collision branch
/// with `w = V − P/Δt = 0` (in particular two agents at the same place with equal velocity),
/// herd takes `unitW = −P/|P|` (the relative velocity that separates them), or when `P = 0`
/// as well, `±x̂` with the sign set by comparing the two ids, so that the two agents push
/// apart in opposite directions. No NaN can leave this function for finite inputs.
#[inline]
pub fn agent_line(
    p: Vector2,
    v: Vector2,
    r: f32,
    self_id: u32,
    nb: &Neighbor,
    inv_tau: f32,
    inv_dt: f32,
) -> Line {
    let relative_position = nb.position - p;
    let relative_velocity = v - nb.velocity;
    let dist_sq = relative_position.abs_sq();
    let combined_radius = r + nb.radius;
    let combined_radius_sq = combined_radius * combined_radius;
    let direction;
    let u;
    if dist_sq > combined_radius_sq {
        // No collision.
        let w = relative_velocity - inv_tau * relative_position;
        let w_length_sq = w.abs_sq();
        let dot_product1 = w.dot(relative_position);
        if dot_product1 < 0.0 && dot_product1 * dot_product1 > combined_radius_sq * w_length_sq {
            // Project on the cut-off circle.
            let w_length = w_length_sq.sqrt();
            let unit_w = w / w_length;
            direction = Vector2::new(unit_w.y, -unit_w.x);
            u = (combined_radius * inv_tau - w_length) * unit_w;
        } else {
            // Project on a leg.
            let leg = (dist_sq - combined_radius_sq).sqrt();
            let px = relative_position.x;
            let py = relative_position.y;
            direction = if det(relative_position, w) > 0.0 {
                Vector2::new(
                    px * leg - py * combined_radius,
                    px * combined_radius + py * leg,
                ) / dist_sq
            } else {
                -Vector2::new(
                    px * leg + py * combined_radius,
                    -px * combined_radius + py * leg,
                ) / dist_sq
            };
            let dot_product2 = relative_velocity.dot(direction);
            u = dot_product2 * direction - relative_velocity;
        }
    } else {
        // Collision: project on the cut-off circle of time Δt.
        let w = relative_velocity - inv_dt * relative_position;
        let w_length = w.abs();
        let unit_w = if w_length > 0.0 {
            w / w_length
        } else {
            degenerate_unit_w(relative_position, self_id, nb.id)
        };
        direction = Vector2::new(unit_w.y, -unit_w.x);
        u = (combined_radius * inv_dt - w_length) * unit_w;
    }
    Line {
        point: v + 0.5 * u,
        direction,
    }
}

/// herd's choice for RVO2's 0/0: see [`agent_line`].
#[cold]
fn degenerate_unit_w(relative_position: Vector2, self_id: u32, other_id: u32) -> Vector2 {
    let d = relative_position.abs();
    if d > 0.0 {
        -relative_position / d
    } else if self_id < other_id {
        Vector2::new(-1.0, 0.0)
    } else {
        Vector2::new(1.0, 0.0)
    }
}

/// One agent's new velocity: obstacle lines, then one line per neighbour in the given order
/// (RVO2 sorts them by increasing distance), then LP2, and LP3 if LP2 fails.
///
/// `neighbors` must already be the agent's neighbour list (see [`crate::nearest_neighbors`]).
/// The lines are left in `scratch.lines`.
#[allow(clippy::too_many_arguments)]
pub fn compute_new_velocity(
    position: Vector2,
    velocity: Vector2,
    pref_velocity: Vector2,
    params: &AgentParams,
    self_id: u32,
    neighbors: &[Neighbor],
    obstacles: &[Obstacle],
    obstacle_neighbors: &[usize],
    time_step: f32,
    scratch: &mut Scratch,
) -> Vector2 {
    scratch.lines.clear();
    if !obstacle_neighbors.is_empty() {
        obstacle_lines(
            position,
            velocity,
            params.radius,
            params.time_horizon_obst,
            obstacles,
            obstacle_neighbors,
            &mut scratch.lines,
        );
    }
    let num_obst_lines = scratch.lines.len();
    let inv_tau = 1.0 / params.time_horizon;
    let inv_dt = 1.0 / time_step;
    for nb in neighbors {
        let line = agent_line(
            position,
            velocity,
            params.radius,
            self_id,
            nb,
            inv_tau,
            inv_dt,
        );
        scratch.lines.push(line);
    }
    let mut new_velocity = Vector2::ZERO;
    let line_fail = linear_program2(
        &scratch.lines,
        params.max_speed,
        pref_velocity,
        false,
        &mut new_velocity,
    );
    if line_fail < scratch.lines.len() {
        linear_program3(
            &scratch.lines,
            num_obst_lines,
            line_fail,
            params.max_speed,
            &mut new_velocity,
            &mut scratch.proj,
        );
    }
    new_velocity
}

/// RVO2's `insertAgentNeighbor` applied to candidates in the given order: keeps the
/// `max_neighbors` nearest with `distSq < neighbor_dist²` (strict), ascending by distance,
/// ties to the candidate offered first. `range_sq` shrinks once the list is full.
/// Always inlined: it runs once per candidate, and its callers' loops are the hot path.
#[inline(always)]
pub fn insert_neighbor(
    list: &mut Vec<(f32, usize)>,
    max_neighbors: usize,
    dist_sq: f32,
    index: usize,
    range_sq: &mut f32,
) {
    if dist_sq < *range_sq {
        if list.len() < max_neighbors {
            list.push((dist_sq, index));
        }
        let mut i = list.len() - 1;
        while i != 0 && dist_sq < list[i - 1].0 {
            list[i] = list[i - 1];
            i -= 1;
        }
        list[i] = (dist_sq, index);
        if list.len() == max_neighbors {
            *range_sq = list[list.len() - 1].0;
        }
    }
}

/// Neighbour selection for a scene small enough to be one kd-tree leaf (≤ 10 agents), or for
/// callers who want index-order tie-breaking: offers every other agent in index order.
/// `positions[self_index]` is skipped. Fills `list` with `(distSq, index)`.
pub fn nearest_neighbors(
    positions: &[Vector2],
    self_index: usize,
    params: &AgentParams,
    list: &mut Vec<(f32, usize)>,
) {
    list.clear();
    if params.max_neighbors == 0 {
        return;
    }
    let p = positions[self_index];
    let mut range_sq = params.neighbor_dist * params.neighbor_dist;
    for (j, &q) in positions.iter().enumerate() {
        if j != self_index {
            let dist_sq = (p - q).abs_sq();
            insert_neighbor(list, params.max_neighbors, dist_sq, j, &mut range_sq);
        }
    }
}
