//! `Simulator`: RVO2's `RVOSimulator` — agents, obstacles, the agent kd-tree and the
//! synchronous `doStep`.
//!
//! `doStep`: rebuild the kd-tree from the current positions; for every agent find its
//! neighbours and compute its new velocity from the *current* positions and velocities of the
//! others (so agent order does not change any new velocity); then every agent sets
//! `velocity = newVelocity` and `position += velocity·Δt`.

use crate::agent::{AgentParams, Neighbor, Scratch, compute_new_velocity, insert_neighbor};
use crate::lp::Line;
use crate::obstacle::{Obstacle, add_obstacle, obstacle_neighbors};
use crate::vector::Vector2;

/// RVO2's `MAX_LEAF_SIZE`: a kd-tree node with at most this many agents is a leaf.
const MAX_LEAF_SIZE: usize = 10;

/// One agent of a [`Simulator`].
#[derive(Clone, Debug, PartialEq)]
pub struct Agent {
    pub position: Vector2,
    pub velocity: Vector2,
    pub pref_velocity: Vector2,
    pub params: AgentParams,
    new_velocity: Vector2,
}

#[derive(Clone, Copy, Debug, Default)]
struct Node {
    begin: usize,
    end: usize,
    left: usize,
    right: usize,
    min_x: f32,
    max_x: f32,
    min_y: f32,
    max_y: f32,
}

/// RVO2's agent kd-tree. Its agent array is reordered in place by every build and that order
/// persists between steps, exactly as in RVO2 (it decides ties between equidistant agents).
#[derive(Clone, Debug, Default)]
struct KdTree {
    order: Vec<usize>,
    nodes: Vec<Node>,
}

impl KdTree {
    fn build(&mut self, agents: &[Agent]) {
        if self.order.len() < agents.len() {
            self.order.extend(self.order.len()..agents.len());
            self.nodes.resize(2 * self.order.len() - 1, Node::default());
        }
        if !self.order.is_empty() {
            self.build_recursive(agents, 0, self.order.len(), 0);
        }
    }

    fn build_recursive(&mut self, agents: &[Agent], begin: usize, end: usize, node: usize) {
        let pos = |k: usize| agents[self.order[k]].position;
        let p0 = pos(begin);
        let (mut min_x, mut max_x, mut min_y, mut max_y) = (p0.x, p0.x, p0.y, p0.y);
        for k in begin + 1..end {
            let p = pos(k);
            max_x = if max_x < p.x { p.x } else { max_x };
            min_x = if p.x < min_x { p.x } else { min_x };
            max_y = if max_y < p.y { p.y } else { max_y };
            min_y = if p.y < min_y { p.y } else { min_y };
        }
        self.nodes[node] = Node {
            begin,
            end,
            min_x,
            max_x,
            min_y,
            max_y,
            ..Node::default()
        };
        if end - begin > MAX_LEAF_SIZE {
            let is_vertical = max_x - min_x > max_y - min_y;
            let split_value = if is_vertical {
                0.5 * (max_x + min_x)
            } else {
                0.5 * (max_y + min_y)
            };
            let coord = |o: &[usize], k: usize| {
                let p = agents[o[k]].position;
                if is_vertical { p.x } else { p.y }
            };
            let mut left = begin;
            let mut right = end;
            while left < right {
                while left < right && coord(&self.order, left) < split_value {
                    left += 1;
                }
                while right > left && coord(&self.order, right - 1) >= split_value {
                    right -= 1;
                }
                if left < right {
                    self.order.swap(left, right - 1);
                    left += 1;
                    right -= 1;
                }
            }
            if left == begin {
                left += 1;
            }
            let left_node = node + 1;
            let right_node = node + 2 * (left - begin);
            self.nodes[node].left = left_node;
            self.nodes[node].right = right_node;
            self.build_recursive(agents, begin, left, left_node);
            self.build_recursive(agents, left, end, right_node);
        }
    }

    fn query(
        &self,
        agents: &[Agent],
        me: usize,
        range_sq: &mut f32,
        node: usize,
        out: &mut Vec<(f32, usize)>,
    ) {
        let n = self.nodes[node];
        let p = agents[me].position;
        let max_nb = agents[me].params.max_neighbors;
        if n.end - n.begin <= MAX_LEAF_SIZE {
            for k in n.begin..n.end {
                let j = self.order[k];
                if j != me {
                    let dist_sq = (p - agents[j].position).abs_sq();
                    insert_neighbor(out, max_nb, dist_sq, j, range_sq);
                }
            }
        } else {
            let box_dist = |c: &Node| {
                let sq = |v: f32| v * v;
                let pos0 = |v: f32| if 0.0 < v { v } else { 0.0 };
                sq(pos0(c.min_x - p.x))
                    + sq(pos0(p.x - c.max_x))
                    + sq(pos0(c.min_y - p.y))
                    + sq(pos0(p.y - c.max_y))
            };
            let dist_sq_left = box_dist(&self.nodes[n.left]);
            let dist_sq_right = box_dist(&self.nodes[n.right]);
            if dist_sq_left < dist_sq_right {
                if dist_sq_left < *range_sq {
                    self.query(agents, me, range_sq, n.left, out);
                    if dist_sq_right < *range_sq {
                        self.query(agents, me, range_sq, n.right, out);
                    }
                }
            } else if dist_sq_right < *range_sq {
                self.query(agents, me, range_sq, n.right, out);
                if dist_sq_left < *range_sq {
                    self.query(agents, me, range_sq, n.left, out);
                }
            }
        }
    }
}

/// RVO2's simulator: add agents and obstacles, set preferred velocities, step.
#[derive(Clone, Debug)]
pub struct Simulator {
    time_step: f32,
    global_time: f32,
    agents: Vec<Agent>,
    obstacles: Vec<Obstacle>,
    tree: KdTree,
    neighbors: Vec<(f32, usize)>,
    neighbor_states: Vec<Neighbor>,
    obstacle_nb: Vec<usize>,
    scratch: Scratch,
    lines: Vec<Vec<Line>>,
}

impl Simulator {
    /// An empty simulator with time step Δt (s).
    pub fn new(time_step: f32) -> Self {
        Simulator {
            time_step,
            global_time: 0.0,
            agents: Vec::new(),
            obstacles: Vec::new(),
            tree: KdTree::default(),
            neighbors: Vec::new(),
            neighbor_states: Vec::new(),
            obstacle_nb: Vec::new(),
            scratch: Scratch::default(),
            lines: Vec::new(),
        }
    }

    /// Adds an agent; returns its index.
    pub fn add_agent(
        &mut self,
        position: Vector2,
        velocity: Vector2,
        pref_velocity: Vector2,
        params: AgentParams,
    ) -> usize {
        self.agents.push(Agent {
            position,
            velocity,
            pref_velocity,
            params,
            new_velocity: Vector2::ZERO,
        });
        self.lines.push(Vec::new());
        self.agents.len() - 1
    }

    /// Adds a polygonal obstacle (counter-clockwise vertices, or 2 for a segment). Returns the
    /// index of its first vertex, or `None` for fewer than 2 vertices.
    pub fn add_obstacle(&mut self, vertices: &[Vector2]) -> Option<usize> {
        add_obstacle(&mut self.obstacles, vertices)
    }

    /// The agents, in insertion order.
    pub fn agents(&self) -> &[Agent] {
        &self.agents
    }

    /// Mutable access, e.g. to set a preferred velocity before a step.
    pub fn agent_mut(&mut self, i: usize) -> &mut Agent {
        &mut self.agents[i]
    }

    /// Simulated time so far (s).
    pub fn global_time(&self) -> f32 {
        self.global_time
    }

    /// The ORCA lines agent `i` built in the last step, in construction order.
    pub fn orca_lines(&self, i: usize) -> &[Line] {
        &self.lines[i]
    }

    /// One synchronous step of every agent.
    pub fn do_step(&mut self) {
        self.tree.build(&self.agents);
        for i in 0..self.agents.len() {
            let a = &self.agents[i];
            let params = a.params;
            // Obstacle neighbours.
            let range = params.time_horizon_obst * params.max_speed + params.radius;
            obstacle_neighbors(
                a.position,
                range * range,
                &self.obstacles,
                &mut self.obstacle_nb,
            );
            // Agent neighbours through the kd-tree.
            self.neighbors.clear();
            if params.max_neighbors > 0 {
                let mut range_sq = params.neighbor_dist * params.neighbor_dist;
                self.tree
                    .query(&self.agents, i, &mut range_sq, 0, &mut self.neighbors);
            }
            self.neighbor_states.clear();
            self.neighbor_states
                .extend(self.neighbors.iter().map(|&(_, j)| Neighbor {
                    position: self.agents[j].position,
                    velocity: self.agents[j].velocity,
                    radius: self.agents[j].params.radius,
                    id: j as u32,
                }));
            let nv = compute_new_velocity(
                a.position,
                a.velocity,
                a.pref_velocity,
                &params,
                i as u32,
                &self.neighbor_states,
                &self.obstacles,
                &self.obstacle_nb,
                self.time_step,
                &mut self.scratch,
            );
            self.agents[i].new_velocity = nv;
            self.lines[i].clear();
            self.lines[i].extend_from_slice(&self.scratch.lines);
        }
        for a in &mut self.agents {
            a.velocity = a.new_velocity;
            a.position = a.position + a.velocity * self.time_step;
        }
        self.global_time += self.time_step;
    }
}
