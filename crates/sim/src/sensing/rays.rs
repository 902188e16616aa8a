//! Ray casting: the lidar, field of view, range and occlusion (WORLDS.md §4).
//!
//! **Rays.** A fan of `n` rays from the robot's centre: ray k leaves at angle
//! `θ + k·2π/n` (k = 0..n, counter-clockwise, ray 0 along the heading θ). Its direction is
//! `(cos k·2π/n, sin k·2π/n)` turned by the heading, so with θ = 0 ray 0 is exactly (1, 0).
//!
//! **Speed.** A ray is tested only against the edges and discs whose angular interval (seen
//! from the robot, widened by one ray each side so rounding cannot lose a ray) contains
//! it; the test itself is exact ([`ray_segment`], [`ray_disc`]), so the result is the
//! brute-force one. HEIGHT's world costs a few hundred tests per fan instead of 8,000.

use std::f64::consts::{PI, TAU};

use super::config::SensorConfig;
use super::geometry::{Edges, cross, ray_disc, ray_segment};
use crate::state::{FullState, ObservableState};

/// Where the robot is and where it faces: centre (m), heading (rad), disc radius (m).
///
/// CrowdNav++ takes a holonomic robot's heading as `atan2(vy, vx)`; a unicycle's is θ.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    pub px: f64,
    pub py: f64,
    pub theta: f64,
    pub radius: f64,
}

impl Pose {
    /// The robot's position, heading `theta` and radius.
    pub fn of(robot: &FullState) -> Pose {
        Pose {
            px: robot.px,
            py: robot.py,
            theta: robot.theta,
            radius: robot.radius,
        }
    }
}

/// Reusable buffers of the sensors, so that sensing allocates nothing once warm.
#[derive(Clone, Debug, Default)]
pub struct Scratch {
    /// `(cos, sin)` of k·2π/n for the last n asked for.
    fan: Vec<[f64; 2]>,
    /// World-frame ray directions of the present call.
    dirs: Vec<[f64; 2]>,
    /// Distance to the first obstacle edge per ray (∞: none).
    walls: Vec<f64>,
    /// Nearest human per ray: (distance, index); (∞, MAX) for none.
    nearest: Vec<(f64, u32)>,
    /// Humans that some ray hits first.
    hit: Vec<bool>,
}

impl Scratch {
    /// Fills `dirs` with the world directions of n rays about `theta`.
    fn aim(&mut self, n: usize, theta: f64) {
        if self.fan.len() != n {
            let step = TAU / n as f64;
            self.fan.clear();
            self.fan
                .extend((0..n).map(|k| [(k as f64 * step).cos(), (k as f64 * step).sin()]));
        }
        let (s, c) = theta.sin_cos();
        self.dirs.clear();
        self.dirs.extend(
            self.fan
                .iter()
                .map(|f| [f[0] * c - f[1] * s, f[0] * s + f[1] * c]),
        );
    }
}

/// The candidate rays of an angular interval `[start, start + span]` (world angles, rad):
/// indices of the rays near it, widened by one ray each side; all rays for a wide interval.
fn candidates(start: f64, span: f64, theta: f64, n: usize) -> impl Iterator<Item = usize> {
    let step = TAU / n as f64;
    let rel = (start - theta).rem_euclid(TAU);
    let lo = (rel / step).floor() as i64 - 1;
    let hi = ((rel + span) / step).ceil() as i64 + 1;
    let count = if span >= PI - 0.1 || hi < lo {
        n as i64
    } else {
        (hi - lo + 1).min(n as i64)
    };
    let first = if count == n as i64 { 0 } else { lo };
    (0..count).map(move |i| (first + i).rem_euclid(n as i64) as usize)
}

/// The angular interval an edge covers from `o`: (start, span); span ≥ π − 0.1 (all rays)
/// when `o` is on, or nearly on, the edge's line.
fn edge_interval(o: [f64; 2], seg: &[f64; 4]) -> (f64, f64) {
    let a = [seg[0] - o[0], seg[1] - o[1]];
    let b = [a[0] + seg[2], a[1] + seg[3]];
    if cross(a, b) == 0.0 {
        return (0.0, TAU);
    }
    let (pa, pb) = (a[1].atan2(a[0]), b[1].atan2(b[0]));
    let d = (pb - pa).rem_euclid(TAU);
    if d <= PI { (pa, d) } else { (pb, TAU - d) }
}

/// Distance from `o` to the first edge along each ray in `dirs` (∞ where none), into
/// `walls`.
fn scan_edges(o: [f64; 2], theta: f64, dirs: &[[f64; 2]], edges: &Edges, walls: &mut Vec<f64>) {
    let n = dirs.len();
    walls.clear();
    walls.resize(n, f64::INFINITY);
    for seg in edges.facing(o) {
        let (start, span) = edge_interval(o, seg);
        for k in candidates(start, span, theta, n) {
            let t = ray_segment(o, dirs[k], seg);
            if t < walls[k] {
                walls[k] = t;
            }
        }
    }
}

/// The lidar (HEIGHT): the distance (m) from the robot's centre to the first obstacle or
/// wall edge along each of `n_rays` rays (see the module's ray order), `range` where
/// nothing is within it; humans are not seen. `out` is resized to `n_rays` (allocation-free
/// once warm). `n_rays = 0` gives an empty scan ([`super::Rays::validate`] refuses it at
/// config time).
pub fn lidar(
    robot: &Pose,
    edges: &Edges,
    n_rays: usize,
    range: f64,
    scratch: &mut Scratch,
    out: &mut Vec<f64>,
) {
    out.clear();
    if n_rays == 0 {
        return;
    }
    scratch.aim(n_rays, robot.theta);
    let o = [robot.px, robot.py];
    scan_edges(o, robot.theta, &scratch.dirs, edges, &mut scratch.walls);
    out.extend(scratch.walls.iter().map(|&t| t.min(range)));
}

/// Whether `h` is within the field of view `fov` (rad) about the heading, CrowdNav++'s
/// `detect_visible`: the angle `acos(clip(û_heading · û_to_human, −1, 1)) ≤ fov/2`; a human
/// at the robot's very centre is in view.
pub fn in_fov(robot: &Pose, h: &ObservableState, fov: f64) -> bool {
    if fov >= TAU {
        return true;
    }
    let (dx, dy) = (h.px - robot.px, h.py - robot.py);
    let d = (dx * dx + dy * dy).sqrt();
    if d == 0.0 {
        return true;
    }
    let (s, c) = robot.theta.sin_cos();
    let cos = ((c * dx + s * dy) / d).clamp(-1.0, 1.0);
    cos.acos() <= fov / 2.0
}

/// Whether `h` is within `range` (m) between edges: centre distance − r_robot − r_human ≤
/// range (CrowdNav++); `None` is unlimited.
pub fn in_range(robot: &Pose, h: &ObservableState, range: Option<f64>) -> bool {
    range.is_none_or(|r| {
        let (dx, dy) = (h.px - robot.px, h.py - robot.py);
        (dx * dx + dy * dy).sqrt() - robot.radius - h.radius <= r
    })
}

/// Which humans the robot detects, into `mask` (resized to `humans.len()`, true = detected);
/// returns how many. A human is detected when it is in the field of view ([`in_fov`]), in
/// range ([`in_range`]) and, with `cfg.occlusion`, not occluded: some ray of the fan (the
/// module's ray order; `cfg.occlusion.rays` rays reaching `cfg.occlusion.range` m from the
/// robot's centre) meets its disc first, at a distance ≤ the fan's range and strictly
/// nearer than every obstacle edge on that ray (an edge at the same distance hides it).
/// Every human occludes, seen or not; two discs met at exactly the same distance go to the
/// lower index. `cfg` is assumed valid ([`SensorConfig::validate`]).
pub fn detect(
    robot: &Pose,
    humans: &[ObservableState],
    cfg: &SensorConfig,
    edges: &Edges,
    scratch: &mut Scratch,
    mask: &mut Vec<bool>,
) -> usize {
    in_view(robot, humans, cfg, mask);
    if let Some(fan) = &cfg.occlusion {
        first_hits(robot, humans, edges, fan.rays as usize, fan.range, scratch);
        return apply_hits(mask, &scratch.hit);
    }
    mask.iter().filter(|&&m| m).count()
}

/// Marks in `scratch.hit` each human that some of the n rays meets first (see [`detect`]).
fn first_hits(
    robot: &Pose,
    humans: &[ObservableState],
    edges: &Edges,
    n: usize,
    range: f64,
    scratch: &mut Scratch,
) {
    if n > 0 {
        scratch.aim(n, robot.theta);
        let o = [robot.px, robot.py];
        scan_edges(o, robot.theta, &scratch.dirs, edges, &mut scratch.walls);
    }
    hits_before_walls(robot, humans, n, range, scratch);
}

/// [`first_hits`] once `scratch` holds the fan's directions and wall distances.
fn hits_before_walls(
    robot: &Pose,
    humans: &[ObservableState],
    n: usize,
    range: f64,
    scratch: &mut Scratch,
) {
    scratch.hit.clear();
    scratch.hit.resize(humans.len(), false);
    if n == 0 {
        return;
    }
    let o = [robot.px, robot.py];
    scratch.nearest.clear();
    scratch.nearest.resize(n, (f64::INFINITY, u32::MAX));
    for (j, h) in humans.iter().enumerate() {
        let (start, span) = disc_interval(o, h);
        for k in candidates(start, span, robot.theta, n) {
            let t = ray_disc(o, scratch.dirs[k], [h.px, h.py], h.radius);
            if t < scratch.nearest[k].0 {
                scratch.nearest[k] = (t, j as u32);
            }
        }
    }
    for (k, &(t, j)) in scratch.nearest.iter().enumerate() {
        if t <= range && t < scratch.walls[k] {
            scratch.hit[j as usize] = true;
        }
    }
}

/// A whole sensor reading, [`detect`] into `mask` and, with `cfg.lidar`, [`lidar`] into
/// `scan` (emptied without one); returns how many humans are detected. When the lidar and
/// the occlusion fan have the same rays (HEIGHT) the obstacles are cast once for both; the
/// results are those of the two calls.
pub fn sense(
    robot: &Pose,
    humans: &[ObservableState],
    cfg: &SensorConfig,
    edges: &Edges,
    scratch: &mut Scratch,
    mask: &mut Vec<bool>,
    scan: &mut Vec<f64>,
) -> usize {
    match (&cfg.lidar, &cfg.occlusion) {
        (Some(l), Some(o)) if l.rays == o.rays && l.rays > 0 => {
            lidar(robot, edges, l.rays as usize, l.range, scratch, scan);
            in_view(robot, humans, cfg, mask);
            hits_before_walls(robot, humans, o.rays as usize, o.range, scratch);
            apply_hits(mask, &scratch.hit)
        }
        _ => {
            match &cfg.lidar {
                Some(l) => lidar(robot, edges, l.rays as usize, l.range, scratch, scan),
                None => scan.clear(),
            }
            detect(robot, humans, cfg, edges, scratch, mask)
        }
    }
}

/// The FoV-and-range part of [`detect`], into `mask`.
fn in_view(robot: &Pose, humans: &[ObservableState], cfg: &SensorConfig, mask: &mut Vec<bool>) {
    mask.clear();
    mask.extend(
        humans
            .iter()
            .map(|h| in_fov(robot, h, cfg.fov) && in_range(robot, h, cfg.range)),
    );
}

/// Keeps in `mask` only the humans a ray met first; returns how many are left.
fn apply_hits(mask: &mut [bool], hit: &[bool]) -> usize {
    for (m, &h) in mask.iter_mut().zip(hit) {
        *m &= h;
    }
    mask.iter().filter(|&&m| m).count()
}

/// The angular interval a disc covers from `o`: (start, span); all rays from inside it.
fn disc_interval(o: [f64; 2], h: &ObservableState) -> (f64, f64) {
    let (dx, dy) = (h.px - o[0], h.py - o[1]);
    let d = (dx * dx + dy * dy).sqrt();
    if d <= h.radius {
        return (0.0, TAU);
    }
    let half = (h.radius / d).asin();
    (dy.atan2(dx) - half, 2.0 * half)
}
