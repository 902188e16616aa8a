//! The linear programs of ORCA: RVO2's `linearProgram1`–`3`.
//!
//! Each ORCA [`Line`] permits the half-plane on its left: a velocity `x` satisfies it iff
//! `det(direction, point − x) ≤ 0`. [`linear_program2`] finds the velocity closest to the
//! preferred one inside the speed disk `‖x‖ ≤ R` that satisfies every line, adding the lines
//! one at a time (each violated line triggers the 1-D program [`linear_program1`] on it).
//! When that is infeasible, [`linear_program3`] minimises the largest violation of the agent
//! lines while keeping the first `num_obstacle_lines` (obstacles) hard.

use crate::vector::{Vector2, det};

/// RVO2's absolute tolerance `RVO_EPSILON` for "parallel" tests.
pub const RVO_EPSILON: f32 = 0.00001;

/// A directed line; its permitted half-plane is on the left of `direction`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Line {
    /// A point on the line (m/s, velocity space).
    pub point: Vector2,
    /// Unit direction of the line.
    pub direction: Vector2,
}

/// The 1-D program on line `k`, clipped by lines `0..k` and the disk of radius `radius`.
/// Writes `result` only when feasible; returns whether it was.
pub fn linear_program1(
    lines: &[Line],
    k: usize,
    radius: f32,
    opt: Vector2,
    direction_opt: bool,
    result: &mut Vector2,
) -> bool {
    let line = lines[k];
    let dot_product = line.point.dot(line.direction);
    let discriminant = dot_product * dot_product + radius * radius - line.point.abs_sq();
    if discriminant < 0.0 {
        // The line misses the speed disk.
        return false;
    }
    let sqrt_disc = discriminant.sqrt();
    let mut t_left = -dot_product - sqrt_disc;
    let mut t_right = -dot_product + sqrt_disc;
    for other in &lines[..k] {
        let denominator = det(line.direction, other.direction);
        let numerator = det(other.direction, line.point - other.point);
        if denominator.abs() <= RVO_EPSILON {
            // (Almost) parallel: either line k is entirely outside `other`, or it is unaffected.
            if numerator < 0.0 {
                return false;
            }
            continue;
        }
        let t = numerator / denominator;
        if denominator >= 0.0 {
            t_right = cpp_min(t_right, t);
        } else {
            t_left = cpp_max(t_left, t);
        }
        if t_left > t_right {
            return false;
        }
    }
    if direction_opt {
        // `== 0` takes tLeft, as RVO2 does.
        *result = if opt.dot(line.direction) > 0.0 {
            line.point + t_right * line.direction
        } else {
            line.point + t_left * line.direction
        };
    } else {
        let t = line.direction.dot(opt - line.point);
        *result = if t < t_left {
            line.point + t_left * line.direction
        } else if t > t_right {
            line.point + t_right * line.direction
        } else {
            line.point + t * line.direction
        };
    }
    true
}

/// The incremental 2-D program. Returns the index of the first line that could not be
/// satisfied (or `lines.len()` on success) and leaves the best velocity found in `result`.
pub fn linear_program2(
    lines: &[Line],
    radius: f32,
    opt: Vector2,
    direction_opt: bool,
    result: &mut Vector2,
) -> usize {
    *result = if direction_opt {
        // `opt` is a unit direction here: go as far as the disk allows.
        opt * radius
    } else if opt.abs_sq() > radius * radius {
        opt.normalize() * radius
    } else {
        opt
    };
    for i in 0..lines.len() {
        if det(lines[i].direction, lines[i].point - *result) > 0.0 {
            let saved = *result;
            if !linear_program1(lines, i, radius, opt, direction_opt, result) {
                *result = saved;
                return i;
            }
        }
    }
    lines.len()
}

/// The infeasible case: from line `begin` on, minimise the maximum violation of the agent
/// lines, keeping lines `0..num_obstacle_lines` hard. `proj` is scratch space (reused to avoid
/// allocating on every call).
pub fn linear_program3(
    lines: &[Line],
    num_obstacle_lines: usize,
    begin: usize,
    radius: f32,
    result: &mut Vector2,
    proj: &mut Vec<Line>,
) {
    let mut distance = 0.0f32;
    for i in begin..lines.len() {
        let li = lines[i];
        if det(li.direction, li.point - *result) > distance {
            // The result does not satisfy line i by more than the current worst violation.
            proj.clear();
            proj.extend_from_slice(&lines[..num_obstacle_lines]);
            // RVO2's `for (j = numObstLines; j < i; ++j)`: no agent line before an
            // obstacle line (i < numObstLines when LP2 failed on an obstacle line).
            for lj in &lines[num_obstacle_lines.min(i)..i] {
                let determinant = det(li.direction, lj.direction);
                let point = if determinant.abs() <= RVO_EPSILON {
                    if li.direction.dot(lj.direction) > 0.0 {
                        // Same direction: line j adds nothing to the projected program.
                        continue;
                    }
                    0.5 * (li.point + lj.point)
                } else {
                    li.point + (det(lj.direction, li.point - lj.point) / determinant) * li.direction
                };
                let direction = (lj.direction - li.direction).normalize();
                proj.push(Line { point, direction });
            }
            let saved = *result;
            let opt = Vector2::new(-li.direction.y, li.direction.x);
            if linear_program2(proj, radius, opt, true, result) < proj.len() {
                // "Should not happen" in exact arithmetic: RVO2 keeps the previous result.
                *result = saved;
            }
            distance = det(li.direction, li.point - *result);
        }
    }
}

/// `std::min(a, b)`: `b < a ? b : a`.
#[inline]
fn cpp_min(a: f32, b: f32) -> f32 {
    if b < a { b } else { a }
}

/// `std::max(a, b)`: `a < b ? b : a`.
#[inline]
fn cpp_max(a: f32, b: f32) -> f32 {
    if a < b { b } else { a }
}
