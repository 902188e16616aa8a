//! Events and rewards of one step (SPEC §3).
//!
//! Priority: Timeout (time before the step ≥ time_limit − 1) → 0; Collision (with a human,
//! then with an obstacle or a wall: `CollisionObstacle`, `CollisionWall`) → −0.25;
//! ReachGoal → +1; Danger (dmin < d_c) → `(dmin − d_c)·0.5·dt` (CrowdNav; the paper's text
//! drops the `dt`, [`DiscomfortScale::Paper`]); otherwise 0. The shaped reward (paper eq. 6,
//! training only) is Collision −1, ReachGoal +2, Danger as above, otherwise (Timeout included) `−α·‖p − g‖`
//! with the robot's position after the step. The potential reward (`potential` = k, the
//! DS-RNN / CrowdNav++ / HEIGHT family's, training only) is Timeout 0, Collision
//! `collision_penalty`, ReachGoal `success_reward`, Danger as above, otherwise
//! `k·(d_prev − d)`, `d_prev` the distance to the goal after the last step of that branch
//! (kept by [`crate::CrowdEnv`]).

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
    /// robot's distance to its goal after the step (m). It knows no distance before the step:
    /// with `potential` set, [`RewardConfig::training_from`] is the training reward (this
    /// gives its last branch 0).
    pub fn training(&self, event: &Event, time_step: f64, goal_distance: f64) -> f64 {
        self.training_from(event, time_step, goal_distance, goal_distance)
    }

    /// The training reward of any configuration: potential if `potential` is set
    /// ([`RewardConfig::potential_reward`]), else shaped if `shaping` is on, else sparse.
    /// `prev_goal_distance` is the potential's d_prev (m), unused without it.
    pub fn training_from(
        &self,
        event: &Event,
        time_step: f64,
        goal_distance: f64,
        prev_goal_distance: f64,
    ) -> f64 {
        if let Some(k) = self.potential {
            return self.potential_reward(k, event, time_step, goal_distance, prev_goal_distance);
        }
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

    /// The potential reward with coefficient `k` (1/m), PROTOCOLS.md's branches in order:
    /// Timeout 0, any collision `collision_penalty`, ReachGoal `success_reward`, Danger the
    /// discomfort penalty, otherwise `k·(prev_goal_distance − goal_distance)`.
    pub fn potential_reward(
        &self,
        k: f64,
        event: &Event,
        time_step: f64,
        goal_distance: f64,
        prev_goal_distance: f64,
    ) -> f64 {
        match *event {
            Event::Timeout => 0.0,
            Event::Collision | Event::CollisionObstacle | Event::CollisionWall => {
                self.collision_penalty
            }
            Event::ReachGoal => self.success_reward,
            Event::Danger { dmin } => self.discomfort(dmin, time_step),
            Event::Nothing => k * (prev_goal_distance - goal_distance),
        }
    }

    /// Whether an event's step updates the potential's d_prev (its last branch only: the
    /// protocols' quirk).
    pub fn updates_potential(event: &Event) -> bool {
        matches!(event, Event::Nothing)
    }

    fn discomfort(&self, dmin: f64, time_step: f64) -> f64 {
        let base = (dmin - self.discomfort_dist) * self.discomfort_penalty_factor;
        match self.discomfort_scale {
            DiscomfortScale::TimeStep => base * time_step,
            DiscomfortScale::Paper => base,
        }
    }
}
