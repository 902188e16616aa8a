//! Placement beyond CrowdNav's (WORLDS.md §3, §5): the episode's obstacles (HEIGHT's random
//! boxes), the robot by [`RobotSpawn`], the humans by [`HumanSpawn`], and how many of them.
//!
//! Each draw is a rejection sampler over a ChaCha8 stream seeded by `mix(seed, stream)`:
//! - boxes ([`OBSTACLE_STREAM`]): `count` uniform in its range; sides `N(μ, σ)` clipped,
//!   lower-left corner uniform; a box closer than the gap to an earlier one is redrawn, the
//!   gap shrinking by 0.1 after every 100 failures;
//! - the robot ([`SPAWN_STREAM`]): start and goal uniform in the square until
//!   `min_dist ≤ ‖g − s‖ ≤ max_dist`, both clear of the obstacles inflated by `r + 0.25`
//!   ([`OBSTACLE_MARGIN`]) and, for the first 100 tries, the segment crossing at least
//!   `min_crossings` obstacles;
//! - each human (the same stream): a start and goal by the rule, redrawn while within
//!   `r + r' + gap` of an earlier agent's position or goal, within `robot_clearance` of the
//!   robot's start, or in an inflated obstacle;
//! - the counts ([`COUNT_STREAM`]): moving humans uniform in `min_humans..=humans`, static
//!   ones in `min_static_humans..=static_humans`.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::config::EnvConfig;
use crate::layout::{HumanSpawn, RandomBoxes, Rect, RobotSpawn};
use crate::policy::mix;
use crate::sensing::Obstacle;
use crate::state::{FullState, norm};

/// Salt of the obstacles' stream (`mix(seed, OBSTACLE_STREAM)`).
pub const OBSTACLE_STREAM: u64 = 0x6f62_7374_6163_6c65;
/// Salt of the robot's and the humans' placement stream.
pub const SPAWN_STREAM: u64 = 0x7370_6177_6e5f_5f5f;
/// Salt of the crowd-size stream.
pub const COUNT_STREAM: u64 = 0x636f_756e_745f_5f5f;

/// Spawns are kept this far (m) beyond the agent's radius from every obstacle (WORLDS.md §3).
pub const OBSTACLE_MARGIN: f64 = 0.25;

/// How many moving and static humans an episode of seed `seed` has.
pub fn counts(cfg: &EnvConfig, seed: u64) -> (usize, usize) {
    let mut rng = ChaCha8Rng::seed_from_u64(mix(seed, COUNT_STREAM));
    let mut draw = |min: Option<usize>, max: usize| match min {
        Some(lo) if lo < max => rng.random_range(lo..=max),
        _ => max,
    };
    let moving = draw(cfg.min_humans, cfg.humans);
    let fixed = draw(cfg.min_static_humans, cfg.static_humans);
    (moving, fixed)
}

/// The episode's obstacles: the config's fixed ones (assumed valid: `EnvConfig::validate`)
/// and, with `random_boxes`, HEIGHT's boxes of seed `seed`.
pub fn obstacles(cfg: &EnvConfig, seed: u64) -> Vec<Obstacle> {
    let mut out = cfg
        .obstacles
        .fixed()
        .expect("checked by EnvConfig::validate");
    if let Some(r) = &cfg.obstacles.random_boxes {
        let mut rng = ChaCha8Rng::seed_from_u64(mix(seed, OBSTACLE_STREAM));
        for b in random_boxes(r, &mut rng) {
            let shape = Obstacle::aabb("env.obstacles.random_boxes", [b[0], b[1]], [b[2], b[3]])
                .expect("positive sides");
            out.push(shape);
        }
    }
    out
}

fn random_boxes(r: &RandomBoxes, rng: &mut ChaCha8Rng) -> Vec<Rect> {
    let n = rng.random_range(r.count[0]..=r.count[1]) as usize;
    let mut boxes: Vec<Rect> = Vec::with_capacity(n);
    let (mut gap, mut failures) = (r.gap, 0u32);
    while boxes.len() < n {
        let w = (r.side_mean + r.side_std * normal(rng)).clamp(r.side_min, r.side_max);
        let h = (r.side_mean + r.side_std * normal(rng)).clamp(r.side_min, r.side_max);
        let x = rng.random_range(r.corner_min..r.corner_max);
        let y = rng.random_range(r.corner_min..r.corner_max);
        let b = [x, y, x + w, y + h];
        if boxes.iter().all(|o| rect_gap(o, &b) >= gap) {
            boxes.push(b);
        } else {
            failures += 1;
            if failures.is_multiple_of(100) {
                gap -= 0.1;
            }
        }
    }
    boxes
}

/// A standard normal draw (Box–Muller).
fn normal(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// The distance (m) between two rectangles (0 when they overlap).
fn rect_gap(a: &Rect, b: &Rect) -> f64 {
    let dx = (b[0] - a[2]).max(a[0] - b[2]).max(0.0);
    let dy = (b[1] - a[3]).max(a[1] - b[3]).max(0.0);
    dx.hypot(dy)
}

/// Whether a disc of `radius` at `p` keeps `OBSTACLE_MARGIN` clear of every obstacle: not
/// inside a solid polygon, inside every area a clockwise polygon bounds, and farther than
/// `radius + margin` from every edge.
pub fn clear_of(obstacles: &[Obstacle], p: [f64; 2], radius: f64) -> bool {
    let keep = radius + OBSTACLE_MARGIN;
    obstacles.iter().all(|s| {
        let inside = s.vertices().len() > 2 && point_in_polygon(s.vertices(), p);
        let bad_side = match s.winding() {
            crate::sensing::Winding::CounterClockwise => inside,
            crate::sensing::Winding::Clockwise => !inside,
            crate::sensing::Winding::Segment => false,
        };
        !bad_side && s.edges().all(|(a, b)| point_segment(p, a, b) >= keep)
    })
}

fn point_in_polygon(v: &[[f64; 2]], p: [f64; 2]) -> bool {
    let mut inside = false;
    let mut j = v.len() - 1;
    for i in 0..v.len() {
        let (a, b) = (v[i], v[j]);
        if (a[1] > p[1]) != (b[1] > p[1])
            && p[0] < (b[0] - a[0]) * (p[1] - a[1]) / (b[1] - a[1]) + a[0]
        {
            inside = !inside;
        }
        j = i;
    }
    inside
}

/// The distance from `p` to the segment `a`–`b`.
pub fn point_segment(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    crate::env::point_to_segment_dist(a[0], a[1], b[0], b[1], p[0], p[1])
}

/// How many obstacles the segment `a`–`b` crosses (meets an edge of).
fn crossings(obstacles: &[Obstacle], a: [f64; 2], b: [f64; 2]) -> u32 {
    obstacles
        .iter()
        .filter(|o| !o.is_wall() && o.edges().any(|(c, d)| segments_meet(a, b, c, d)))
        .count() as u32
}

fn segments_meet(a: [f64; 2], b: [f64; 2], c: [f64; 2], d: [f64; 2]) -> bool {
    let orient = |p: [f64; 2], q: [f64; 2], r: [f64; 2]| {
        (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0])
    };
    let (d1, d2) = (orient(c, d, a), orient(c, d, b));
    let (d3, d4) = (orient(a, b, c), orient(a, b, d));
    (d1 > 0.0) != (d2 > 0.0) && (d3 > 0.0) != (d4 > 0.0)
}

/// The placement stream of seed `seed`.
pub fn stream(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(mix(seed, SPAWN_STREAM))
}

/// The robot by `rule`, or `None` after `draws` tries (no spot clear of the obstacles).
pub fn robot(
    cfg: &EnvConfig,
    rule: &RobotSpawn,
    obstacles: &[Obstacle],
    rng: &mut ChaCha8Rng,
    draws: u32,
) -> Option<FullState> {
    let r = cfg.robot_radius;
    let state = |s: [f64; 2], g: [f64; 2], theta: f64| FullState {
        px: s[0],
        py: s[1],
        radius: r,
        gx: g[0],
        gy: g[1],
        v_pref: cfg.robot_v_pref,
        theta,
        ..FullState::default()
    };
    let toward = |s: [f64; 2], g: [f64; 2]| (g[1] - s[1]).atan2(g[0] - s[0]);
    match *rule {
        RobotSpawn::Crowdnav => {
            let c = cfg.circle_radius;
            Some(state([0.0, -c], [0.0, c], std::f64::consts::FRAC_PI_2))
        }
        RobotSpawn::Fixed { start, goal, theta } => {
            let clear = clear_of(obstacles, start, r) && clear_of(obstacles, goal, r);
            clear.then(|| state(start, goal, theta.unwrap_or_else(|| toward(start, goal))))
        }
        RobotSpawn::Random {
            half_width: w,
            min_dist,
            max_dist,
            random_heading,
            min_crossings,
        } => (0..draws).find_map(|k| {
            let s = [rng.random_range(-w..=w), rng.random_range(-w..=w)];
            let g = [rng.random_range(-w..=w), rng.random_range(-w..=w)];
            let heading = rng.random_range(0.0..std::f64::consts::TAU);
            let d = norm(g[0] - s[0], g[1] - s[1]);
            let ok = d >= min_dist
                && d <= max_dist
                && clear_of(obstacles, s, r)
                && clear_of(obstacles, g, r)
                && (k >= 100 || crossings(obstacles, s, g) >= min_crossings);
            let theta = if random_heading {
                heading
            } else {
                toward(s, g)
            };
            ok.then(|| state(s, g, theta))
        }),
    }
}

/// One human's start and goal by `rule` (not `Crowdnav`), or `None` after `draws` tries.
#[allow(clippy::too_many_arguments)]
pub fn human(
    rule: &HumanSpawn,
    robot: &FullState,
    humans: &[FullState],
    obstacles: &[Obstacle],
    radius: f64,
    rng: &mut ChaCha8Rng,
    draws: u32,
) -> Option<([f64; 2], [f64; 2])> {
    let (gap, clearance) = match *rule {
        HumanSpawn::Circle {
            gap,
            robot_clearance,
            ..
        }
        | HumanSpawn::Regions {
            gap,
            robot_clearance,
            ..
        } => (gap, robot_clearance),
        HumanSpawn::Crowdnav => unreachable!("CrowdNav's rule is drawn by crate::scenario"),
    };
    let free = |p: [f64; 2], g: [f64; 2]| {
        let agents = std::iter::once(robot).chain(humans);
        let apart = agents.into_iter().all(|a| {
            let min = radius + a.radius + gap;
            norm(p[0] - a.px, p[1] - a.py) >= min
                && norm(p[0] - a.gx, p[1] - a.gy) >= min
                && norm(g[0] - a.gx, g[1] - a.gy) >= min
        });
        apart
            && norm(p[0] - robot.px, p[1] - robot.py) >= clearance
            && clear_of(obstacles, p, radius)
            && clear_of(obstacles, g, radius)
    };
    (0..draws).find_map(|_| {
        let (p, g) = draw_human(rule, rng);
        free(p, g).then_some((p, g))
    })
}

fn draw_human(rule: &HumanSpawn, rng: &mut ChaCha8Rng) -> ([f64; 2], [f64; 2]) {
    match rule {
        HumanSpawn::Circle {
            radius,
            noise,
            positive_noise,
            ..
        } => {
            let angle = rng.random::<f64>() * std::f64::consts::TAU;
            let offset = if *positive_noise { 0.0 } else { 0.5 };
            let nx = (rng.random::<f64>() - offset) * noise;
            let ny = (rng.random::<f64>() - offset) * noise;
            let p = [radius * angle.cos() + nx, radius * angle.sin() + ny];
            (p, [-p[0], -p[1]])
        }
        HumanSpawn::Regions { starts, goals, .. } => {
            let k = rng.random_range(0..starts.len());
            (in_rect(&starts[k], rng), in_rect(&goals[k], rng))
        }
        HumanSpawn::Crowdnav => unreachable!("CrowdNav's rule is drawn by crate::scenario"),
    }
}

fn in_rect(r: &Rect, rng: &mut ChaCha8Rng) -> [f64; 2] {
    [
        r[0] + rng.random::<f64>() * (r[2] - r[0]),
        r[1] + rng.random::<f64>() * (r[3] - r[1]),
    ]
}
