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

use rand_chacha::ChaCha8Rng;

use crate::config::{EnvConfig, ScenarioKind};
use crate::error::SimError;
use crate::layout::{HumanSpawn, RobotSpawn};
use crate::rng::Mt19937;
use crate::sensing::Obstacle;
use crate::spawn;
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

/// The robot, the humans and the obstacles at the start of an episode.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Scene {
    pub robot: FullState,
    /// The moving humans, then `static_humans` static ones.
    pub humans: Vec<FullState>,
    /// How many of `humans`, the last ones, never move.
    pub static_humans: usize,
    /// The episode's obstacles and walls.
    pub obstacles: Vec<Obstacle>,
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
    place(cfg, seed, MAX_DRAWS).map_err(|placed| unplaced(cfg, seed, placed))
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
            min_humans: None,
            min_static_humans: None,
            ..cfg.clone()
        };
        (0..PROBE_CASES).all(|k| place(&c, Phase::Test.seed(k), RESTART_DRAWS).is_ok())
    };
    if fits(cfg.humans) {
        return Ok(());
    }
    if let Err(ROBOT_UNPLACED) = place(cfg, Phase::Test.seed(0), RESTART_DRAWS) {
        return Err(unplaced(cfg, Phase::Test.seed(0), ROBOT_UNPLACED));
    }
    // The largest count that fits, by bisection (0 humans always fit).
    let (mut lo, mut hi) = (0, cfg.humans);
    while hi - lo > 1 {
        let mid = lo + (hi - lo) / 2;
        if fits(mid) { lo = mid } else { hi = mid }
    }
    let field = extent_hint(cfg);
    Err(SimError::invalid(
        "env.humans",
        cfg.humans,
        &format!(
            "at most {lo} to fit this world: {} humans cannot all be placed apart from each \
             other, the robot, their goals and the obstacles ({field}); lower env.humans \
             or enlarge {field}",
            cfg.humans
        ),
    ))
}

/// The fields whose size bounds where humans can be placed, for error messages.
fn extent_hint(cfg: &EnvConfig) -> String {
    match (&cfg.spawn.humans, cfg.scenario) {
        (HumanSpawn::Crowdnav, ScenarioKind::Circle) => {
            format!("env.circle_radius = {}", cfg.circle_radius)
        }
        (HumanSpawn::Crowdnav, ScenarioKind::Square) => {
            format!("env.square_width = {}", cfg.square_width)
        }
        _ => "the regions of env.spawn.humans".to_string(),
    }
}

/// Places the robot and the episode's humans from seed `seed`: [`MAX_ATTEMPTS`] attempts,
/// the first of at most `first_draws` draws per human, the others of [`RESTART_DRAWS`];
/// `Err` gives how many humans the last attempt placed.
fn place(cfg: &EnvConfig, seed: u64, first_draws: u32) -> Result<Scene, usize> {
    let (moving, statics) = spawn::counts(cfg, seed);
    let obstacles = spawn::obstacles(cfg, seed);
    let mut stream = spawn::stream(seed);
    let robot = match cfg.spawn.robot {
        RobotSpawn::Crowdnav => crowdnav_robot(cfg),
        ref rule => match spawn::robot(cfg, rule, &obstacles, &mut stream, RESTART_DRAWS) {
            Some(robot) => robot,
            None => return Err(ROBOT_UNPLACED),
        },
    };
    let crowd = Crowd {
        robot: &robot,
        obstacles: &obstacles,
        count: moving + statics,
    };
    let mut rng = Mt19937::new(seed as u32);
    let mut placed = 0;
    for attempt in 0..MAX_ATTEMPTS {
        let draws = if attempt == 0 {
            first_draws
        } else {
            RESTART_DRAWS
        };
        let humans = match cfg.spawn.humans {
            HumanSpawn::Crowdnav => place_humans(cfg, &mut rng, &crowd, draws),
            _ => spawn_humans(cfg, &mut stream, &crowd, draws.min(RESTART_DRAWS)),
        };
        match humans {
            Ok(mut humans) => {
                for h in &mut humans[moving..] {
                    (h.gx, h.gy) = (h.px, h.py);
                }
                return Ok(Scene {
                    robot,
                    humans,
                    static_humans: statics,
                    obstacles,
                });
            }
            Err(n) => placed = n,
        }
    }
    Err(placed)
}

/// What [`place`] returns when the robot itself cannot be placed.
const ROBOT_UNPLACED: usize = usize::MAX;

/// The error of a scene that cannot be placed: `placed` humans were (or the robot was not,
/// [`ROBOT_UNPLACED`]).
fn unplaced(cfg: &EnvConfig, seed: u64, placed: usize) -> SimError {
    if placed == ROBOT_UNPLACED {
        return SimError::invalid(
            "env.spawn.robot",
            format!("{:?}", cfg.spawn.robot),
            &format!(
                "a rule that places the robot's start and goal clear of the obstacles \
                 (by its radius + {} m; seed {seed}): move them, or the obstacles",
                spawn::OBSTACLE_MARGIN
            ),
        );
    }
    SimError::invalid(
        "env.humans",
        cfg.humans,
        &format!(
            "small enough to place every human: in {MAX_ATTEMPTS} attempts, human \
             {placed} found no free spot (seed {seed}); lower env.humans or enlarge {}",
            extent_hint(cfg)
        ),
    )
}

/// CrowdNav's robot: start `(0, −R)`, goal `(0, R)`, heading π/2.
fn crowdnav_robot(cfg: &EnvConfig) -> FullState {
    let r = cfg.circle_radius;
    FullState {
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
    }
}

/// What the humans are placed around: the robot, the obstacles, and how many to place.
struct Crowd<'a> {
    robot: &'a FullState,
    obstacles: &'a [Obstacle],
    count: usize,
}

/// The humans' attributes: the config's, or drawn from `draw` (`randomize_attributes`).
fn attributes(cfg: &EnvConfig, draw: impl FnOnce() -> (f64, f64)) -> (f64, f64) {
    if cfg.randomize_attributes {
        draw()
    } else {
        (cfg.human_radius, cfg.human_v_pref)
    }
}

/// One attempt with a rule of [`crate::spawn`] on its ChaCha8 stream.
fn spawn_humans(
    cfg: &EnvConfig,
    rng: &mut ChaCha8Rng,
    crowd: &Crowd,
    draws: u32,
) -> Result<Vec<FullState>, usize> {
    use rand::RngExt;
    let mut humans: Vec<FullState> = Vec::with_capacity(crowd.count);
    for _ in 0..crowd.count {
        let (radius, v_pref) = attributes(cfg, || {
            let v = rng.random_range(0.5..1.5);
            (rng.random_range(0.3..0.5), v)
        });
        let rule = &cfg.spawn.humans;
        match spawn::human(
            rule,
            crowd.robot,
            &humans,
            crowd.obstacles,
            radius,
            rng,
            draws,
        ) {
            Some((p, g)) => humans.push(human_state(p[0], p[1], g[0], g[1], radius, v_pref)),
            None => return Err(humans.len()),
        }
    }
    Ok(humans)
}

/// One attempt: each human in turn, as CrowdNav draws them; `Err` gives how many were placed.
fn place_humans(
    cfg: &EnvConfig,
    rng: &mut Mt19937,
    crowd: &Crowd,
    draws: u32,
) -> Result<Vec<FullState>, usize> {
    let mut humans: Vec<FullState> = Vec::with_capacity(crowd.count);
    for _ in 0..crowd.count {
        let (radius, v_pref) = attributes(cfg, || {
            let v = rng.uniform(0.5, 1.5);
            (rng.uniform(0.3, 0.5), v)
        });
        let spot = Spot {
            robot: crowd.robot,
            humans: &humans,
            obstacles: crowd.obstacles,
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
    /// The episode's obstacles: a spot in one (inflated) is redrawn; none in CrowdNav's
    /// worlds, whose streams are then CrowdNav's.
    obstacles: &'a [Obstacle],
    radius: f64,
    v_pref: f64,
    draws: u32,
}

impl Spot<'_> {
    fn agents(&self) -> impl Iterator<Item = &FullState> {
        std::iter::once(self.robot).chain(self.humans)
    }

    /// Whether `p` is clear of the obstacles (always, without any).
    fn clear(&self, p: [f64; 2]) -> bool {
        self.obstacles.is_empty() || spawn::clear_of(self.obstacles, p, self.radius)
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
        if !collide && spot.clear([px, py]) && spot.clear([-px, -py]) {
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
        (!collide && spot.clear([px, py])).then_some((px, py))
    });
    let (px, py) = start?;
    let goal = (0..spot.draws).find_map(|_| {
        let gx = rng.random() * w * 0.5 * -sign;
        let gy = (rng.random() - 0.5) * w;
        let collide = spot
            .agents()
            .any(|a| norm(gx - a.gx, gy - a.gy) < spot.radius + a.radius + d_c);
        (!collide && spot.clear([gx, gy])).then_some((gx, gy))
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
