//! The robot's sensors (WORLDS.md §4): field of view and range between edges, occlusion by
//! ray casting, a lidar of obstacles and walls, and what is kept of humans not seen.
//!
//! The world calls it after every reset and step (`CrowdEnv::sense`) when `[env.sensor]` is
//! not the default; the default sees every human with no lidar and is never called, so the
//! circle-crossing world and every committed result keep their bytes.
//!
//! - [`Obstacle`]: a validated segment or polygon (RVO2's semantics: counter-clockwise is
//!   solid, clockwise bounds an area), each error naming its config path and the fix;
//!   [`Edges`] flattens a set of them for the rays.
//! - [`SensorConfig`] (`[env.sensor]`): FoV, range, occlusion and lidar fans ([`Rays`]),
//!   [`Unseen`], noise; the default sees everything. [`SensorConfig::validate`] refuses a
//!   lidar of 0 rays, a negative range, a FoV outside (0, 2π], NaN.
//! - [`detect`] (FoV, range, occlusion) and [`lidar`] over a reusable [`Scratch`]:
//!   allocation-free once warm; [`sense`] does both, casting the obstacles once when the
//!   lidar and the occlusion share their rays (HEIGHT).
//! - [`LastSeen`]: DS-RNN's last seen state extrapolated at constant velocity;
//!   [`PositionNoise`]: seeded Gaussian position noise.

mod config;
mod geometry;
mod rays;
mod tracker;

pub use config::{Rays, SensorConfig, Unseen};
pub use geometry::{Edges, Obstacle, Winding, ray_disc, ray_segment};
pub use rays::{Pose, Scratch, detect, in_fov, in_range, lidar, sense};
pub use tracker::{LastSeen, NEVER_SEEN, PositionNoise};
