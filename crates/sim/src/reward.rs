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
//! (kept by [`crate::CrowdEnv`]). With it, the protocols' other terms are added to every
//! branch (each source adds them after its branches): HEIGHT's clip of the potential term
//! (`potential_clip`, the last branch only), the motion penalties (`heading_change_penalty`,
//! `spin_penalty`, `backward_penalty`), HEIGHT's `step_cost` and CrowdNav++'s
//! `prediction_penalty`, in that order.

use serde::{Deserialize, Serialize};

use crate::config::{DiscomfortScale, PredictionPenalty, RewardConfig};
use crate::kinematics::StepMotion;
use crate::state::ObservableState;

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
            Event::Nothing => {
                let r = k * (prev_goal_distance - goal_distance);
                match self.potential_clip {
                    Some(c) => r.clamp(-c, c),
                    None => r,
                }
            }
        }
    }

    /// Whether a motion penalty or the step cost is set ([`RewardConfig::motion_terms`]).
    pub fn has_motion_terms(&self) -> bool {
        self.heading_change_penalty.is_some()
            || self.spin_penalty.is_some()
            || self.backward_penalty.is_some()
            || self.step_cost.is_some()
    }

    /// The motion penalties and the step cost of a step with motion `m`, summed in this
    /// order: `−f·Δθ²`, `−f·ω²`, `−f·|v|` if v < 0 (each clipped by its `clip`), `−step_cost`.
    pub fn motion_terms(&self, m: &StepMotion) -> f64 {
        let mut t = 0.0;
        if let Some(p) = &self.heading_change_penalty {
            t += p.of(m.turn * m.turn);
        }
        if let Some(p) = &self.spin_penalty {
            t += p.of(m.omega * m.omega);
        }
        if let Some(p) = &self.backward_penalty
            && m.speed < 0.0
        {
            t += p.of(-m.speed);
        }
        if let Some(c) = self.step_cost {
            t -= c;
        }
        t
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

impl PredictionPenalty {
    /// The penalty of the state after a step ([`PredictionPenalty`]): the robot at `robot`,
    /// the humans (positions and velocities after the step) with `detected[i]` (all when
    /// `None`), over steps of `dt` (s). `−base/2^(k+1)` for the least k = 1..=steps at which
    /// some detected human's prediction `p + k·dt·v` is within `radius` (the least k gives
    /// the smallest penalty), else 0.
    pub fn of(
        &self,
        robot: [f64; 2],
        humans: &[ObservableState],
        detected: Option<&[bool]>,
        dt: f64,
    ) -> f64 {
        let mut first = None;
        for (i, h) in humans.iter().enumerate() {
            if detected.is_some_and(|d| !d[i]) {
                continue;
            }
            let upto = first.unwrap_or(self.steps + 1);
            for k in 1..upto {
                let t = k as f64 * dt;
                let dx = h.px + t * h.vx - robot[0];
                let dy = h.py + t * h.vy - robot[1];
                if (dx * dx + dy * dy).sqrt() < self.radius {
                    first = Some(k);
                    break;
                }
            }
        }
        match first {
            Some(k) => -self.base / f64::powi(2.0, k as i32 + 1),
            None => 0.0,
        }
    }
}
