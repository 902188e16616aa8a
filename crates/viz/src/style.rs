//! Colours, the embedded font and small geometry helpers shared by the figures.

use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::style::{FontStyle, IntoFont, RGBColor, TextStyle};

/// DejaVu Sans, embedded so that every machine renders the same text (see
/// `assets/LICENSE-DejaVu.txt`).
static DEJAVU_SANS: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// Registers the embedded font as plotters' "sans-serif" (once per process).
pub(crate) fn ensure_fonts() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The font is a valid TrueType file (checked by the tests); a failure would only
        // leave text undrawn, never corrupt a figure.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, DEJAVU_SANS);
    });
}

/// The font family every figure uses.
pub(crate) const FONT: &str = "sans-serif";

/// A text style of the embedded font at `size` pixels.
pub(crate) fn tstyle(size: impl Into<f64>) -> TextStyle<'static> {
    TextStyle::from((FONT, size.into()).into_font())
}

/// Ten well-separated colours (matplotlib's "tab10"), for runs.
pub(crate) const RUN_COLOURS: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// Colours for humans: distinct from each other and from the robot's black and gold.
pub(crate) const HUMAN_COLOURS: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(23, 190, 207),
    RGBColor(227, 119, 194),
    RGBColor(140, 86, 75),
    RGBColor(255, 127, 14),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
];

/// The robot's fill (gold); its outline and path are black.
pub(crate) const ROBOT_FILL: RGBColor = RGBColor(255, 196, 0);
pub(crate) const ROBOT_EDGE: RGBColor = RGBColor(0, 0, 0);
/// The robot goal's star.
pub(crate) const GOAL_COLOUR: RGBColor = RGBColor(220, 20, 60);
pub(crate) const GRID_LIGHT: RGBColor = RGBColor(238, 238, 238);
pub(crate) const GRID_BOLD: RGBColor = RGBColor(205, 205, 205);
/// A solid obstacle's fill (neutral grey) and the outline of obstacles, walls and segments.
pub(crate) const OBSTACLE_FILL: RGBColor = RGBColor(172, 172, 172);
pub(crate) const OBSTACLE_EDGE: RGBColor = RGBColor(64, 64, 64);
/// The robot's field of view: a light gold wedge with a darker edge.
pub(crate) const FOV_FILL: RGBColor = RGBColor(255, 240, 190);
pub(crate) const FOV_EDGE: RGBColor = RGBColor(230, 190, 80);
/// Lidar rays.
pub(crate) const LIDAR_RAY: RGBColor = RGBColor(0, 190, 140);

pub(crate) fn run_colour(i: usize) -> RGBColor {
    RUN_COLOURS[i % RUN_COLOURS.len()]
}

pub(crate) fn human_colour(i: usize) -> RGBColor {
    HUMAN_COLOURS[i % HUMAN_COLOURS.len()]
}

/// `colour` mixed with white: `amount` 0 gives white, 1 the colour.
pub(crate) fn tint(colour: RGBColor, amount: f64) -> RGBColor {
    let a = amount.clamp(0.0, 1.0);
    let mix = |c: u8| (255.0 - (255.0 - c as f64) * a).round() as u8;
    RGBColor(mix(colour.0), mix(colour.1), mix(colour.2))
}

/// `<stem>.<ext>`, keeping any dots already in the stem's file name.
pub(crate) fn with_ext(stem: &Path, ext: &str) -> PathBuf {
    let mut s = stem.as_os_str().to_os_string();
    s.push(".");
    s.push(ext);
    PathBuf::from(s)
}

/// Creates the parent folder of `path` if it has one.
pub(crate) fn ensure_parent(path: &Path) -> Result<(), crate::VizError> {
    if let Some(parent) = path.parent()
        && !parent.as_os_str().is_empty()
    {
        std::fs::create_dir_all(parent).map_err(crate::VizError::io(parent))?;
    }
    Ok(())
}

/// An axis-aligned box of the world (m).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct View {
    pub x0: f64,
    pub x1: f64,
    pub y0: f64,
    pub y1: f64,
}

impl View {
    pub fn contains(&self, p: (f64, f64)) -> bool {
        p.0 >= self.x0 && p.0 <= self.x1 && p.1 >= self.y0 && p.1 <= self.y1
    }

    pub fn clamp(&self, p: (f64, f64)) -> (f64, f64) {
        (p.0.clamp(self.x0, self.x1), p.1.clamp(self.y0, self.y1))
    }

    /// Grows the shorter side (about the centre) so that the view has the aspect ratio
    /// `width_px / height_px`: one metre is then as long on both axes.
    pub fn fit_aspect(self, width_px: f64, height_px: f64) -> View {
        let (w, h) = (self.x1 - self.x0, self.y1 - self.y0);
        let target = width_px.max(1.0) / height_px.max(1.0);
        let (cx, cy) = ((self.x0 + self.x1) / 2.0, (self.y0 + self.y1) / 2.0);
        if w / h < target {
            let half = h * target / 2.0;
            View {
                x0: cx - half,
                x1: cx + half,
                ..self
            }
        } else {
            let half = w / target / 2.0;
            View {
                y0: cy - half,
                y1: cy + half,
                ..self
            }
        }
    }

    /// The segment a–b clipped to the view (Liang–Barsky), or None when it lies outside.
    pub fn clip_segment(&self, a: (f64, f64), b: (f64, f64)) -> Option<((f64, f64), (f64, f64))> {
        if !(a.0.is_finite() && a.1.is_finite() && b.0.is_finite() && b.1.is_finite()) {
            return None;
        }
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let mut t0 = 0.0f64;
        let mut t1 = 1.0f64;
        for (p, q) in [
            (-dx, a.0 - self.x0),
            (dx, self.x1 - a.0),
            (-dy, a.1 - self.y0),
            (dy, self.y1 - a.1),
        ] {
            if p == 0.0 {
                if q < 0.0 {
                    return None;
                }
            } else {
                let r = q / p;
                if p < 0.0 {
                    t0 = t0.max(r);
                } else {
                    t1 = t1.min(r);
                }
                if t0 > t1 {
                    return None;
                }
            }
        }
        // Clamped: with huge coordinates the ends can miss the box by rounding.
        Some((
            self.clamp((a.0 + t0 * dx, a.1 + t0 * dy)),
            self.clamp((a.0 + t1 * dx, a.1 + t1 * dy)),
        ))
    }

    /// A polyline clipped to the view: the visible pieces, each of at least two points.
    pub fn clip_path(&self, points: &[(f64, f64)]) -> Vec<Vec<(f64, f64)>> {
        let mut pieces: Vec<Vec<(f64, f64)>> = Vec::new();
        let mut current: Vec<(f64, f64)> = Vec::new();
        for w in points.windows(2) {
            match self.clip_segment(w[0], w[1]) {
                Some((a, b)) => {
                    if current.last() != Some(&a) {
                        if current.len() >= 2 {
                            pieces.push(std::mem::take(&mut current));
                        }
                        current.clear();
                        current.push(a);
                    }
                    current.push(b);
                }
                None => {
                    if current.len() >= 2 {
                        pieces.push(std::mem::take(&mut current));
                    }
                    current.clear();
                }
            }
        }
        if current.len() >= 2 {
            pieces.push(current);
        }
        pieces
    }

    /// A polygon clipped to the view (Sutherland–Hodgman): the vertices of its part inside,
    /// empty when none is. Exact for convex polygons; a concave one may gain edges along the
    /// border, which is what filling it needs.
    pub fn clip_polygon(&self, points: &[(f64, f64)]) -> Vec<(f64, f64)> {
        if points.iter().any(|p| !(p.0.is_finite() && p.1.is_finite())) {
            return Vec::new();
        }
        let mut poly = points.to_vec();
        // (axis, bound, keep the side above the bound)
        for (axis, bound, above) in [
            (0, self.x0, true),
            (0, self.x1, false),
            (1, self.y0, true),
            (1, self.y1, false),
        ] {
            let coord = |p: (f64, f64)| if axis == 0 { p.0 } else { p.1 };
            let inside = |p: (f64, f64)| (coord(p) >= bound) == above || coord(p) == bound;
            let mut out = Vec::with_capacity(poly.len() + 4);
            for (i, &b) in poly.iter().enumerate() {
                let a = poly[(i + poly.len() - 1) % poly.len()];
                if inside(b) != inside(a) {
                    let t = (bound - coord(a)) / (coord(b) - coord(a));
                    out.push((a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1)));
                }
                if inside(b) {
                    out.push(b);
                }
            }
            poly = out;
            if poly.is_empty() {
                break;
            }
        }
        poly.into_iter().map(|p| self.clamp(p)).collect()
    }

    /// A circle as a closed polygon, clipped (by clamping its vertices) to the view; None when
    /// it does not reach into the view.
    pub fn circle(&self, c: (f64, f64), r: f64) -> Option<Vec<(f64, f64)>> {
        let r = r.abs().min((self.x1 - self.x0).max(self.y1 - self.y0));
        if !(c.0.is_finite() && c.1.is_finite() && r.is_finite())
            || c.0 + r < self.x0
            || c.0 - r > self.x1
            || c.1 + r < self.y0
            || c.1 - r > self.y1
        {
            return None;
        }
        const N: usize = 48;
        Some(
            (0..=N)
                .map(|i| {
                    let a = i as f64 / N as f64 * std::f64::consts::TAU;
                    self.clamp((c.0 + r * a.cos(), c.1 + r * a.sin()))
                })
                .collect(),
        )
    }
}

/// The chart type of the x–y figures (metres on both axes).
pub(crate) type XyChart<'a, DB> = plotters::chart::ChartContext<
    'a,
    DB,
    plotters::coord::cartesian::Cartesian2d<
        plotters::coord::types::RangedCoordf64,
        plotters::coord::types::RangedCoordf64,
    >,
>;

/// Draws a disc of radius `r` (m) about `c`: filled with `fill`, outlined with `edge`.
/// `scale` is pixels per metre. A disc wholly inside the view is a true circle; one that
/// crosses the border is a polygon clipped to the view; one outside is not drawn.
pub(crate) fn draw_disc<DB: plotters::prelude::DrawingBackend>(
    chart: &mut XyChart<'_, DB>,
    view: &View,
    c: (f64, f64),
    r: f64,
    scale: f64,
    fill: plotters::style::ShapeStyle,
    edge: plotters::style::ShapeStyle,
) -> Result<(), String> {
    use crate::error::OrMsg;
    use plotters::element::{Circle, PathElement, Polygon};
    let inside =
        c.0 - r >= view.x0 && c.0 + r <= view.x1 && c.1 - r >= view.y0 && c.1 + r <= view.y1;
    if inside && r.is_finite() {
        let px = (r * scale).round().max(1.0) as u32;
        chart
            .draw_series(std::iter::once(Circle::new(c, px, fill)))
            .msg()?;
        chart
            .draw_series(std::iter::once(Circle::new(c, px, edge)))
            .msg()?;
    } else if let Some(poly) = view.circle(c, r) {
        chart
            .draw_series(std::iter::once(Polygon::new(poly.clone(), fill)))
            .msg()?;
        chart
            .draw_series(std::iter::once(PathElement::new(poly, edge)))
            .msg()?;
    }
    Ok(())
}

/// A circle's outline only (a hollow disc) of radius `r` (m) about `c`, drawn as
/// [`draw_disc`] draws its edge.
pub(crate) fn draw_ring<DB: plotters::prelude::DrawingBackend>(
    chart: &mut XyChart<'_, DB>,
    view: &View,
    c: (f64, f64),
    r: f64,
    scale: f64,
    edge: plotters::style::ShapeStyle,
) -> Result<(), String> {
    use crate::error::OrMsg;
    use plotters::element::{Circle, PathElement};
    let inside =
        c.0 - r >= view.x0 && c.0 + r <= view.x1 && c.1 - r >= view.y0 && c.1 + r <= view.y1;
    if inside && r.is_finite() {
        let px = (r * scale).round().max(1.0) as u32;
        chart
            .draw_series(std::iter::once(Circle::new(c, px, edge)))
            .msg()?;
    } else if let Some(poly) = view.circle(c, r) {
        chart
            .draw_series(std::iter::once(PathElement::new(poly, edge)))
            .msg()?;
    }
    Ok(())
}

/// A five-pointed star of outer radius `r` about `c`, as a closed polygon.
pub(crate) fn star(c: (f64, f64), r: f64) -> Vec<(f64, f64)> {
    (0..=10)
        .map(|i| {
            let a = std::f64::consts::FRAC_PI_2 + i as f64 * std::f64::consts::PI / 5.0;
            let rr = if i % 2 == 0 { r } else { r * 0.42 };
            (c.0 + rr * a.cos(), c.1 + rr * a.sin())
        })
        .collect()
}

/// A time for a label: "3" for whole seconds, "3.25" otherwise.
pub(crate) fn fmt_time(t: f64) -> String {
    if (t - t.round()).abs() < 1e-6 {
        format!("{}", t.round() as i64)
    } else {
        let s = format!("{t:.2}");
        s.trim_end_matches('0').to_string()
    }
}

/// The smallest box that holds the square [−min_half, min_half]² and every `(x, y, radius)`
/// of `points` (each grown by `pad`), cut at ±`max_half` on both axes.
pub(crate) fn auto_view(
    points: impl Iterator<Item = (f64, f64, f64)>,
    min_half: f64,
    max_half: f64,
    pad: f64,
) -> View {
    let (mut x0, mut x1, mut y0, mut y1) = (-min_half, min_half, -min_half, min_half);
    for (x, y, r) in points {
        if !(x.is_finite() && y.is_finite() && r.is_finite()) {
            continue;
        }
        x0 = x0.min(x - r - pad);
        x1 = x1.max(x + r + pad);
        y0 = y0.min(y - r - pad);
        y1 = y1.max(y + r + pad);
    }
    let m = max_half.max(min_half);
    View {
        x0: x0.max(-m),
        x1: x1.min(m),
        y0: y0.max(-m),
        y1: y1.min(m),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clip_segment_cuts_to_the_box() {
        let v = View {
            x0: -1.0,
            x1: 1.0,
            y0: -1.0,
            y1: 1.0,
        };
        let (a, b) = v.clip_segment((-1e12, 0.0), (1e12, 0.0)).unwrap();
        assert_eq!((a, b), ((-1.0, 0.0), (1.0, 0.0)));
        assert!(v.clip_segment((2.0, 2.0), (3.0, 5.0)).is_none());
        assert_eq!(
            v.clip_segment((0.0, 0.0), (0.5, 0.5)),
            Some(((0.0, 0.0), (0.5, 0.5)))
        );
        assert!(v.circle((1e9, 0.0), 0.3).is_none());
        assert_eq!(fmt_time(3.0), "3");
        assert_eq!(fmt_time(3.25), "3.25");
        assert_eq!(fmt_time(2.5), "2.5");
        let pieces = v.clip_path(&[(-2.0, 0.0), (0.0, 0.0), (0.0, 5.0), (0.5, 0.5), (0.6, 0.6)]);
        assert_eq!(pieces.len(), 2);
    }

    #[test]
    fn clip_polygon_cuts_to_the_box() {
        let v = View {
            x0: -1.0,
            x1: 1.0,
            y0: -1.0,
            y1: 1.0,
        };
        let inside = [(-0.5, -0.5), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5)];
        assert_eq!(v.clip_polygon(&inside), inside.to_vec());
        assert!(
            v.clip_polygon(&[(2.0, 2.0), (3.0, 2.0), (3.0, 3.0)])
                .is_empty()
        );
        let big = v.clip_polygon(&[(-5.0, -5.0), (5.0, -5.0), (5.0, 5.0), (-5.0, 5.0)]);
        let area: f64 = (0..big.len())
            .map(|i| {
                let (a, b) = (big[i], big[(i + 1) % big.len()]);
                a.0 * b.1 - b.0 * a.1
            })
            .sum::<f64>()
            / 2.0;
        assert!((area - 4.0).abs() < 1e-12, "area {area} of {big:?}");
        assert!(big.iter().all(|&p| v.contains(p)));
    }

    #[test]
    fn fit_aspect_keeps_metres_square() {
        let v = View {
            x0: -6.0,
            x1: 6.0,
            y0: -6.0,
            y1: 6.0,
        }
        .fit_aspect(200.0, 100.0);
        assert!(((v.x1 - v.x0) / (v.y1 - v.y0) - 2.0).abs() < 1e-12);
        assert_eq!((v.y0, v.y1), (-6.0, 6.0));
    }
}
