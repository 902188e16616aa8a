//! What a world holds beyond the crowd, drawn: its static obstacles and walls, the robot's
//! field of view and its lidar rays (`herd_sim::EpisodeRecord::obstacles`, `env.sensor`,
//! `Frame::lidar`, `Frame::detected`). A record without them draws nothing here.

use std::f64::consts::TAU;

use herd_sim::{EpisodeRecord, Frame};
use plotters::prelude::*;

use crate::error::OrMsg;
use crate::style::{FOV_EDGE, FOV_FILL, LIDAR_RAY, OBSTACLE_EDGE, OBSTACLE_FILL, View, XyChart};

/// Line width (px) of walls and segments; a solid obstacle's outline is half as wide.
const WALL_W: u32 = 4;

/// What an obstacle's vertex list is (RVO2's semantics).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Shape {
    /// Two vertices: a line segment.
    Segment,
    /// A counter-clockwise polygon: a solid obstacle.
    Solid,
    /// A clockwise polygon: walls bounding an area.
    Walls,
}

/// The shape of a vertex list; None for fewer than two vertices.
pub(crate) fn shape(vertices: &[[f64; 2]]) -> Option<Shape> {
    match vertices.len() {
        0 | 1 => None,
        2 => Some(Shape::Segment),
        n => {
            let twice_area: f64 = (0..n)
                .map(|i| {
                    let (a, b) = (vertices[i], vertices[(i + 1) % n]);
                    a[0] * b[1] - b[0] * a[1]
                })
                .sum();
            Some(if twice_area < 0.0 {
                Shape::Walls
            } else {
                Shape::Solid
            })
        }
    }
}

/// Whether the record has anything this module draws (obstacles, a sensor other than the
/// default, lidar ranges or detections); the GIF palette keeps their colours exact only then,
/// so the GIFs of other records keep their bytes.
pub(crate) fn has_extras(rec: &EpisodeRecord) -> bool {
    !rec.obstacles.is_empty()
        || !rec.env.sensor.is_default()
        || rec
            .frames
            .iter()
            .any(|f| f.lidar.is_some() || f.detected.is_some())
}

/// Every obstacle of `obstacles`, clipped to the view: solid polygons filled grey with a
/// darker outline, walls (clockwise polygons) as thick outlines, segments as thick lines.
pub(crate) fn draw_obstacles<DB: DrawingBackend>(
    chart: &mut XyChart<'_, DB>,
    view: &View,
    obstacles: &[Vec<[f64; 2]>],
) -> Result<(), String> {
    for vertices in obstacles {
        let Some(kind) = shape(vertices) else {
            continue;
        };
        let mut pts: Vec<(f64, f64)> = vertices.iter().map(|v| (v[0], v[1])).collect();
        if kind == Shape::Solid {
            let fill = view.clip_polygon(&pts);
            if fill.len() >= 3 {
                chart
                    .draw_series(std::iter::once(Polygon::new(fill, OBSTACLE_FILL.filled())))
                    .msg()?;
            }
        }
        if kind != Shape::Segment {
            pts.push(pts[0]);
        }
        let width = if kind == Shape::Solid {
            WALL_W / 2
        } else {
            WALL_W
        };
        for piece in view.clip_path(&pts) {
            chart
                .draw_series(std::iter::once(PathElement::new(
                    piece,
                    OBSTACLE_EDGE.stroke_width(width),
                )))
                .msg()?;
        }
    }
    Ok(())
}

/// The robot's field of view in frame `f` as a polygon (world frame): the wedge of angle
/// `fov` about the heading, of radius range + robot radius (the farthest a detected human's
/// edge can be), or far enough to reach the view's border when the range is unlimited. None
/// when the sensor sees all around without a range limit.
pub(crate) fn fov_polygon(rec: &EpisodeRecord, f: &Frame, view: &View) -> Option<Vec<(f64, f64)>> {
    let sensor = &rec.env.sensor;
    let all_around = sensor.fov >= TAU;
    if all_around && sensor.range.is_none() {
        return None;
    }
    let c = (f.robot[0], f.robot[1]);
    // Beyond this every ray from c has left the view.
    let (cx, cy) = ((view.x0 + view.x1) / 2.0, (view.y0 + view.y1) / 2.0);
    let reach = (view.x1 - view.x0).hypot(view.y1 - view.y0) + (c.0 - cx).hypot(c.1 - cy);
    let radius = sensor
        .range
        .map_or(reach, |r| (r + rec.robot_radius).min(reach));
    let fov = sensor.fov.min(TAU);
    let n = ((fov / TAU) * 96.0).ceil().max(2.0) as usize;
    let start = f.robot_theta - fov / 2.0;
    let arc = (0..=n).map(|i| {
        let a = start + fov * i as f64 / n as f64;
        (c.0 + radius * a.cos(), c.1 + radius * a.sin())
    });
    let mut poly: Vec<(f64, f64)> = Vec::with_capacity(n + 2);
    if !all_around {
        poly.push(c);
    }
    poly.extend(arc);
    Some(poly)
}

/// The field of view of frame `f`, lightly filled, under everything else in the plot.
pub(crate) fn draw_fov<DB: DrawingBackend>(
    chart: &mut XyChart<'_, DB>,
    view: &View,
    rec: &EpisodeRecord,
    f: &Frame,
) -> Result<(), String> {
    let Some(mut poly) = fov_polygon(rec, f, view) else {
        return Ok(());
    };
    let fill = view.clip_polygon(&poly);
    if fill.len() >= 3 {
        chart
            .draw_series(std::iter::once(Polygon::new(fill, FOV_FILL.filled())))
            .msg()?;
    }
    poly.push(poly[0]);
    for piece in view.clip_path(&poly) {
        chart
            .draw_series(std::iter::once(PathElement::new(
                piece,
                FOV_EDGE.stroke_width(1),
            )))
            .msg()?;
    }
    Ok(())
}

/// The lidar rays of frame `f`: a thin line from the robot's centre to each range's end,
/// ray k at `robot_theta + k·2π/n`. Non-finite or negative ranges are skipped.
pub(crate) fn draw_lidar<DB: DrawingBackend>(
    chart: &mut XyChart<'_, DB>,
    view: &View,
    f: &Frame,
) -> Result<(), String> {
    let Some(ranges) = f.lidar.as_deref() else {
        return Ok(());
    };
    let c = (f.robot[0], f.robot[1]);
    let n = ranges.len() as f64;
    let rays = ranges.iter().enumerate().filter_map(|(k, &r)| {
        if !(r.is_finite() && r >= 0.0) {
            return None;
        }
        let a = f.robot_theta + k as f64 * TAU / n;
        view.clip_segment(c, (c.0 + r * a.cos(), c.1 + r * a.sin()))
    });
    chart
        .draw_series(rays.map(|(p, q)| PathElement::new(vec![p, q], LIDAR_RAY.stroke_width(1))))
        .msg()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shapes_follow_rvo2s_orientation() {
        let ccw = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        let mut cw = ccw;
        cw.reverse();
        assert_eq!(shape(&ccw), Some(Shape::Solid));
        assert_eq!(shape(&cw), Some(Shape::Walls));
        assert_eq!(shape(&ccw[..2]), Some(Shape::Segment));
        assert_eq!(shape(&ccw[..1]), None);
    }
}
