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
//! - in worlds with `[env] intrusion_metric` (CrowdNav++'s), `intrusion_ratio`: the mean over
//!   episodes of each episode's fraction of steps that intrude ([`IntrusionMetric`]).

use serde::{Deserialize, Serialize};

use crate::error::SimError;
use crate::reward::{Collider, Outcome};
use crate::state::FullState;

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
    /// The steps that intrude ([`IntrusionMetric`]), in worlds with `intrusion_metric`
    /// (absent, and not written, otherwise).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub intrusion_steps: Option<u64>,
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
    /// CrowdNav++'s intrusion ratio: the mean over episodes of intrusion steps / steps (a
    /// fraction; CrowdNav++ prints it ×100 as a %), in worlds with `intrusion_metric`
    /// (absent, and not written, otherwise).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub intrusion_ratio: Option<f64>,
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
            intrusion_ratio: intrusion_ratio(eps),
        }
    }
}

/// The mean over episodes of intrusion steps / steps, when every episode has its count.
fn intrusion_ratio(eps: &[EpisodeSummary]) -> Option<f64> {
    if eps.is_empty() {
        return None;
    }
    let mut sum = 0.0;
    for e in eps {
        let n = e.intrusion_steps?;
        sum += if e.steps > 0 {
            n as f64 / e.steps as f64
        } else {
            0.0
        };
    }
    Some(sum / eps.len() as f64)
}

/// CrowdNav++'s intrusion ratio (its `rl/evaluation.py` counts the test steps whose event is
/// `Danger`, which its test phase declares by `danger_zone = 'future'`): a step intrudes when
/// some human the robot's sensor detects in the state before the step has, at any of the
/// next `steps` states (its true positions, the ones the episode went through), its centre
/// within `radius` (m, `<`) of the robot's position before the step. As there, only a
/// non-terminal step can intrude (the terminal events come first), and an episode's ratio
/// is its intrusion steps over all its steps. Near the end of an episode only the states
/// that exist are looked at (CrowdNav++ rolls its humans forward past the end).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntrusionMetric {
    /// How many later states are looked at (1 to 16; CrowdNav++: 5).
    pub steps: u32,
    /// The intrusion distance between centres (m, > 0; CrowdNav++: 0.6, its robot and
    /// human radius).
    pub radius: f64,
}

impl IntrusionMetric {
    /// Checks `steps` in 1..=16 and a finite `radius > 0`.
    pub fn validate(&self) -> Result<(), SimError> {
        if !(1..=16).contains(&self.steps) {
            return Err(SimError::invalid(
                "env.intrusion_metric.steps",
                self.steps,
                "1 to 16 (CrowdNav++: 5)",
            ));
        }
        if !(self.radius.is_finite() && self.radius > 0.0) {
            return Err(SimError::invalid(
                "env.intrusion_metric.radius",
                self.radius,
                "a finite distance > 0 (m; CrowdNav++: 0.6)",
            ));
        }
        Ok(())
    }
}

/// A state still waiting for its later states: the robot's position and who was detected.
#[derive(Clone, Debug, Default)]
struct Pending {
    robot: [f64; 2],
    detected: Vec<bool>,
    intrudes: bool,
}

/// Counts an episode's intrusion steps ([`IntrusionMetric`]) with a lag of `steps` states:
/// a ring of the last `steps` states, each checked against every later state as it comes;
/// no allocation per step once the ring is filled.
#[derive(Clone, Debug)]
pub struct IntrusionCounter {
    metric: IntrusionMetric,
    ring: Vec<Pending>,
    /// States seen in this episode (the first is the reset's).
    states: u64,
    /// Finished states that intrude.
    count: u64,
}

impl IntrusionCounter {
    pub fn new(metric: IntrusionMetric) -> IntrusionCounter {
        IntrusionCounter {
            metric,
            ring: Vec::new(),
            states: 0,
            count: 0,
        }
    }

    /// Starts an episode at its first state.
    pub fn begin(&mut self, robot: &FullState, humans: &[FullState], detected: Option<&[bool]>) {
        self.states = 0;
        self.count = 0;
        self.push(robot, humans, detected);
    }

    /// The state after a step: checks it against the pending states, then (unless the step
    /// ended the episode) keeps it as the state before the next step.
    pub fn step(
        &mut self,
        robot: &FullState,
        humans: &[FullState],
        detected: Option<&[bool]>,
        done: bool,
    ) {
        let radius = self.metric.radius;
        let live = self.states.min(self.ring.len() as u64) as usize;
        for p in &mut self.ring[..live] {
            if p.intrudes {
                continue;
            }
            p.intrudes = humans.iter().zip(&p.detected).any(|(h, &d)| {
                let (dx, dy) = (h.px - p.robot[0], h.py - p.robot[1]);
                d && (dx * dx + dy * dy).sqrt() < radius
            });
        }
        if done {
            // The last state's step was terminal: it cannot intrude. Every other is final.
            let last = ((self.states - 1) % self.ring.len() as u64) as usize;
            for (i, p) in self.ring[..live].iter().enumerate() {
                self.count += (p.intrudes && i != last) as u64;
            }
        } else {
            self.push(robot, humans, detected);
        }
    }

    /// What it counts.
    pub fn metric(&self) -> IntrusionMetric {
        self.metric
    }

    /// The episode's intrusion steps (complete once its last step is in).
    pub fn count(&self) -> u64 {
        self.count
    }

    /// Keeps a new state in the ring, finishing the one it replaces.
    fn push(&mut self, robot: &FullState, humans: &[FullState], detected: Option<&[bool]>) {
        let n = self.metric.steps as usize;
        if self.ring.len() < n {
            self.ring.resize_with(n, Pending::default);
        }
        let slot = (self.states % n as u64) as usize;
        let p = &mut self.ring[slot];
        if self.states >= n as u64 {
            self.count += p.intrudes as u64;
        }
        p.robot = [robot.px, robot.py];
        p.intrudes = false;
        p.detected.clear();
        match detected {
            Some(d) => p.detected.extend_from_slice(d),
            None => p.detected.resize(humans.len(), true),
        }
        self.states += 1;
    }
}
