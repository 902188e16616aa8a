//! Polygonal obstacles and their ORCA lines (RVO2's `addObstacle`, obstacle neighbours and the
//! obstacle half of `computeNewVelocity`).
//!
//! An obstacle is a polygon of vertices in counter-clockwise order (clockwise makes a bounding
//! "negative" obstacle), or two vertices for a segment. Each vertex starts the edge to the
//! next. Obstacle lines use the agent's own velocity and take full responsibility (no ½), with
//! time horizon τo, and each line point is pushed out by `r/τo` along the line's left normal.
//!
//! Neighbour search: RVO2 queries a BSP tree built by `processObstacles`; herd tests every edge
//! in order. Both insert the same set of edges (the tree only prunes edges that are out of
//! range), sorted by squared distance; they can differ only in the order of edges at exactly
//! equal distance, and where RVO2's tree splits an edge that crosses another edge's supporting
//! line (never the case for a single convex polygon). CrowdNav uses no obstacles.

use crate::lp::{Line, RVO_EPSILON};
use crate::vector::{Vector2, det, left_of};

/// One obstacle vertex, which starts the edge to `next`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Obstacle {
    pub point: Vector2,
    /// Index of the next vertex of the same polygon (cyclic).
    pub next: usize,
    /// Index of the previous vertex of the same polygon (cyclic).
    pub prev: usize,
    /// `normalize(next.point − point)`.
    pub unit_dir: Vector2,
    /// True for a 2-vertex obstacle, else `leftOf(prev, this, next) ≥ 0`.
    pub is_convex: bool,
}

/// Appends a polygon's vertices to `obstacles` (RVO2's `addObstacle`). Fewer than 2 vertices
/// are rejected with `None`; otherwise returns the index of the first vertex.
pub fn add_obstacle(obstacles: &mut Vec<Obstacle>, vertices: &[Vector2]) -> Option<usize> {
    let n = vertices.len();
    if n < 2 {
        return None;
    }
    let first = obstacles.len();
    for i in 0..n {
        let next_i = if i == n - 1 { 0 } else { i + 1 };
        let prev_i = if i == 0 { n - 1 } else { i - 1 };
        let is_convex = if n == 2 {
            true
        } else {
            left_of(vertices[prev_i], vertices[i], vertices[next_i]) >= 0.0
        };
        obstacles.push(Obstacle {
            point: vertices[i],
            next: first + next_i,
            prev: first + prev_i,
            unit_dir: (vertices[next_i] - vertices[i]).normalize(),
            is_convex,
        });
    }
    Some(first)
}

/// `distSqPointLineSegment(a, b, c)`: squared distance from c to the segment a–b.
fn dist_sq_point_segment(a: Vector2, b: Vector2, c: Vector2) -> f32 {
    let r = (c - a).dot(b - a) / (b - a).abs_sq();
    if r < 0.0 {
        (c - a).abs_sq()
    } else if r > 1.0 {
        (c - b).abs_sq()
    } else {
        (c - (a + r * (b - a))).abs_sq()
    }
}

/// The obstacle edges near `position` that the agent sees from outside, sorted ascending by
/// squared distance (`< range_sq`, with `range_sq = (τo·maxSpeed + r)²`), into `out`.
/// Allocates its keys; [`obstacle_neighbors_into`] reuses a buffer.
pub fn obstacle_neighbors(
    position: Vector2,
    range_sq: f32,
    obstacles: &[Obstacle],
    out: &mut Vec<usize>,
) {
    obstacle_neighbors_into(position, range_sq, obstacles, out, &mut Vec::new());
}

/// [`obstacle_neighbors`] with `keys` (each neighbour's squared distance, in `out`'s order)
/// as a reusable buffer, so that it allocates nothing once warm. The same edges in the same
/// order: RVO2's tests and f32 arithmetic, with the one-sidedness test (no division)
/// before the distance to the line (which has one).
pub fn obstacle_neighbors_into(
    position: Vector2,
    range_sq: f32,
    obstacles: &[Obstacle],
    out: &mut Vec<usize>,
    keys: &mut Vec<f32>,
) {
    out.clear();
    keys.clear();
    for i in 0..obstacles.len() {
        consider_edge(position, range_sq, obstacles, i, out, keys);
    }
}

/// One polygon's vertices in an obstacle list (`first..end`, as [`add_obstacle`] appended
/// them) and their bounding box, so that a neighbour search can pass over far polygons.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PolygonBox {
    pub first: usize,
    pub end: usize,
    pub min: Vector2,
    pub max: Vector2,
}

impl PolygonBox {
    /// The box of vertices `first..end` of `obstacles`.
    pub fn of(obstacles: &[Obstacle], first: usize, end: usize) -> PolygonBox {
        let mut b = PolygonBox {
            first,
            end,
            min: obstacles[first].point,
            max: obstacles[first].point,
        };
        for o in &obstacles[first..end] {
            b.min = Vector2::new(b.min.x.min(o.point.x), b.min.y.min(o.point.y));
            b.max = Vector2::new(b.max.x.max(o.point.x), b.max.y.max(o.point.y));
        }
        b
    }

    /// Whether every point of the box is clearly farther than `range_sq` (squared) from
    /// `p`: by a relative margin of 10⁻⁴ and 10⁻⁶ m², far above f32's rounding of the
    /// distances [`consider_edge`] computes, so a polygon passed over has no edge RVO2's
    /// test would keep.
    fn beyond(&self, p: Vector2, range_sq: f32) -> bool {
        let dx = (self.min.x - p.x).max(p.x - self.max.x).max(0.0);
        let dy = (self.min.y - p.y).max(p.y - self.max.y).max(0.0);
        dx * dx + dy * dy > range_sq * 1.0001 + 1e-6
    }
}

/// [`obstacle_neighbors_into`] over the polygons of `boxes` (which cover `obstacles` in
/// order), passing over those whose box is beyond the range: the same edges in the same
/// order, fewer tests where most polygons are far (HEIGHT's boxes).
pub fn obstacle_neighbors_boxed(
    position: Vector2,
    range_sq: f32,
    obstacles: &[Obstacle],
    boxes: &[PolygonBox],
    out: &mut Vec<usize>,
    keys: &mut Vec<f32>,
) {
    out.clear();
    keys.clear();
    for b in boxes.iter().filter(|b| !b.beyond(position, range_sq)) {
        for i in b.first..b.end {
            consider_edge(position, range_sq, obstacles, i, out, keys);
        }
    }
}

/// RVO2's test of edge `i` (from vertex i to its next): seen from outside and within
/// `range_sq`, it is inserted into `out` by distance. The one-sidedness test (no division)
/// comes before the distance to the line (which has one).
#[inline(always)]
fn consider_edge(
    position: Vector2,
    range_sq: f32,
    obstacles: &[Obstacle],
    i: usize,
    out: &mut Vec<usize>,
    keys: &mut Vec<f32>,
) {
    let o1 = &obstacles[i];
    let o2 = &obstacles[o1.next];
    let agent_left_of_line = left_of(o1.point, o2.point, position);
    if agent_left_of_line < 0.0 {
        let dist_sq_line = agent_left_of_line * agent_left_of_line / (o2.point - o1.point).abs_sq();
        if dist_sq_line < range_sq {
            let dist_sq = dist_sq_point_segment(o1.point, o2.point, position);
            if dist_sq < range_sq {
                insert_sorted(out, keys, i, dist_sq);
            }
        }
    }
}

/// Inserts edge `i` at squared distance `dist_sq` after every key ≤ it (RVO2's insertion).
fn insert_sorted(out: &mut Vec<usize>, keys: &mut Vec<f32>, i: usize, dist_sq: f32) {
    out.push(i);
    keys.push(dist_sq);
    let mut k = out.len() - 1;
    while k != 0 && dist_sq < keys[k - 1] {
        out[k] = out[k - 1];
        keys[k] = keys[k - 1];
        k -= 1;
    }
    out[k] = i;
    keys[k] = dist_sq;
}

#[inline]
fn leg_left(rel: Vector2, leg: f32, r: f32, dist_sq: f32) -> Vector2 {
    Vector2::new(rel.x * leg - rel.y * r, rel.x * r + rel.y * leg) / dist_sq
}

#[inline]
fn leg_right(rel: Vector2, leg: f32, r: f32, dist_sq: f32) -> Vector2 {
    Vector2::new(rel.x * leg + rel.y * r, -rel.x * r + rel.y * leg) / dist_sq
}

/// Appends the ORCA lines of the given obstacle neighbours (in order) to `lines`.
pub fn obstacle_lines(
    position: Vector2,
    velocity: Vector2,
    radius: f32,
    time_horizon_obst: f32,
    obstacles: &[Obstacle],
    neighbors: &[usize],
    lines: &mut Vec<Line>,
) {
    let inv_tau_o = 1.0 / time_horizon_obst;
    for &n in neighbors {
        let mut i1 = n;
        let mut i2 = obstacles[n].next;
        let relative_position1 = obstacles[i1].point - position;
        let relative_position2 = obstacles[i2].point - position;

        // Skip an edge whose cut-off points are both already on the permitted side of a line.
        let already_covered = lines.iter().any(|l| {
            det(inv_tau_o * relative_position1 - l.point, l.direction) - inv_tau_o * radius
                >= -RVO_EPSILON
                && det(inv_tau_o * relative_position2 - l.point, l.direction) - inv_tau_o * radius
                    >= -RVO_EPSILON
        });
        if already_covered {
            continue;
        }

        let dist_sq1 = relative_position1.abs_sq();
        let dist_sq2 = relative_position2.abs_sq();
        let radius_sq = radius * radius;
        let obstacle_vector = obstacles[i2].point - obstacles[i1].point;
        let s = (-relative_position1).dot(obstacle_vector) / obstacle_vector.abs_sq();
        let dist_sq_line = (-relative_position1 - s * obstacle_vector).abs_sq();

        if s < 0.0 && dist_sq1 <= radius_sq {
            // Collision with the left vertex; ignore if non-convex.
            if obstacles[i1].is_convex {
                lines.push(Line {
                    point: Vector2::ZERO,
                    direction: Vector2::new(-relative_position1.y, relative_position1.x)
                        .normalize(),
                });
            }
            continue;
        } else if s > 1.0 && dist_sq2 <= radius_sq {
            // Collision with the right vertex; ignore if non-convex or if it will be taken
            // care of by the neighbouring obstacle.
            if obstacles[i2].is_convex && det(relative_position2, obstacles[i2].unit_dir) >= 0.0 {
                lines.push(Line {
                    point: Vector2::ZERO,
                    direction: Vector2::new(-relative_position2.y, relative_position2.x)
                        .normalize(),
                });
            }
            continue;
        } else if (0.0..=1.0).contains(&s) && dist_sq_line <= radius_sq {
            // Collision with the segment (`0 ≤ s ≤ 1`: the 2020 fix that avoids sqrt(<0)).
            lines.push(Line {
                point: Vector2::ZERO,
                direction: -obstacles[i1].unit_dir,
            });
            continue;
        }

        // No collision: compute the legs. Oblique views use a single vertex for both legs.
        let mut left_leg;
        let mut right_leg;
        if s < 0.0 && dist_sq_line <= radius_sq {
            if !obstacles[i1].is_convex {
                continue;
            }
            i2 = i1;
            let leg1 = (dist_sq1 - radius_sq).sqrt();
            left_leg = leg_left(relative_position1, leg1, radius, dist_sq1);
            right_leg = leg_right(relative_position1, leg1, radius, dist_sq1);
        } else if s > 1.0 && dist_sq_line <= radius_sq {
            if !obstacles[i2].is_convex {
                continue;
            }
            i1 = i2;
            let leg2 = (dist_sq2 - radius_sq).sqrt();
            left_leg = leg_left(relative_position2, leg2, radius, dist_sq2);
            right_leg = leg_right(relative_position2, leg2, radius, dist_sq2);
        } else {
            left_leg = if obstacles[i1].is_convex {
                let leg1 = (dist_sq1 - radius_sq).sqrt();
                leg_left(relative_position1, leg1, radius, dist_sq1)
            } else {
                -obstacles[i1].unit_dir
            };
            right_leg = if obstacles[i2].is_convex {
                let leg2 = (dist_sq2 - radius_sq).sqrt();
                leg_right(relative_position2, leg2, radius, dist_sq2)
            } else {
                obstacles[i1].unit_dir
            };
        }

        // Legs that point into the neighbouring edge are replaced by that edge ("foreign").
        let o1 = obstacles[i1];
        let o2 = obstacles[i2];
        let left_neighbor = obstacles[o1.prev];
        let mut is_left_leg_foreign = false;
        let mut is_right_leg_foreign = false;
        if o1.is_convex && det(left_leg, -left_neighbor.unit_dir) >= 0.0 {
            left_leg = -left_neighbor.unit_dir;
            is_left_leg_foreign = true;
        }
        if o2.is_convex && det(right_leg, o2.unit_dir) <= 0.0 {
            right_leg = o2.unit_dir;
            is_right_leg_foreign = true;
        }

        // Cut-off centres and the projection of the current velocity on them.
        let left_cutoff = inv_tau_o * (o1.point - position);
        let right_cutoff = inv_tau_o * (o2.point - position);
        let cutoff_vec = right_cutoff - left_cutoff;
        let same = i1 == i2;
        let t = if same {
            0.5
        } else {
            (velocity - left_cutoff).dot(cutoff_vec) / cutoff_vec.abs_sq()
        };
        let t_left = (velocity - left_cutoff).dot(left_leg);
        let t_right = (velocity - right_cutoff).dot(right_leg);

        if (t < 0.0 && t_left < 0.0) || (same && t_left < 0.0 && t_right < 0.0) {
            // Project on the left cut-off circle.
            let unit_w = (velocity - left_cutoff).normalize();
            lines.push(Line {
                direction: Vector2::new(unit_w.y, -unit_w.x),
                point: left_cutoff + radius * inv_tau_o * unit_w,
            });
            continue;
        } else if t > 1.0 && t_right < 0.0 {
            // Project on the right cut-off circle.
            let unit_w = (velocity - right_cutoff).normalize();
            lines.push(Line {
                direction: Vector2::new(unit_w.y, -unit_w.x),
                point: right_cutoff + radius * inv_tau_o * unit_w,
            });
            continue;
        }

        // Project on the left leg, the right leg or the cut-off line, whichever is closest.
        let dist_sq_cutoff = if !(0.0..=1.0).contains(&t) || same {
            f32::INFINITY
        } else {
            (velocity - (left_cutoff + t * cutoff_vec)).abs_sq()
        };
        let dist_sq_left = if t_left < 0.0 {
            f32::INFINITY
        } else {
            (velocity - (left_cutoff + t_left * left_leg)).abs_sq()
        };
        let dist_sq_right = if t_right < 0.0 {
            f32::INFINITY
        } else {
            (velocity - (right_cutoff + t_right * right_leg)).abs_sq()
        };
        let pushed = |origin: Vector2, direction: Vector2| Line {
            direction,
            point: origin + radius * inv_tau_o * Vector2::new(-direction.y, direction.x),
        };
        if dist_sq_cutoff <= dist_sq_left && dist_sq_cutoff <= dist_sq_right {
            lines.push(pushed(left_cutoff, -o1.unit_dir));
        } else if dist_sq_left <= dist_sq_right {
            if !is_left_leg_foreign {
                lines.push(pushed(left_cutoff, left_leg));
            }
        } else if !is_right_leg_foreign {
            lines.push(pushed(right_cutoff, -right_leg));
        }
    }
}
