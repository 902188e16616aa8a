//! Static obstacles for sensing: validated segments and polygons (RVO2's semantics, as
//! `herd_orca::obstacle`), flattened into [`Edges`] for ray casting, and the two exact ray
//! tests (segment, disc) every sensor is built on.
//!
//! A polygon's vertices are listed in order; counter-clockwise makes a solid obstacle,
//! clockwise bounds an area (a room's walls), as in RVO2's `addObstacle`. Two vertices make
//! a segment. Rays see an edge from either side, so the winding only matters to the humans'
//! ORCA; it is recorded ([`Winding`]) and stated in every polygon's error message.

use crate::error::SimError;

/// How a polygon's vertices run (RVO2: counter-clockwise = solid, clockwise = bounds an area).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Winding {
    /// A solid obstacle (positive signed area).
    CounterClockwise,
    /// The boundary of an area the agents stay inside (negative signed area).
    Clockwise,
    /// Two vertices: an open segment, seen from both sides.
    Segment,
}

/// One validated static obstacle: a segment or a simple polygon, world frame (m).
#[derive(Clone, Debug, PartialEq)]
pub struct Obstacle {
    vertices: Vec<[f64; 2]>,
    winding: Winding,
}

const POLYGON_RULE: &str = "a simple polygon (at least 3 finite vertices, no zero-length \
edge, no two edges crossing or touching except neighbours at their shared vertex), listed \
counter-clockwise for a solid obstacle or clockwise for walls bounding an area; 2 vertices \
make a segment";

impl Obstacle {
    /// An obstacle from a scene's vertex list (RVO2's `addObstacle`): 2 vertices make a
    /// segment, 3 or more a polygon. `field` is the config path named in errors
    /// (e.g. `env.obstacles[2]`; vertex k is `env.obstacles[2][k]`).
    pub fn from_vertices(field: &str, vertices: &[[f64; 2]]) -> Result<Obstacle, SimError> {
        if vertices.len() == 2 {
            Obstacle::segment(field, vertices[0], vertices[1])
        } else {
            Obstacle::polygon(field, vertices)
        }
    }

    /// The segment a–b (both finite, a ≠ b).
    pub fn segment(field: &str, a: [f64; 2], b: [f64; 2]) -> Result<Obstacle, SimError> {
        let vertices = vec![a, b];
        check_finite(field, &vertices)?;
        if a == b {
            return Err(SimError::invalid(
                field,
                format!("{a:?}–{b:?} (zero length)"),
                "a segment of two distinct points",
            ));
        }
        Ok(Obstacle {
            vertices,
            winding: Winding::Segment,
        })
    }

    /// A simple polygon of at least 3 vertices in either winding (see [`Winding`]); refused
    /// when a coordinate is NaN or infinite, an edge has zero length, the area is zero
    /// (collinear vertices) or two edges cross, touch or overlap.
    pub fn polygon(field: &str, vertices: &[[f64; 2]]) -> Result<Obstacle, SimError> {
        if vertices.len() < 3 {
            return Err(SimError::invalid(
                field,
                match vertices.len() {
                    1 => "1 vertex".to_string(),
                    n => format!("{n} vertices"),
                },
                POLYGON_RULE,
            ));
        }
        check_finite(field, vertices)?;
        let n = vertices.len();
        for i in 0..n {
            if vertices[i] == vertices[(i + 1) % n] {
                return Err(SimError::invalid(
                    &format!("{field}[{}]", (i + 1) % n),
                    format!(
                        "{:?} (the same point as vertex {i}: a zero-length edge)",
                        vertices[i]
                    ),
                    POLYGON_RULE,
                ));
            }
        }
        let v0 = vertices[0];
        if vertices[1..]
            .iter()
            .all(|&v| cross(sub(vertices[1], v0), sub(v, v0)) == 0.0)
        {
            return Err(SimError::invalid(
                field,
                "a polygon of zero area (its vertices are collinear)",
                POLYGON_RULE,
            ));
        }
        check_simple(field, vertices)?;
        let area = signed_area(vertices);
        // A simple polygon has a non-zero area; the signed area gives its winding.
        let winding = if area > 0.0 {
            Winding::CounterClockwise
        } else {
            Winding::Clockwise
        };
        Ok(Obstacle {
            vertices: vertices.to_vec(),
            winding,
        })
    }

    /// The axis-aligned box `[min, max]`, counter-clockwise from the lower-left corner
    /// (HEIGHT's boxes); `min < max` on both axes.
    pub fn aabb(field: &str, min: [f64; 2], max: [f64; 2]) -> Result<Obstacle, SimError> {
        if !(min[0] < max[0] && min[1] < max[1]) {
            return Err(SimError::invalid(
                field,
                format!("box {min:?}–{max:?}"),
                "a box whose lower-left corner is below and left of its upper-right corner",
            ));
        }
        Obstacle::polygon(field, &[min, [max[0], min[1]], max, [min[0], max[1]]])
    }

    /// Whether it bounds an area (a clockwise polygon: a room's walls) rather than being a
    /// solid obstacle or a segment; the robot hitting one is a wall collision.
    pub fn is_wall(&self) -> bool {
        self.winding == Winding::Clockwise
    }

    /// The vertices, in the order given.
    pub fn vertices(&self) -> &[[f64; 2]] {
        &self.vertices
    }

    /// The winding (or [`Winding::Segment`]).
    pub fn winding(&self) -> Winding {
        self.winding
    }

    /// The edges as (start, end): a segment has one, a polygon of n vertices n (closing).
    pub fn edges(&self) -> impl Iterator<Item = ([f64; 2], [f64; 2])> + '_ {
        let n = self.vertices.len();
        let count = if self.winding == Winding::Segment {
            1
        } else {
            n
        };
        (0..count).map(move |i| (self.vertices[i], self.vertices[(i + 1) % n]))
    }
}

fn check_finite(field: &str, vertices: &[[f64; 2]]) -> Result<(), SimError> {
    for (k, v) in vertices.iter().enumerate() {
        if !(v[0].is_finite() && v[1].is_finite()) {
            return Err(SimError::invalid(
                &format!("{field}[{k}]"),
                format!("{v:?}"),
                "finite coordinates (m)",
            ));
        }
    }
    Ok(())
}

/// The shoelace signed area (positive for counter-clockwise).
fn signed_area(v: &[[f64; 2]]) -> f64 {
    let n = v.len();
    let twice: f64 = (0..n).map(|i| cross(v[i], v[(i + 1) % n])).sum();
    twice / 2.0
}

/// No two edges meet except neighbours at their shared vertex (O(n²), at config time).
fn check_simple(field: &str, v: &[[f64; 2]]) -> Result<(), SimError> {
    let n = v.len();
    let edge = |i: usize| (v[i], v[(i + 1) % n]);
    for i in 0..n {
        let (a, b) = edge(i);
        let (_, c) = edge((i + 1) % n);
        let (e1, e2) = (sub(b, a), sub(c, b));
        if cross(e1, e2) == 0.0 && dot(e1, e2) < 0.0 {
            return Err(self_intersection(field, i, (i + 1) % n));
        }
        for j in i + 2..n {
            if i == 0 && j == n - 1 {
                continue;
            }
            let (p, q) = edge(j);
            if segments_meet(a, b, p, q) {
                return Err(self_intersection(field, i, j));
            }
        }
    }
    Ok(())
}

fn self_intersection(field: &str, i: usize, j: usize) -> SimError {
    SimError::invalid(
        field,
        format!("a self-intersecting polygon (edge {i} meets edge {j})"),
        POLYGON_RULE,
    )
}

/// Whether the closed segments a–b and p–q share a point.
fn segments_meet(a: [f64; 2], b: [f64; 2], p: [f64; 2], q: [f64; 2]) -> bool {
    let d1 = cross(sub(b, a), sub(p, a));
    let d2 = cross(sub(b, a), sub(q, a));
    let d3 = cross(sub(q, p), sub(a, p));
    let d4 = cross(sub(q, p), sub(b, p));
    if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
        && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
    {
        return true;
    }
    (d1 == 0.0 && on_segment(a, b, p))
        || (d2 == 0.0 && on_segment(a, b, q))
        || (d3 == 0.0 && on_segment(p, q, a))
        || (d4 == 0.0 && on_segment(p, q, b))
}

/// For c collinear with a–b: whether c lies within the segment's bounding box.
fn on_segment(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> bool {
    c[0] >= a[0].min(b[0])
        && c[0] <= a[0].max(b[0])
        && c[1] >= a[1].min(b[1])
        && c[1] <= a[1].max(b[1])
}

#[inline]
pub(crate) fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

#[inline]
pub(crate) fn cross(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

#[inline]
pub(crate) fn dot(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

/// Every edge of a set of obstacles, flattened for ray casting: `[ax, ay, bx − ax, by − ay]`.
///
/// Edges are one-sided as in RVO2 (`obstacle_neighbors` takes an edge only when the agent is
/// right of it): a polygon's edge a → b is seen only from its right, the free side for
/// either winding, or from its line; a segment is seen from both sides. From free space
/// this changes no distance (a ray's first hit enters the solid through an edge seen from
/// its free side); from inside a solid polygon (a robot in collision) its edges are not seen.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Edges {
    edges: Vec<[f64; 4]>,
    /// Per edge: seen from its right only (a polygon's) or from both sides (a segment).
    one_sided: Vec<bool>,
}

impl Edges {
    /// The edges of `obstacles`, in order (obstacle by obstacle, edge by edge).
    pub fn new(obstacles: &[Obstacle]) -> Edges {
        let mut out = Edges::default();
        for o in obstacles {
            for (a, b) in o.edges() {
                out.edges.push([a[0], a[1], b[0] - a[0], b[1] - a[1]]);
                out.one_sided.push(o.winding != Winding::Segment);
            }
        }
        out
    }

    /// How many edges.
    pub fn len(&self) -> usize {
        self.edges.len()
    }

    /// No edges (an open world).
    pub fn is_empty(&self) -> bool {
        self.edges.is_empty()
    }

    /// The edges `o` can see: all but the one-sided edges with `o` strictly left of them.
    pub(crate) fn facing(&self, o: [f64; 2]) -> impl Iterator<Item = &[f64; 4]> {
        self.edges
            .iter()
            .zip(&self.one_sided)
            .filter(move |(e, one)| {
                !**one || cross([e[2], e[3]], [o[0] - e[0], o[1] - e[1]]) <= 0.0
            })
            .map(|(e, _)| e)
    }
}

/// Distance along the ray `o + t·u` (u a unit vector, t ≥ 0) to the segment
/// `[ax, ay, ex, ey]` (from a to a + e, endpoints included), or ∞ when it misses. A ray
/// along the segment's own line meets it at its nearer point (0 from inside it); a parallel
/// ray off the line misses.
#[inline]
pub fn ray_segment(o: [f64; 2], u: [f64; 2], seg: &[f64; 4]) -> f64 {
    let w = [seg[0] - o[0], seg[1] - o[1]];
    let e = [seg[2], seg[3]];
    let denom = cross(u, e);
    if denom == 0.0 {
        return collinear_hit(w, u, e);
    }
    // t = tn/denom ≥ 0 and s = sn/denom ∈ [0, 1], tested on the numerators (exact signs).
    let (tn, sn) = (cross(w, e), cross(w, u));
    let hit = if denom > 0.0 {
        tn >= 0.0 && sn >= 0.0 && sn <= denom
    } else {
        tn <= 0.0 && sn <= 0.0 && sn >= denom
    };
    if hit { tn / denom } else { f64::INFINITY }
}

/// The parallel case of [`ray_segment`]: on the ray's line, the nearest point ahead.
pub(crate) fn collinear_hit(w: [f64; 2], u: [f64; 2], e: [f64; 2]) -> f64 {
    if cross(w, u) != 0.0 {
        return f64::INFINITY;
    }
    let t0 = dot(w, u);
    let t1 = t0 + dot(e, u);
    let (lo, hi) = if t0 <= t1 { (t0, t1) } else { (t1, t0) };
    if hi < 0.0 { f64::INFINITY } else { lo.max(0.0) }
}

/// Distance along the ray `o + t·u` (u a unit vector, t ≥ 0) to the first point of the disc
/// of centre `c` and radius `r` (0 when o is inside or on it), or ∞ when it misses.
#[inline]
pub fn ray_disc(o: [f64; 2], u: [f64; 2], c: [f64; 2], r: f64) -> f64 {
    let w = sub(c, o);
    let c2 = dot(w, w) - r * r;
    if c2 <= 0.0 {
        return 0.0;
    }
    let b = dot(w, u);
    let disc = b * b - c2;
    if b < 0.0 || disc < 0.0 {
        return f64::INFINITY;
    }
    b - disc.sqrt()
}
