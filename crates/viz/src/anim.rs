//! Animations: an annotated GIF of one episode record, one GIF frame per record frame.

use std::io::BufWriter;
use std::path::Path;

use herd_sim::{Action, ActionSpace, EpisodeRecord, Event, StepAnnotation};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::VizError;
use crate::error::OrMsg;
use crate::gifenc::GifWriter;
use crate::style::{
    FONT, FOV_EDGE, FOV_FILL, GOAL_COLOUR, GRID_BOLD, GRID_LIGHT, HUMAN_COLOURS, LIDAR_RAY,
    OBSTACLE_EDGE, OBSTACLE_FILL, ROBOT_EDGE, ROBOT_FILL, View, XyChart, auto_view, draw_disc,
    draw_ring, ensure_fonts, ensure_parent, human_colour, star, tint, tstyle,
};
use crate::trajectory::{human_radius, record_points};
use crate::world;

/// Options of [`render_gif`] and [`render_frame_png`].
#[derive(Clone, Debug, PartialEq)]
pub struct RenderOptions {
    /// Image size in pixels (default 640×640).
    pub width: u32,
    pub height: u32,
    /// Delay of each frame (ms; default 250, real time at Δt = 0.25 s). GIF stores
    /// hundredths of a second, so this is rounded to 10 ms.
    pub frame_delay_ms: u32,
    /// Half-width (m) of the square view centred at the origin; None covers the whole
    /// episode (at least [−6, 6]², at most ±`max_extent`).
    pub extent: Option<f64>,
    /// Largest automatic half-width (m, default 20); anything beyond is clipped.
    pub max_extent: f64,
    /// Draw the policy's annotations (attention, action values) when the record has them.
    pub annotations: bool,
    /// Title in the header; None uses the record's policy name, phase and case.
    pub title: Option<String>,
    /// Draw the lidar's rays (a thin line from the robot to each range's end) in frames
    /// whose record has lidar ranges (default false).
    pub lidar_rays: bool,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            width: 640,
            height: 640,
            frame_delay_ms: 250,
            extent: None,
            max_extent: 20.0,
            annotations: true,
            title: None,
            lidar_rays: false,
        }
    }
}

/// What [`render_gif`] wrote.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RenderSummary {
    pub frames: usize,
    pub width: u32,
    pub height: u32,
}

const HEADER_H: u32 = 54;
const MARGIN: u32 = 8;
const X_LABEL_H: u32 = 36;
const Y_LABEL_W: u32 = 44;
const ARROW: RGBColor = RGBColor(70, 130, 180);
const BEST: RGBColor = RGBColor(220, 20, 60);
const DANGER: RGBColor = RGBColor(230, 120, 0);
const SUCCESS: RGBColor = RGBColor(20, 140, 40);
const TEXT_GREY: RGBColor = RGBColor(90, 90, 90);
/// How much of its colour the outline of a human the robot does not detect keeps.
const UNSEEN_TINT: f64 = 0.45;

/// The view and layout shared by every frame.
struct Layout {
    view: View,
    title: String,
}

fn layout(rec: &EpisodeRecord, out: &Path, opts: &RenderOptions) -> Result<Layout, VizError> {
    if rec.frames.is_empty() {
        return Err(VizError::input(out, "the episode record has no frames"));
    }
    if !(160..=4096).contains(&opts.width) || !(160..=4096).contains(&opts.height) {
        return Err(VizError::input(
            out,
            format!(
                "image size {}×{} px is outside 160–4096 px",
                opts.width, opts.height
            ),
        ));
    }
    let view = match opts.extent {
        Some(e) if e.is_finite() && e > 0.0 => View {
            x0: -e,
            x1: e,
            y0: -e,
            y1: e,
        },
        Some(e) => {
            return Err(VizError::input(
                out,
                format!("extent must be a positive number of metres, not {e}"),
            ));
        }
        None => auto_view(record_points(rec), 6.0, opts.max_extent, 0.3),
    };
    let pw = opts.width - 2 * MARGIN - Y_LABEL_W - 4;
    let ph = opts.height - HEADER_H - 2 * MARGIN - X_LABEL_H;
    let title = opts
        .title
        .clone()
        .unwrap_or_else(|| format!("{} · {} case {}", rec.policy, rec.phase, rec.case));
    Ok(Layout {
        view: view.fit_aspect(pw as f64, ph as f64),
        title,
    })
}

/// The colours the frames of `rec` are drawn with, kept exact in the GIF palettes; those of
/// obstacles, the field of view, lidar rays and undetected humans only for a record that has
/// them, so the palettes of other records stay as they were.
fn key_colours(rec: &EpisodeRecord) -> Vec<[u8; 3]> {
    let mut v: Vec<RGBColor> = vec![
        WHITE,
        BLACK,
        ROBOT_FILL,
        ROBOT_EDGE,
        GOAL_COLOUR,
        GRID_LIGHT,
        GRID_BOLD,
        ARROW,
        BEST,
        DANGER,
        SUCCESS,
        TEXT_GREY,
    ];
    v.extend(HUMAN_COLOURS);
    v.extend(HUMAN_COLOURS.iter().map(|&c| tint(c, 0.25)));
    if world::has_extras(rec) {
        v.extend([OBSTACLE_FILL, OBSTACLE_EDGE, FOV_FILL, FOV_EDGE, LIDAR_RAY]);
        v.extend(HUMAN_COLOURS.iter().map(|&c| tint(c, UNSEEN_TINT)));
    }
    v.into_iter().map(|c| [c.0, c.1, c.2]).collect()
}

/// Writes an animated GIF of `record`: one frame per record frame, each `frame_delay_ms`
/// long, looping. Frame k shows the world at time k·Δt, the paths so far, the event of the
/// step that led to it, and (when present) the annotation of the decision taken in it.
pub fn render_gif(
    record: &EpisodeRecord,
    out: &Path,
    opts: &RenderOptions,
) -> Result<RenderSummary, VizError> {
    let lay = layout(record, out, opts)?;
    ensure_fonts();
    ensure_parent(out)?;
    let file = std::fs::File::create(out).map_err(VizError::io(out))?;
    let gif_err = |e: gif::EncodingError| VizError::Gif {
        path: out.to_path_buf(),
        message: e.to_string(),
    };
    let delay_cs = (opts.frame_delay_ms as f64 / 10.0)
        .round()
        .clamp(1.0, 65535.0) as u16;
    let (w, h) = (opts.width, opts.height);
    let mut writer = GifWriter::new(
        BufWriter::new(file),
        w as u16,
        h as u16,
        delay_cs,
        &key_colours(record),
    )
    .map_err(gif_err)?;
    let mut buf = vec![0u8; w as usize * h as usize * 3];
    for k in 0..record.frames.len() {
        {
            let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
            draw_frame(&root, record, k, &lay, opts)
                .and_then(|_| root.present().msg())
                .map_err(|message| VizError::Draw {
                    path: out.to_path_buf(),
                    message: format!("frame {k}: {message}"),
                })?;
        }
        writer.push(&buf).map_err(gif_err)?;
    }
    let frames = writer.frames();
    let mut inner = writer.finish().map_err(gif_err)?;
    std::io::Write::flush(&mut inner).map_err(VizError::io(out))?;
    Ok(RenderSummary {
        frames,
        width: w,
        height: h,
    })
}

/// `Err` unless `record` has a frame `frame`.
fn check_frame(record: &EpisodeRecord, frame: usize, out: &Path) -> Result<(), VizError> {
    if frame >= record.frames.len() {
        return Err(VizError::input(
            out,
            format!(
                "frame {frame} asked for, the record has {} frames",
                record.frames.len()
            ),
        ));
    }
    Ok(())
}

/// Writes frame `frame` of the animation of `record` as a PNG (to inspect one frame, or
/// for a paper figure).
pub fn render_frame_png(
    record: &EpisodeRecord,
    frame: usize,
    out: &Path,
    opts: &RenderOptions,
) -> Result<(), VizError> {
    let lay = layout(record, out, opts)?;
    check_frame(record, frame, out)?;
    ensure_fonts();
    ensure_parent(out)?;
    let root = BitMapBackend::new(out, (opts.width, opts.height)).into_drawing_area();
    draw_frame(&root, record, frame, &lay, opts)
        .and_then(|_| root.present().msg())
        .map_err(|message| VizError::Draw {
            path: out.to_path_buf(),
            message,
        })
}

/// Frame `frame` of the animation of `record` as RGB pixels, row-major, `height × width × 3`
/// (what the Python env's `render()` returns).
pub fn render_frame_rgb(
    record: &EpisodeRecord,
    frame: usize,
    opts: &RenderOptions,
) -> Result<Vec<u8>, VizError> {
    let here = Path::new("render");
    let lay = layout(record, here, opts)?;
    check_frame(record, frame, here)?;
    ensure_fonts();
    let (w, h) = (opts.width, opts.height);
    let mut buf = vec![0u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        draw_frame(&root, record, frame, &lay, opts)
            .and_then(|_| root.present().msg())
            .map_err(|message| VizError::Draw {
                path: here.to_path_buf(),
                message,
            })?;
    }
    Ok(buf)
}

fn event_text(e: &Event) -> (String, RGBColor) {
    match *e {
        Event::Nothing => (String::new(), TEXT_GREY),
        Event::Danger { dmin } => (format!("Danger (dmin = {dmin:.2} m)"), DANGER),
        Event::Collision => ("Collision".into(), BEST),
        Event::CollisionObstacle => ("Collision (obstacle)".into(), BEST),
        Event::CollisionWall => ("Collision (wall)".into(), BEST),
        Event::ReachGoal => ("Reached goal".into(), SUCCESS),
        Event::Timeout => ("Timeout".into(), TEXT_GREY),
    }
}

fn draw_frame<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    rec: &EpisodeRecord,
    k: usize,
    lay: &Layout,
    opts: &RenderOptions,
) -> Result<(), String> {
    root.fill(&WHITE).msg()?;
    let view = lay.view;
    let f = &rec.frames[k];
    let annotation = if opts.annotations {
        rec.steps.get(k).and_then(|s| s.annotation.as_ref())
    } else {
        None
    };
    let left = Pos::new(HPos::Left, VPos::Center);
    let right = Pos::new(HPos::Right, VPos::Center);

    // Header: title, time, step; the event that led to this frame.
    let (header, body) = root.split_vertically(HEADER_H);
    let (hw, _) = header.dim_in_pixel();
    header
        .draw(&Text::new(
            lay.title.clone(),
            (10, 15),
            tstyle(16).pos(left),
        ))
        .msg()?;
    header
        .draw(&Text::new(
            format!("t = {:.2} s   step {k}/{}", f.t, rec.steps.len()),
            (hw as i32 - 10, 15),
            tstyle(16).pos(right),
        ))
        .msg()?;
    let (text, colour) = if k == 0 {
        ("Start".to_string(), TEXT_GREY)
    } else {
        rec.steps
            .get(k - 1)
            .map(|s| event_text(&s.event))
            .unwrap_or_default()
    };
    let terminal = k > 0 && rec.steps.get(k - 1).is_some_and(|s| s.event.is_terminal());
    let text = if k + 1 == rec.frames.len() && k > 0 && !terminal {
        format!("{text}   — outcome: {}", rec.outcome.as_str())
    } else {
        text
    };
    header
        .draw(&Text::new(
            text,
            (10, 39),
            tstyle(16).color(&colour).pos(left),
        ))
        .msg()?;
    if annotation.is_some_and(|a| !a.attention.is_empty()) {
        header
            .draw(&Text::new(
                "numbers beside humans: attention",
                (hw as i32 - 10, 39),
                tstyle(13).color(&TEXT_GREY).pos(right),
            ))
            .msg()?;
    }

    let mut chart = ChartBuilder::on(&body)
        .margin(MARGIN)
        .margin_right(MARGIN + 4)
        .x_label_area_size(X_LABEL_H)
        .y_label_area_size(Y_LABEL_W)
        .build_cartesian_2d(view.x0..view.x1, view.y0..view.y1)
        .msg()?;
    chart
        .configure_mesh()
        .x_desc("x (m)")
        .y_desc("y (m)")
        .axis_desc_style((FONT, 13))
        .label_style((FONT, 12))
        .light_line_style(GRID_LIGHT)
        .bold_line_style(GRID_BOLD)
        .x_label_formatter(&|x| format!("{x:.0}"))
        .y_label_formatter(&|y| format!("{y:.0}"))
        .draw()
        .msg()?;
    let (pw, ph) = chart.plotting_area().dim_in_pixel();
    let scale = pw as f64 / (view.x1 - view.x0);
    let cross = 0.15;

    // The field of view under everything, then the obstacles.
    world::draw_fov(&mut chart, &view, rec, f)?;
    world::draw_obstacles(&mut chart, &view, &rec.obstacles)?;

    // Goals.
    for (i, g) in rec.human_goals.iter().enumerate() {
        let c = (g[0], g[1]);
        if view.contains(c) {
            let col = tint(human_colour(i), 0.6);
            for (a, b) in [
                ((c.0 - cross, c.1 - cross), (c.0 + cross, c.1 + cross)),
                ((c.0 - cross, c.1 + cross), (c.0 + cross, c.1 - cross)),
            ] {
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        vec![a, b],
                        col.stroke_width(2),
                    )))
                    .msg()?;
            }
        }
    }
    let g = (rec.robot_goal[0], rec.robot_goal[1]);
    if view.contains(g) {
        chart
            .draw_series(std::iter::once(Polygon::new(
                star(g, 0.3),
                GOAL_COLOUR.filled(),
            )))
            .msg()?;
    }

    // Paths so far.
    let n_humans = f.humans.len();
    for i in 0..n_humans {
        let path: Vec<(f64, f64)> = rec.frames[..=k]
            .iter()
            .filter_map(|fr| fr.humans.get(i).map(|h| (h[0], h[1])))
            .collect();
        for piece in view.clip_path(&path) {
            chart
                .draw_series(std::iter::once(PathElement::new(
                    piece,
                    tint(human_colour(i), 0.6).stroke_width(2),
                )))
                .msg()?;
        }
    }
    let robot_path: Vec<(f64, f64)> = rec.frames[..=k]
        .iter()
        .map(|fr| (fr.robot[0], fr.robot[1]))
        .collect();
    for piece in view.clip_path(&robot_path) {
        chart
            .draw_series(std::iter::once(PathElement::new(
                piece,
                ROBOT_EDGE.stroke_width(2),
            )))
            .msg()?;
    }

    if opts.lidar_rays {
        world::draw_lidar(&mut chart, &view, f)?;
    }

    // Humans: fill intensity ∝ attention (relative to the largest), number inside,
    // attention weight beside; a human the robot does not detect is a faded ring.
    let attention = annotation
        .map(|a| a.attention.as_slice())
        .filter(|a| !a.is_empty());
    let max_att = attention
        .map(|a| {
            a.iter()
                .copied()
                .filter(|x| x.is_finite())
                .fold(0.0f32, f32::max)
        })
        .unwrap_or(0.0);
    for (i, hkin) in f.humans.iter().enumerate() {
        let c = (hkin[0], hkin[1]);
        let r = human_radius(rec, i);
        let col = human_colour(i);
        if view.circle(c, r).is_none() {
            continue;
        }
        let att = attention.and_then(|a| a.get(i)).copied();
        let fill = match att {
            Some(a) if a.is_finite() && max_att > 0.0 => {
                tint(col, 0.08 + 0.8 * (a / max_att).clamp(0.0, 1.0) as f64)
            }
            _ => tint(col, 0.25),
        };
        let detected = f
            .detected
            .as_ref()
            .and_then(|d| d.get(i))
            .is_none_or(|&d| d);
        if detected {
            draw_disc(
                &mut chart,
                &view,
                c,
                r,
                scale,
                fill.filled(),
                col.stroke_width(2),
            )?;
        } else {
            let faded = tint(col, UNSEEN_TINT);
            draw_ring(&mut chart, &view, c, r, scale, faded.stroke_width(2))?;
        }
        if view.contains(c) {
            let number = tstyle(12).pos(Pos::new(HPos::Center, VPos::Center));
            let number = if detected {
                number
            } else {
                number.color(&TEXT_GREY)
            };
            chart
                .draw_series(std::iter::once(Text::new(format!("{}", i + 1), c, number)))
                .msg()?;
            if let Some(a) = att {
                let p = view.clamp((c.0 + r * 0.8, c.1 + r * 0.8 + 0.1));
                chart
                    .draw_series(std::iter::once(Text::new(
                        format!("{a:.2}"),
                        p,
                        tstyle(14)
                            .color(&col)
                            .pos(Pos::new(HPos::Left, VPos::Bottom)),
                    )))
                    .msg()?;
            }
        }
    }

    // Robot.
    let rc = (f.robot[0], f.robot[1]);
    draw_disc(
        &mut chart,
        &view,
        rc,
        rec.robot_radius,
        scale,
        ROBOT_FILL.filled(),
        ROBOT_EDGE.stroke_width(2),
    )?;

    // A robot with a heading (every kinematics but the holonomic): a radius from its centre.
    if rec.env.kinematics.has_heading() && view.contains(rc) {
        let th = f.robot_theta;
        let tip = (
            rc.0 + rec.robot_radius * th.cos(),
            rc.1 + rec.robot_radius * th.sin(),
        );
        if let Some((p, q)) = view.clip_segment(rc, tip) {
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![p, q],
                    ROBOT_EDGE.stroke_width(3),
                )))
                .msg()?;
        }
    }

    // Action values: a fan around the robot, and the numbers in the top-right corner. The
    // candidate actions are the record's action set, built for the robot of this frame.
    if let Some(a) = annotation.filter(|a| !a.action_values.is_empty()) {
        let v_pref = if rec.env.robot_v_pref > 0.0 {
            rec.env.robot_v_pref
        } else {
            1.0
        };
        let actions = rec
            .action_space
            .map(|space| (space, space.build(v_pref)))
            .filter(|(_, acts)| acts.len() == a.action_values.len());
        if let Some((space, acts)) = &actions
            && view.contains(rc)
        {
            draw_fan(&mut chart, rec, rc, a, view, (*space, acts, f.robot_theta))?;
        }
        let pa = chart.plotting_area().strip_coord_spec();
        let labels = actions
            .as_ref()
            .map(|(space, acts)| (*space, acts.as_slice()));
        draw_value_table(&pa, a, labels, (pw, ph))?;
    }
    Ok(())
}

/// Index and value of the best (largest finite) action value.
fn best_action(values: &[f32]) -> Option<(usize, f32)> {
    values
        .iter()
        .copied()
        .enumerate()
        .filter(|(_, v)| v.is_finite())
        .fold(None, |best, (i, v)| match best {
            Some((_, bv)) if bv >= v => best,
            _ => Some((i, v)),
        })
}

fn draw_fan<DB: DrawingBackend>(
    chart: &mut XyChart<'_, DB>,
    rec: &EpisodeRecord,
    rc: (f64, f64),
    a: &StepAnnotation,
    view: View,
    (space, actions, theta): (ActionSpace, &[Action], f64),
) -> Result<(), String> {
    let values = &a.action_values;
    let Some((best, vmax)) = best_action(values) else {
        return Ok(());
    };
    let vmin = values
        .iter()
        .copied()
        .filter(|v| v.is_finite())
        .fold(f32::INFINITY, f32::min);
    let norm = |v: f32| -> f64 {
        if !v.is_finite() {
            0.0
        } else if vmax - vmin > 1e-12 {
            ((v - vmin) / (vmax - vmin)) as f64
        } else {
            1.0
        }
    };
    let r = rec.robot_radius.min(view.x1 - view.x0);
    let fan = 1.1;
    let v_pref = if rec.env.robot_v_pref > 0.0 {
        rec.env.robot_v_pref
    } else {
        1.0
    };
    let mut order: Vec<usize> = (0..values.len()).collect();
    // The best last, so it is drawn on top.
    order.retain(|&j| j != best);
    order.push(best);
    for j in order {
        let (vx, vy) = actions[j].velocity(theta);
        let speed = vx.hypot(vy);
        let is_best = j == best;
        let col = if is_best { BEST } else { ARROW };
        let n = norm(values[j]);
        if speed < 1e-9 {
            // Stop: a dot on the robot, larger for a larger value.
            let rad = r * (0.15 + 0.35 * n);
            if let Some(poly) = view.circle(rc, rad) {
                chart
                    .draw_series(std::iter::once(Polygon::new(poly, col.filled())))
                    .msg()?;
            }
            continue;
        }
        let u = (vx / speed, vy / speed);
        if space == ActionSpace::Paper {
            let len = 0.15 + 0.85 * n * fan;
            let start = (rc.0 + u.0 * r, rc.1 + u.1 * r);
            let end = (start.0 + u.0 * len, start.1 + u.1 * len);
            if let Some((p, q)) = view.clip_segment(start, end) {
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        vec![p, q],
                        col.stroke_width(if is_best { 4 } else { 2 }),
                    )))
                    .msg()?;
            }
            let (hl, hw) = (0.2, 0.11);
            let base = (end.0 - u.0 * hl, end.1 - u.1 * hl);
            let head = vec![
                end,
                (base.0 - u.1 * hw, base.1 + u.0 * hw),
                (base.0 + u.1 * hw, base.1 - u.0 * hw),
            ];
            if head.iter().all(|&p| view.contains(p)) {
                chart
                    .draw_series(std::iter::once(Polygon::new(head, col.filled())))
                    .msg()?;
            }
        } else {
            // Many actions: a dot at the end of each velocity, coloured by value.
            let p = (
                rc.0 + u.0 * (r + fan * speed / v_pref),
                rc.1 + u.1 * (r + fan * speed / v_pref),
            );
            let dot = if is_best { 0.09 } else { 0.06 };
            let c = if is_best {
                BEST
            } else {
                tint(ARROW, 0.2 + 0.8 * n)
            };
            if let Some(poly) = view.circle(p, dot) {
                chart
                    .draw_series(std::iter::once(Polygon::new(poly, c.filled())))
                    .msg()?;
            }
        }
    }
    Ok(())
}

/// A candidate action in words: `v 0.54 → 45°` (holonomic: speed and heading) or
/// `v 0.54, turn +12°` (unicycle).
fn action_label(a: &Action) -> String {
    match *a {
        Action::XY { vx, vy } if vx == 0.0 && vy == 0.0 => "stop".into(),
        Action::Rot { v, r } if v == 0.0 && r == 0.0 => "stop".into(),
        Action::XY { vx, vy } => format!(
            "v {:.2} → {:.0}°",
            vx.hypot(vy),
            vy.atan2(vx).to_degrees().rem_euclid(360.0)
        ),
        Action::Rot { v, r } => format!("v {v:.2}, turn {:+.0}°", r.to_degrees()),
        Action::Delta { dv, dr } => format!("Δv {dv:+.2}, Δ {dr:+.2}"),
    }
}

fn draw_value_table<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    a: &StepAnnotation,
    actions: Option<(ActionSpace, &[Action])>,
    (pw, _ph): (u32, u32),
) -> Result<(), String> {
    let values = &a.action_values;
    let best = best_action(values);
    let mut lines: Vec<(String, RGBColor)> = vec![("action values".into(), BLACK)];
    if actions.is_some_and(|(space, _)| space == ActionSpace::Paper) {
        for (j, v) in values.iter().enumerate() {
            let name = if j == 0 {
                "stop".to_string()
            } else {
                format!("{}°", (j - 1) * 45)
            };
            let is_best = best.map(|b| b.0) == Some(j);
            let mark = if is_best { " ◀" } else { "" };
            lines.push((
                format!("{name:>5}  {v:+.3}{mark}"),
                if is_best { BEST } else { BLACK },
            ));
        }
    } else {
        lines.push((format!("{} actions", values.len()), BLACK));
        if let Some((j, v)) = best {
            lines.push((format!("best #{j}: {v:+.3}"), BEST));
            if let Some(act) = actions.and_then(|(_, acts)| acts.get(j)) {
                lines.push((action_label(act), BEST));
            }
        }
        let finite = values.iter().copied().filter(|v| v.is_finite());
        let lo = finite.clone().fold(f32::INFINITY, f32::min);
        let hi = finite.fold(f32::NEG_INFINITY, f32::max);
        if lo.is_finite() {
            lines.push((format!("min {lo:+.3}"), BLACK));
            lines.push((format!("max {hi:+.3}"), BLACK));
        }
    }
    let font_size = 13;
    let line_h = 16;
    let box_w = 128;
    let box_h = lines.len() as i32 * line_h + 8;
    let x0 = pw as i32 - box_w - 4;
    let y0 = 4;
    area.draw(&Rectangle::new(
        [(x0, y0), (x0 + box_w, y0 + box_h)],
        WHITE.mix(0.85).filled(),
    ))
    .msg()?;
    area.draw(&Rectangle::new(
        [(x0, y0), (x0 + box_w, y0 + box_h)],
        GRID_BOLD.stroke_width(1),
    ))
    .msg()?;
    for (i, (text, col)) in lines.into_iter().enumerate() {
        area.draw(&Text::new(
            text,
            (x0 + 8, y0 + 4 + i as i32 * line_h + line_h / 2),
            tstyle(font_size)
                .color(&col)
                .pos(Pos::new(HPos::Left, VPos::Center)),
        ))
        .msg()?;
    }
    Ok(())
}
