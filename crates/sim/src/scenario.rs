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

/// Draws allowed per human within one attempt at a scene. CrowdNav redraws without limit
/// (and hangs where no spot is left); herd follows CrowdNav's stream for up to this many
/// draws, which covers every case of the paper's worlds (the most any of the first 1000 test
/// cases with 20 humans in the 4 m circle needs is about 9·10⁶), so results are CrowdNav's
/// wherever CrowdNav terminates within it.
pub const MAX_DRAWS: u32 = 10_000_000;

/// Attempts at a scene before giving up. Where a human finds no spot within the first
/// attempt's [`MAX_DRAWS`] (the humans placed before it left none: CrowdNav would hang), the
/// placement starts again from the first human, the RNG stream going on, with
/// [`RESTART_DRAWS`] per human (no CrowdNav stream to follow there); a crowd that fits (see
/// [`check_fits`]) is placed within a few, and one that cannot is refused in about a second.
pub const MAX_ATTEMPTS: u32 = 20;

/// Draws per human of every attempt after the first, and of [`check_fits`]' attempts.
pub const RESTART_DRAWS: u32 = MAX_DRAWS / 100;

/// Draws the scene of seed `seed` exactly as CrowdNav's `reset` does (see [`MAX_DRAWS`] and
/// [`MAX_ATTEMPTS`] for what herd does where CrowdNav would hang).
pub fn generate(cfg: &EnvConfig, seed: u64) -> Result<Scene, SimError> {
    place(cfg, seed, MAX_DRAWS).map_err(|placed| {
        SimError::invalid(
            "env.humans",
            cfg.humans,
            &format!(
                "small enough to place every human: in {MAX_ATTEMPTS} attempts, human \
                 {placed} found no free spot (seed {seed}); lower env.humans or enlarge \
                 env.circle_radius / env.square_width"
            ),
        )
    })
}

/// Test seeds a crowd is placed at by [`check_fits`] (the first test cases).
pub const PROBE_CASES: u64 = 8;

/// Refuses, when the world is configured, a crowd that the sampler cannot place: the first
/// [`PROBE_CASES`] test cases must each be placed within [`MAX_ATTEMPTS`] attempts of
/// [`RESTART_DRAWS`] draws per human (the sampler's own restarts, so a crowd that passes is
/// placed in every case at run time, whose first attempt has 100 times the draws). The error
/// names the largest number of humans that does fit.
pub fn check_fits(cfg: &EnvConfig) -> Result<(), SimError> {
    let fits = |humans: usize| {
        let c = EnvConfig {
            humans,
            ..cfg.clone()
        };
        (0..PROBE_CASES).all(|k| place(&c, Phase::Test.seed(k), RESTART_DRAWS).is_ok())
    };
    if fits(cfg.humans) {
        return Ok(());
    }
    // The largest count that fits, by bisection (0 humans always fit).
    let (mut lo, mut hi) = (0, cfg.humans);
    while hi - lo > 1 {
        let mid = lo + (hi - lo) / 2;
        if fits(mid) { lo = mid } else { hi = mid }
    }
    let (field, extent) = match cfg.scenario {
        ScenarioKind::Circle => ("env.circle_radius", cfg.circle_radius),
        ScenarioKind::Square => ("env.square_width", cfg.square_width),
    };
    Err(SimError::invalid(
        "env.humans",
        cfg.humans,
        &format!(
            "at most {lo} to fit this world: {} humans cannot all be placed apart from each \
             other, the robot and their goals ({field} = {extent}); lower env.humans or \
             enlarge {field}",
            cfg.humans
        ),
    ))
}

/// Places the robot and `cfg.humans` humans from seed `seed`: [`MAX_ATTEMPTS`] attempts, the
/// first of at most `first_draws` draws per human, the others of [`RESTART_DRAWS`]; `Err`
/// gives how many humans the last attempt placed.
fn place(cfg: &EnvConfig, seed: u64, first_draws: u32) -> Result<Scene, usize> {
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
        omega: 0.0,
    };
    let mut placed = 0;
    for attempt in 0..MAX_ATTEMPTS {
        let draws = if attempt == 0 {
            first_draws
        } else {
            RESTART_DRAWS
        };
        match place_humans(cfg, &mut rng, &robot, draws) {
            Ok(humans) => return Ok(Scene { robot, humans }),
            Err(n) => placed = n,
        }
    }
    Err(placed)
}

/// One attempt: each human in turn, as CrowdNav draws them; `Err` gives how many were placed.
fn place_humans(
    cfg: &EnvConfig,
    rng: &mut Mt19937,
    robot: &FullState,
    draws: u32,
) -> Result<Vec<FullState>, usize> {
    let mut humans: Vec<FullState> = Vec::with_capacity(cfg.humans);
    for _ in 0..cfg.humans {
        let (mut radius, mut v_pref) = (cfg.human_radius, cfg.human_v_pref);
        if cfg.randomize_attributes {
            v_pref = rng.uniform(0.5, 1.5);
            radius = rng.uniform(0.3, 0.5);
        }
        let spot = Spot {
            robot,
            humans: &humans,
            radius,
            v_pref,
            draws,
        };
        let human = match cfg.scenario {
            ScenarioKind::Circle => circle_human(cfg, rng, &spot),
            ScenarioKind::Square => square_human(cfg, rng, &spot),
        };
        match human {
            Some((px, py, gx, gy)) => humans.push(human_state(px, py, gx, gy, radius, v_pref)),
            None => return Err(humans.len()),
        }
    }
    Ok(humans)
}

/// What a new human is drawn against: the agents placed so far, its radius (m) and
/// preferred speed (m/s, the scale of the circle's noise), and the draws it may take.
struct Spot<'a> {
    robot: &'a FullState,
    humans: &'a [FullState],
    radius: f64,
    v_pref: f64,
    draws: u32,
}

impl Spot<'_> {
    fn agents(&self) -> impl Iterator<Item = &FullState> {
        std::iter::once(self.robot).chain(self.humans)
    }
}

/// A start `(px, py)` and goal `(−px, −py)` on the circle, or `None` after `spot.draws` draws.
fn circle_human(cfg: &EnvConfig, rng: &mut Mt19937, spot: &Spot) -> Option<(f64, f64, f64, f64)> {
    let d_c = cfg.reward.discomfort_dist;
    for _ in 0..spot.draws {
        let angle = rng.random() * std::f64::consts::PI * 2.0;
        let px_noise = (rng.random() - 0.5) * spot.v_pref;
        let py_noise = (rng.random() - 0.5) * spot.v_pref;
        let px = cfg.circle_radius * angle.cos() + px_noise;
        let py = cfg.circle_radius * angle.sin() + py_noise;
        let collide = spot.agents().any(|a| {
            let min_dist = spot.radius + a.radius + d_c;
            norm(px - a.px, py - a.py) < min_dist || norm(px - a.gx, py - a.gy) < min_dist
        });
        if !collide {
            return Some((px, py, -px, -py));
        }
    }
    None
}

/// A start in one x-half of the square and a goal in the other, or `None` after `spot.draws`
/// draws of either.
fn square_human(cfg: &EnvConfig, rng: &mut Mt19937, spot: &Spot) -> Option<(f64, f64, f64, f64)> {
    let d_c = cfg.reward.discomfort_dist;
    let w = cfg.square_width;
    let sign = if rng.random() > 0.5 { -1.0 } else { 1.0 };
    let start = (0..spot.draws).find_map(|_| {
        let px = rng.random() * w * 0.5 * sign;
        let py = (rng.random() - 0.5) * w;
        let collide = spot
            .agents()
            .any(|a| norm(px - a.px, py - a.py) < spot.radius + a.radius + d_c);
        (!collide).then_some((px, py))
    });
    let (px, py) = start?;
    let goal = (0..spot.draws).find_map(|_| {
        let gx = rng.random() * w * 0.5 * -sign;
        let gy = (rng.random() - 0.5) * w;
        let collide = spot
            .agents()
            .any(|a| norm(gx - a.gx, gy - a.gy) < spot.radius + a.radius + d_c);
        (!collide).then_some((gx, gy))
    });
    let (gx, gy) = goal?;
    Some((px, py, gx, gy))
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
        omega: 0.0,
    }
}
