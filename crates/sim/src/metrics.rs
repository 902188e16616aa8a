//! Evaluation metrics over K episodes (SPEC §8).
//!
//! - success / collision / timeout rate: fraction of episodes with that outcome;
//! - `nav_time`: mean end time of successful episodes (s);
//! - `danger_per_episode`: Danger steps / K (the paper's Table I "danger");
//!   `danger_step_fraction`: Danger steps / all steps (CrowdNav's "frequency in danger");
//! - `min_danger_distance`: mean of dmin over Danger steps (m);
//! - `discounted_reward`: mean over episodes of `Σ_t γ^{t·dt·v_pref} r_t`, t = 0, 1, …
//!   (sparse reward);
//! - `path_length`: mean robot path length of successful episodes (m);
//! - in worlds with obstacles, `collision_rate` split by what was hit:
//!   `collision_human_rate`, `collision_obstacle_rate`, `collision_wall_rate` (they sum to
//!   it; absent, and not written, in worlds without obstacles, whose collisions are all
//!   with humans).

use serde::{Deserialize, Serialize};

use crate::reward::{Collider, Outcome};

/// The summary of one episode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeSummary {
    /// Index within the phase (test case 0 has seed 1000).
    pub case: u64,
    pub seed: u64,
    pub outcome: Outcome,
    /// Every env step, the last included.
    pub steps: u64,
    /// Time at the end of the episode (s).
    pub time: f64,
    /// Σ_t γ^{t·dt·v_pref} r_t with the sparse reward.
    pub discounted_reward: f64,
    pub danger_steps: u64,
    /// Sum of dmin over Danger steps (m), for the mean.
    pub danger_dmin_sum: f64,
    pub path_length: f64,
    /// What a collision was with, in a world with obstacles (absent otherwise).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub collider: Option<Collider>,
    /// Whether the episode's world had obstacles (then the metrics split collisions).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub obstacle_world: bool,
}

/// Aggregated metrics. `None` fields are undefined (no successful episode, no Danger step),
/// written as JSON `null`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    pub episodes: u64,
    pub steps: u64,
    pub success_rate: f64,
    pub collision_rate: f64,
    pub timeout_rate: f64,
    pub nav_time: Option<f64>,
    pub danger_per_episode: f64,
    pub danger_step_fraction: f64,
    pub min_danger_distance: Option<f64>,
    pub discounted_reward: f64,
    pub path_length: Option<f64>,
    /// Collisions with humans / episodes, in worlds with obstacles.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub collision_human_rate: Option<f64>,
    /// Collisions with static obstacles / episodes, in worlds with obstacles.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub collision_obstacle_rate: Option<f64>,
    /// Collisions with walls / episodes, in worlds with obstacles.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub collision_wall_rate: Option<f64>,
}

impl Metrics {
    /// Aggregates episode summaries.
    pub fn from_episodes(eps: &[EpisodeSummary]) -> Metrics {
        let k = eps.len() as f64;
        let count = |o: Outcome| eps.iter().filter(|e| e.outcome == o).count() as f64;
        let success: Vec<&EpisodeSummary> = eps
            .iter()
            .filter(|e| e.outcome == Outcome::ReachGoal)
            .collect();
        let mean =
            |v: &mut dyn Iterator<Item = f64>, n: usize| (n > 0).then(|| v.sum::<f64>() / n as f64);
        let steps: u64 = eps.iter().map(|e| e.steps).sum();
        let danger: u64 = eps.iter().map(|e| e.danger_steps).sum();
        let rate = |x: f64| if k > 0.0 { x / k } else { 0.0 };
        let obstacles = eps.iter().any(|e| e.obstacle_world);
        let split = |c: Collider| {
            obstacles.then(|| {
                let hits = eps.iter().filter(|e| {
                    e.outcome == Outcome::Collision && e.collider.unwrap_or(Collider::Human) == c
                });
                rate(hits.count() as f64)
            })
        };
        Metrics {
            episodes: eps.len() as u64,
            steps,
            success_rate: rate(count(Outcome::ReachGoal)),
            collision_rate: rate(count(Outcome::Collision)),
            timeout_rate: rate(count(Outcome::Timeout)),
            nav_time: mean(&mut success.iter().map(|e| e.time), success.len()),
            danger_per_episode: rate(danger as f64),
            danger_step_fraction: if steps > 0 {
                danger as f64 / steps as f64
            } else {
                0.0
            },
            min_danger_distance: (danger > 0)
                .then(|| eps.iter().map(|e| e.danger_dmin_sum).sum::<f64>() / danger as f64),
            discounted_reward: rate(eps.iter().map(|e| e.discounted_reward).sum()),
            path_length: mean(&mut success.iter().map(|e| e.path_length), success.len()),
            collision_human_rate: split(Collider::Human),
            collision_obstacle_rate: split(Collider::Obstacle),
            collision_wall_rate: split(Collider::Wall),
        }
    }
}
