//! Ray casting: the lidar, field of view, range and occlusion (WORLDS.md §4).
//!
//! **Rays.** A fan of `n` rays from the robot's centre: ray k leaves at angle
//! `θ + k·(2π/n)` (k = 0..n, counter-clockwise, ray 0 along the heading θ). Its direction
//! is `(cos k·(2π/n), sin k·(2π/n))` turned by the heading, so with θ = 0 ray 0 is exactly
//! (1, 0). Obstacle edges are one-sided as in RVO2 ([`Edges`]).
//!
//! **Speed.** A ray is tested only against the edges and discs whose angular interval seen
//! from the robot contains it, the interval found with a cheap `atan2` ([`ATAN2_ERR`]) and
//! widened by four times its error and one ray each side, so that no ray is lost; the test
//! itself is exact ([`super::ray_segment`], [`super::ray_disc`], the same bits), so the
//! result is the brute-force one (tested against it). HEIGHT's world costs about 365
//! ray–edge tests per 180-ray fan instead of 7,920.

use std::f64::consts::{FRAC_PI_2, PI, TAU};

use super::config::SensorConfig;
use super::geometry::{Edges, collinear_hit, cross};
use crate::state::{FullState, ObservableState};

/// Where the robot is and where it faces: centre (m), heading (rad), disc radius (m).
///
/// CrowdNav++ takes a holonomic robot's heading as `atan2(vy, vx)`; a unicycle's is θ.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// Centre, x (m, world frame).
    pub px: f64,
    /// Centre, y (m, world frame).
    pub py: f64,
    /// Heading (rad, world frame): ray 0 and the centre of the field of view.
    pub theta: f64,
    /// Disc radius (m), for the range between edges.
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

    /// Aims n rays from `robot` ([`Scratch::aim`]) and casts them at `edges`: `dirs` and
    /// `walls` then hold the fan's directions and first-edge distances.
    fn cast(&mut self, robot: &Pose, edges: &Edges, n: usize) {
        self.aim(n, robot.theta);
        let o = [robot.px, robot.py];
        let theta = robot.theta.rem_euclid(TAU);
        scan_edges(o, theta, &self.dirs, edges, &mut self.walls);
    }
}

/// The most `approx_atan2` is off by (rad); a test checks it over a dense sweep (its worst
/// is 2.03e-4).
pub const ATAN2_ERR: f64 = 5e-4;

/// How far every candidate interval is widened each side (rad): the error of its two
/// approximate angles, twice over.
const MARGIN: f64 = 4.0 * ATAN2_ERR;

/// `atan2(y, x)` in [−π, π] within [`ATAN2_ERR`] (a 7th-order odd polynomial on the octant):
/// only for choosing candidate rays, never for a distance. About 10× cheaper than libm's.
#[inline]
pub(crate) fn approx_atan2(y: f64, x: f64) -> f64 {
    let (ax, ay) = (x.abs(), y.abs());
    let (lo, hi) = if ax < ay { (ax, ay) } else { (ay, ax) };
    if hi == 0.0 {
        return 0.0;
    }
    let a = lo / hi;
    let s = a * a;
    let mut r = ((-0.046_496_474_9 * s + 0.159_314_22) * s - 0.327_622_764) * s * a + a;
    if ay > ax {
        r = FRAC_PI_2 - r;
    }
    if x < 0.0 {
        r = PI - r;
    }
    if y < 0.0 { -r } else { r }
}

/// The candidate rays of an angular interval `[start, start + span]` (rad, relative to the
/// heading, `start` in [−3π, 3π]): the rays within it widened by [`MARGIN`] and one ray
/// each side; all rays for a wide interval.
fn candidates(start: f64, span: f64, n: usize) -> impl Iterator<Item = usize> {
    let step = TAU / n as f64;
    let mut rel = start - MARGIN;
    for _ in 0..2 {
        if rel < 0.0 {
            rel += TAU;
        }
    }
    if !(rel.is_finite() && span.is_finite()) {
        // A NaN or infinite pose or human: every ray, and the exact tests decide.
        return all_rays(0, n as i64, n);
    }
    let lo = (rel / step).floor() as i64 - 1;
    let hi = ((rel + span + 2.0 * MARGIN) / step).ceil() as i64 + 1;
    let count = if span >= PI - 0.1 || hi < lo {
        n as i64
    } else {
        (hi - lo + 1).min(n as i64)
    };
    // One integer division per interval, none per ray: first ∈ [0, n), count ≤ n.
    let first = if count == n as i64 { 0 } else { lo };
    all_rays(first, count, n)
}

/// `count` (≤ n) ray indices from `first` on, cyclically.
fn all_rays(first: i64, count: i64, n: usize) -> impl Iterator<Item = usize> {
    let first = first.rem_euclid(n as i64) as usize;
    (0..count.max(0) as usize).map(move |i| {
        let k = first + i;
        if k >= n { k - n } else { k }
    })
}

/// The angular interval an edge covers from `o`, relative to the heading `theta`
/// (in [0, 2π)): (start, span); span ≥ π − 0.1 (all rays) when `o` is on, or nearly on,
/// the edge's line.
fn edge_interval(o: [f64; 2], theta: f64, seg: &[f64; 4]) -> (f64, f64) {
    let a = [seg[0] - o[0], seg[1] - o[1]];
    let b = [a[0] + seg[2], a[1] + seg[3]];
    if cross(a, b) == 0.0 {
        return (0.0, TAU);
    }
    let (pa, pb) = (approx_atan2(a[1], a[0]), approx_atan2(b[1], b[0]));
    let mut d = pb - pa;
    if d < 0.0 {
        d += TAU;
    }
    if d <= PI {
        (pa - theta, d)
    } else {
        (pb - theta, TAU - d)
    }
}

/// Distance from `o` to the first edge along each ray in `dirs` (∞ where none), into
/// `walls`; `theta` is the heading in [0, 2π).
fn scan_edges(o: [f64; 2], theta: f64, dirs: &[[f64; 2]], edges: &Edges, walls: &mut Vec<f64>) {
    let n = dirs.len();
    walls.clear();
    walls.resize(n, f64::INFINITY);
    for seg in edges.facing(o) {
        let (start, span) = edge_interval(o, theta, seg);
        // `ray_segment` with what does not depend on the ray computed once (same bits).
        let w = [seg[0] - o[0], seg[1] - o[1]];
        let e = [seg[2], seg[3]];
        let tn = cross(w, e);
        for k in candidates(start, span, n) {
            let u = dirs[k];
            let denom = cross(u, e);
            let sn = cross(w, u);
            // Branch-free for the hit or miss, which no predictor can guess.
            let ahead = (denom > 0.0) & (tn >= 0.0) & (sn >= 0.0) & (sn <= denom);
            let behind = (denom < 0.0) & (tn <= 0.0) & (sn <= 0.0) & (sn >= denom);
            let t = if denom == 0.0 {
                collinear_hit(w, u, e)
            } else if ahead | behind {
                tn / denom
            } else {
                f64::INFINITY
            };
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
    scratch.cast(robot, edges, n_rays);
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
        scratch.cast(robot, edges, n);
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
    let theta = robot.theta.rem_euclid(TAU);
    scratch.nearest.clear();
    scratch.nearest.resize(n, (f64::INFINITY, u32::MAX));
    for (j, h) in humans.iter().enumerate() {
        let (start, span) = disc_interval(o, theta, h);
        // `ray_disc` with what does not depend on the ray computed once (same bits).
        let w = [h.px - o[0], h.py - o[1]];
        let c2 = w[0] * w[0] + w[1] * w[1] - h.radius * h.radius;
        for k in candidates(start, span, n) {
            let t = if c2 <= 0.0 {
                0.0
            } else {
                let u = scratch.dirs[k];
                let b = w[0] * u[0] + w[1] * u[1];
                let disc = b * b - c2;
                if b < 0.0 || disc < 0.0 {
                    continue;
                }
                b - disc.sqrt()
            };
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

/// The angular interval a disc covers from `o`, relative to the heading `theta` (in
/// [0, 2π)): (start, span); all rays from inside it.
fn disc_interval(o: [f64; 2], theta: f64, h: &ObservableState) -> (f64, f64) {
    let (dx, dy) = (h.px - o[0], h.py - o[1]);
    let d2 = dx * dx + dy * dy;
    let r2 = h.radius * h.radius;
    if d2 <= r2 {
        return (0.0, TAU);
    }
    // asin(r/d) = atan2(r, √(d² − r²)).
    let half = approx_atan2(h.radius, (d2 - r2).sqrt());
    (approx_atan2(dy, dx) - theta - half, 2.0 * half)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The candidate filter's margin rests on this bound: a sweep of 2,000,003 directions
    /// (and the axes, diagonals and both zeros) all within ATAN2_ERR of libm's atan2.
    #[test]
    fn approx_atan2_is_within_its_bound() {
        let n = 2_000_003;
        let mut worst = 0f64;
        for i in 0..=n {
            let a = -PI + TAU * i as f64 / n as f64;
            for r in [1e-300, 1e-3, 1.0, 7.5, 1e200] {
                let (y, x) = (r * a.sin(), r * a.cos());
                worst = worst.max((approx_atan2(y, x) - y.atan2(x)).abs());
            }
        }
        for (y, x) in [
            (0.0, 1.0),
            (1.0, 0.0),
            (0.0, -1.0),
            (-1.0, 0.0),
            (1.0, 1.0),
            (-1.0, -1.0),
        ] {
            worst = worst.max((approx_atan2(y, x) - f64::atan2(y, x)).abs());
        }
        assert!(worst < ATAN2_ERR, "worst error {worst}");
        assert_eq!(approx_atan2(0.0, 0.0), 0.0);
    }
}
