//! Events and rewards of one step (SPEC §3).
//!
//! Priority: Timeout (time before the step ≥ time_limit − 1) → 0; Collision (with a human,
//! then with an obstacle or a wall: `CollisionObstacle`, `CollisionWall`) → −0.25;
//! ReachGoal → +1; Danger (dmin < d_c) → `(dmin − d_c)·0.5·dt` (CrowdNav; the paper's text
//! drops the `dt`, [`DiscomfortScale::Paper`]); otherwise 0. The shaped reward (paper eq. 6,
//! training only) is Collision −1, ReachGoal +2, Danger as above, otherwise (Timeout included) `−α·‖p − g‖`
//! with the robot's position after the step.

use serde::{Deserialize, Serialize};

use crate::config::{DiscomfortScale, RewardConfig};

/// What happened in one step.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind")]
pub enum Event {
    Nothing,
    /// Closer than d_c to a human; `dmin` is the closest boundary distance (m).
    Danger {
        dmin: f64,
    },
    /// The robot ran into a human.
    Collision,
    ReachGoal,
    Timeout,
    /// The robot's disc met a static obstacle's edge (an outcome of `Collision`, counted
    /// apart in the metrics).
    CollisionObstacle,
    /// The robot's disc met a wall bounding the arena (as `CollisionObstacle`).
    CollisionWall,
}

impl Event {
    /// Whether this event ends the episode.
    pub fn is_terminal(&self) -> bool {
        matches!(
            self,
            Event::Collision
                | Event::CollisionObstacle
                | Event::CollisionWall
                | Event::ReachGoal
                | Event::Timeout
        )
    }

    /// What the robot collided with, for a collision.
    pub fn collider(&self) -> Option<Collider> {
        match self {
            Event::Collision => Some(Collider::Human),
            Event::CollisionObstacle => Some(Collider::Obstacle),
            Event::CollisionWall => Some(Collider::Wall),
            _ => None,
        }
    }

    /// The episode outcome, for a terminal event.
    pub fn outcome(&self) -> Option<Outcome> {
        match self {
            Event::Collision | Event::CollisionObstacle | Event::CollisionWall => {
                Some(Outcome::Collision)
            }
            Event::ReachGoal => Some(Outcome::ReachGoal),
            Event::Timeout => Some(Outcome::Timeout),
            _ => None,
        }
    }
}

/// What a collision was with (HEIGHT splits them: human, obstacle, wall).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Collider {
    Human,
    Obstacle,
    Wall,
}

/// How an episode ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Outcome {
    ReachGoal,
    Collision,
    Timeout,
}

impl Outcome {
    pub fn as_str(&self) -> &'static str {
        match self {
            Outcome::ReachGoal => "ReachGoal",
            Outcome::Collision => "Collision",
            Outcome::Timeout => "Timeout",
        }
    }
}

impl RewardConfig {
    /// The sparse reward of an event (what evaluation always scores).
    pub fn sparse(&self, event: &Event, time_step: f64) -> f64 {
        match *event {
            Event::Timeout | Event::Nothing => 0.0,
            Event::Collision | Event::CollisionObstacle | Event::CollisionWall => {
                self.collision_penalty
            }
            Event::ReachGoal => self.success_reward,
            Event::Danger { dmin } => self.discomfort(dmin, time_step),
        }
    }

    /// The training reward: shaped if `shaping` is on, else sparse. `goal_distance` is the
    /// robot's distance to its goal after the step (m).
    pub fn training(&self, event: &Event, time_step: f64, goal_distance: f64) -> f64 {
        if !self.shaping {
            return self.sparse(event, time_step);
        }
        match *event {
            Event::Collision | Event::CollisionObstacle | Event::CollisionWall => {
                self.shaped_collision_penalty
            }
            Event::ReachGoal => self.shaped_success_reward,
            Event::Danger { dmin } => self.discomfort(dmin, time_step),
            Event::Nothing | Event::Timeout => -self.shaping_alpha * goal_distance,
        }
    }

    fn discomfort(&self, dmin: f64, time_step: f64) -> f64 {
        let base = (dmin - self.discomfort_dist) * self.discomfort_penalty_factor;
        match self.discomfort_scale {
            DiscomfortScale::TimeStep => base * time_step,
            DiscomfortScale::Paper => base,
        }
    }
}
