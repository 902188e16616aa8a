//! herd-orca: RVO2's ORCA (optimal reciprocal collision avoidance), in f32, bit-exact with
//! RVO2 2.0 as Python-RVO2 (and so CrowdNav) links it.
//!
//! Principal types and the flow between them:
//! - [`Vector2`]: f32 vectors with RVO2's rounding points (÷ is × reciprocal).
//! - [`AgentParams`] and [`Neighbor`]: what one agent knows of itself and of each neighbour.
//! - [`Line`]: an ORCA half-plane in velocity space; [`agent_line`] and the obstacle code
//!   build them, [`linear_program2`] / [`linear_program3`] solve them for the new velocity.
//! - [`Simulator`]: RVO2's simulator (agents, obstacles, kd-tree, synchronous `doStep`), used
//!   by `herd orca` and the reference tests; the crowd simulator calls
//!   [`compute_new_velocity`] directly, with no simulator, for speed.
//!
//! The f32 arithmetic follows RVO2's operation order and never fuses multiply-adds: that is
//! what makes it bit-exact. The degenerate inputs RVO2 leaves unguarded (0/0 in the collision
//! branch) are resolved deterministically; see [`agent_line`].

#![forbid(unsafe_code)]

mod agent;
mod lp;
mod obstacle;
mod simulator;
mod vector;

pub use agent::{
    AgentParams, Neighbor, Scratch, agent_line, compute_new_velocity, insert_neighbor,
    nearest_neighbors,
};
pub use lp::{Line, RVO_EPSILON, linear_program1, linear_program2, linear_program3};
pub use obstacle::{
    Obstacle, PolygonBox, add_obstacle, obstacle_lines, obstacle_neighbors,
    obstacle_neighbors_boxed, obstacle_neighbors_into,
};
pub use simulator::{Agent, Simulator};
pub use vector::{Vector2, det, left_of};
