//! Scenarios and seeds (SPEC §2): where the robot and the humans start and where they go.
//!
//! Every episode reseeds the scenario RNG ([`Mt19937`], numpy's legacy generator) with
//! `offset(phase) + case`: val cases 0..999 → seeds 0..999, test cases 0..999 → 1000..1999,
//! training episodes → 2000, 2001, … (CrowdNav's `case_capacity` of 1000 for val and test).
//!
//! Circle crossing, each human in turn: `angle = U·2π`, noise `nx, ny = (U − 0.5)·v_pref`,
//! `p = (R cos angle + nx, R sin angle + ny)`, redrawn while within `r_h + r_a + d_c` of any
//! earlier agent's position or goal (robot included); goal `−p`. Square crossing: a random
//! side; start uniform in that x-half, goal in the other, each redrawn while too close to an
//! earlier agent's start (resp. goal).

use serde::{Deserialize, Serialize};

use crate::config::{EnvConfig, ScenarioKind};
use crate::error::SimError;
use crate::rng::Mt19937;
use crate::state::{FullState, norm};

/// Which set of episodes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    Train,
    Val,
    Test,
}

impl std::str::FromStr for Phase {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "train" => Ok(Phase::Train),
            "val" => Ok(Phase::Val),
            "test" => Ok(Phase::Test),
            _ => Err(format!("unknown phase '{s}' (allowed: train, val, test)")),
        }
    }
}

impl std::fmt::Display for Phase {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Phase::Train => "train",
            Phase::Val => "val",
            Phase::Test => "test",
        })
    }
}

/// CrowdNav's case capacity of the val and test phases.
pub const CASE_CAPACITY: u64 = 1000;

impl Phase {
    /// The seed of case `case` of this phase (CrowdNav's `counter_offset + case`).
    pub fn seed(self, case: u64) -> u64 {
        match self {
            Phase::Val => case,
            Phase::Test => CASE_CAPACITY + case,
            Phase::Train => 2 * CASE_CAPACITY + case,
        }
    }

    /// Default number of evaluation episodes: 500 for test, 100 for val (CrowdNav's sizes).
    pub fn default_episodes(self) -> u64 {
        match self {
            Phase::Test => 500,
            Phase::Val => 100,
            Phase::Train => 100,
        }
    }

    /// Largest case index + 1 (val and test hold 1000 cases; training is unbounded).
    pub fn capacity(self) -> u64 {
        match self {
            Phase::Train => u32::MAX as u64 - 2 * CASE_CAPACITY,
            _ => CASE_CAPACITY,
        }
    }
}

/// The robot and the humans at the start of an episode.
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    pub robot: FullState,
    pub humans: Vec<FullState>,
}

/// Redraws allowed per human before giving up. CrowdNav has no limit and hangs when the humans
/// cannot all fit; herd stops with an error instead (the stream drawn before the limit is
/// CrowdNav's, so results are unchanged wherever CrowdNav terminates within it).
pub const MAX_DRAWS: u32 = 100_000;

/// Draws the scene of seed `seed` exactly as CrowdNav's `reset` does.
pub fn generate(cfg: &EnvConfig, seed: u64) -> Result<Scene, SimError> {
    let mut rng = Mt19937::new(seed as u32);
    let r = cfg.circle_radius;
    let robot = FullState {
        px: 0.0,
        py: -r,
        vx: 0.0,
        vy: 0.0,
        radius: cfg.robot_radius,
        gx: 0.0,
        gy: r,
        v_pref: cfg.robot_v_pref,
        theta: std::f64::consts::FRAC_PI_2,
    };
    let mut humans: Vec<FullState> = Vec::with_capacity(cfg.humans);
    for _ in 0..cfg.humans {
        let (mut radius, mut v_pref) = (cfg.human_radius, cfg.human_v_pref);
        if cfg.randomize_attributes {
            v_pref = rng.uniform(0.5, 1.5);
            radius = rng.uniform(0.3, 0.5);
        }
        let human = match cfg.scenario {
            ScenarioKind::Circle => circle_human(cfg, &mut rng, &robot, &humans, radius, v_pref),
            ScenarioKind::Square => square_human(cfg, &mut rng, &robot, &humans, radius, v_pref),
        };
        let Some(human) = human else {
            return Err(SimError::invalid(
                "env.humans",
                cfg.humans,
                &format!(
                    "small enough to place every human: human {} found no free spot in \
                     {MAX_DRAWS} draws (seed {seed}); lower env.humans or enlarge \
                     env.circle_radius / env.square_width",
                    humans.len()
                ),
            ));
        };
        humans.push(human);
    }
    Ok(Scene { robot, humans })
}

fn circle_human(
    cfg: &EnvConfig,
    rng: &mut Mt19937,
    robot: &FullState,
    humans: &[FullState],
    radius: f64,
    v_pref: f64,
) -> Option<FullState> {
    let d_c = cfg.reward.discomfort_dist;
    for _ in 0..MAX_DRAWS {
        let angle = rng.random() * std::f64::consts::PI * 2.0;
        let px_noise = (rng.random() - 0.5) * v_pref;
        let py_noise = (rng.random() - 0.5) * v_pref;
        let px = cfg.circle_radius * angle.cos() + px_noise;
        let py = cfg.circle_radius * angle.sin() + py_noise;
        let collide = std::iter::once(robot).chain(humans).any(|a| {
            let min_dist = radius + a.radius + d_c;
            norm(px - a.px, py - a.py) < min_dist || norm(px - a.gx, py - a.gy) < min_dist
        });
        if !collide {
            return Some(human_state(px, py, -px, -py, radius, v_pref));
        }
    }
    None
}

fn square_human(
    cfg: &EnvConfig,
    rng: &mut Mt19937,
    robot: &FullState,
    humans: &[FullState],
    radius: f64,
    v_pref: f64,
) -> Option<FullState> {
    let d_c = cfg.reward.discomfort_dist;
    let w = cfg.square_width;
    let sign = if rng.random() > 0.5 { -1.0 } else { 1.0 };
    let start = (0..MAX_DRAWS).find_map(|_| {
        let px = rng.random() * w * 0.5 * sign;
        let py = (rng.random() - 0.5) * w;
        let collide = std::iter::once(robot)
            .chain(humans)
            .any(|a| norm(px - a.px, py - a.py) < radius + a.radius + d_c);
        (!collide).then_some((px, py))
    });
    let (px, py) = start?;
    let goal = (0..MAX_DRAWS).find_map(|_| {
        let gx = rng.random() * w * 0.5 * -sign;
        let gy = (rng.random() - 0.5) * w;
        let collide = std::iter::once(robot)
            .chain(humans)
            .any(|a| norm(gx - a.gx, gy - a.gy) < radius + a.radius + d_c);
        (!collide).then_some((gx, gy))
    });
    let (gx, gy) = goal?;
    Some(human_state(px, py, gx, gy, radius, v_pref))
}

fn human_state(px: f64, py: f64, gx: f64, gy: f64, radius: f64, v_pref: f64) -> FullState {
    FullState {
        px,
        py,
        vx: 0.0,
        vy: 0.0,
        radius,
        gx,
        gy,
        v_pref,
        theta: 0.0,
    }
}
