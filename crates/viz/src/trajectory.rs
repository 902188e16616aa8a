//! Trajectory figures (the paper's Figure 5): one x–y panel per episode record, side by side.

use std::path::{Path, PathBuf};

use herd_sim::EpisodeRecord;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::VizError;
use crate::error::OrMsg;
use crate::style::{
    FONT, GOAL_COLOUR, GRID_BOLD, GRID_LIGHT, ROBOT_EDGE, ROBOT_FILL, View, auto_view, draw_disc,
    ensure_fonts, ensure_parent, fmt_time, human_colour, star, tstyle, with_ext,
};

/// Options of [`plot_trajectories`].
#[derive(Clone, Debug, PartialEq)]
pub struct TrajectoryOptions {
    /// Agents are drawn every `every` seconds (rounded to whole steps; default 1 s), plus
    /// the last frame.
    pub every: f64,
    /// Side of one panel's plot in pixels (default 800).
    pub panel_size: u32,
    /// Half-width (m) of the square view centred at the origin; None covers every agent
    /// and goal of every panel (at least [−6, 6]², at most ±`max_extent`).
    pub extent: Option<f64>,
    /// Largest automatic half-width (m, default 20); anything beyond is clipped.
    pub max_extent: f64,
    /// Write the time (s) inside each drawn circle (default true).
    pub time_labels: bool,
    /// Optional figure title above the panels.
    pub title: Option<String>,
}

impl Default for TrajectoryOptions {
    fn default() -> Self {
        TrajectoryOptions {
            every: 1.0,
            panel_size: 800,
            extent: None,
            max_extent: 20.0,
            time_labels: true,
            title: None,
        }
    }
}

const PANEL_TITLE_H: u32 = 46;
/// Legend height for one row of entries; each further row adds `LEGEND_ROW_H`.
const LEGEND_H: u32 = 60;
const LEGEND_ROW_H: u32 = 26;
const FIG_TITLE_H: u32 = 44;
const MARGIN: u32 = 14;
const X_LABEL_H: u32 = 52;
const Y_LABEL_W: u32 = 66;

/// The indices of the frames drawn as circles: every `stride` frames, plus the last one.
pub(crate) fn sampled_frames(n_frames: usize, dt: f64, every: f64) -> Vec<usize> {
    if n_frames == 0 {
        return Vec::new();
    }
    let stride = if dt > 0.0 && dt.is_finite() {
        ((every / dt).round() as usize).max(1)
    } else {
        1
    };
    let mut v: Vec<usize> = (0..n_frames).step_by(stride).collect();
    if v.last() != Some(&(n_frames - 1)) {
        v.push(n_frames - 1);
    }
    v
}

/// The radius of human `i` in a record (the environment's default when the record has none).
pub(crate) fn human_radius(rec: &EpisodeRecord, i: usize) -> f64 {
    rec.human_radii
        .get(i)
        .copied()
        .unwrap_or(rec.env.human_radius)
}

/// Every agent position and goal and every obstacle vertex of a record, with a radius, for
/// automatic views.
pub(crate) fn record_points(rec: &EpisodeRecord) -> impl Iterator<Item = (f64, f64, f64)> + '_ {
    let agents = rec.frames.iter().flat_map(move |f| {
        std::iter::once((f.robot[0], f.robot[1], rec.robot_radius)).chain(
            f.humans
                .iter()
                .enumerate()
                .map(move |(i, h)| (h[0], h[1], human_radius(rec, i))),
        )
    });
    let goals = std::iter::once((rec.robot_goal[0], rec.robot_goal[1], 0.3))
        .chain(rec.human_goals.iter().map(|g| (g[0], g[1], 0.0)));
    // Obstacles' vertices; none in worlds without obstacles, whose views stay as they were.
    let obstacles = rec.obstacles.iter().flatten().map(|v| (v[0], v[1], 0.0));
    agents.chain(goals).chain(obstacles)
}

/// Plots one panel per `(title, record)` side by side into `<out_stem>.png` and
/// `<out_stem>.svg`; returns both paths. Every panel uses the same view, with equal aspect.
pub fn plot_trajectories(
    panels: &[(String, EpisodeRecord)],
    out_stem: &Path,
    opts: &TrajectoryOptions,
) -> Result<Vec<PathBuf>, VizError> {
    let png = with_ext(out_stem, "png");
    let svg = with_ext(out_stem, "svg");
    if panels.is_empty() {
        return Err(VizError::input(&png, "no episode records given"));
    }
    if !(opts.every.is_finite() && opts.every > 0.0) {
        return Err(VizError::input(
            &png,
            format!(
                "`every` must be a positive number of seconds, not {}",
                opts.every
            ),
        ));
    }
    if opts.panel_size < 200 {
        return Err(VizError::input(
            &png,
            format!(
                "panel size {} px is too small (at least 200)",
                opts.panel_size
            ),
        ));
    }
    for (i, (title, rec)) in panels.iter().enumerate() {
        if rec.frames.is_empty() {
            return Err(VizError::input(
                &png,
                format!("panel {} ('{title}'): the record has no frames", i + 1),
            ));
        }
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
                &png,
                format!("extent must be a positive number of metres, not {e}"),
            ));
        }
        None => auto_view(
            panels.iter().flat_map(|(_, r)| record_points(r)),
            6.0,
            opts.max_extent,
            0.3,
        ),
    };
    let p = opts.panel_size;
    let plot_w = p - 2 * MARGIN - Y_LABEL_W;
    let plot_h = p - 2 * MARGIN - X_LABEL_H;
    let view = view.fit_aspect(plot_w as f64, plot_h as f64);

    let fig_title_h = if opts.title.is_some() { FIG_TITLE_H } else { 0 };
    let width = p * panels.len() as u32;
    ensure_fonts();
    let legend = Legend::layout(max_humans(panels), width).map_err(|message| VizError::Draw {
        path: png.clone(),
        message,
    })?;
    let size = (width, fig_title_h + PANEL_TITLE_H + p + legend.height());
    ensure_parent(&png)?;
    {
        let root = BitMapBackend::new(&png, size).into_drawing_area();
        draw_figure(&root, panels, view, &legend, opts)
            .and_then(|_| root.present().msg())
            .map_err(|message| VizError::Draw {
                path: png.clone(),
                message,
            })?;
    }
    {
        let root = SVGBackend::new(&svg, size).into_drawing_area();
        draw_figure(&root, panels, view, &legend, opts)
            .and_then(|_| root.present().msg())
            .map_err(|message| VizError::Draw {
                path: svg.clone(),
                message,
            })?;
    }
    Ok(vec![png, svg])
}

fn draw_figure<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    panels: &[(String, EpisodeRecord)],
    view: View,
    legend: &Legend,
    opts: &TrajectoryOptions,
) -> Result<(), String> {
    root.fill(&WHITE).msg()?;
    let (w, _) = root.dim_in_pixel();
    let centre = Pos::new(HPos::Center, VPos::Center);
    let mut area = root.clone();
    if let Some(title) = &opts.title {
        let (top, rest) = area.split_vertically(FIG_TITLE_H);
        top.draw(&Text::new(
            title.clone(),
            (w as i32 / 2, FIG_TITLE_H as i32 / 2 + 2),
            tstyle(26).pos(centre),
        ))
        .msg()?;
        area = rest;
    }
    let area_h = area.dim_in_pixel().1;
    let (body, legend_area) = area.split_vertically(area_h.saturating_sub(legend.height()));
    let columns = body.split_evenly((1, panels.len()));
    for (col, (title, rec)) in columns.iter().zip(panels) {
        draw_panel(col, title, rec, view, opts)?;
    }
    draw_legend(&legend_area, legend, opts)
}

fn max_humans(panels: &[(String, EpisodeRecord)]) -> usize {
    panels
        .iter()
        .map(|(_, r)| r.frames.iter().map(|f| f.humans.len()).max().unwrap_or(0))
        .max()
        .unwrap_or(0)
}

/// The legend's entries and their layout in rows that fit the figure's width.
struct Legend {
    /// (sample kind, index, text): kind 0 robot, 1 human `index`, 2 goal.
    entries: Vec<(u8, usize, String)>,
    /// Pixels each entry takes: sample, gap, text, spacing.
    widths: Vec<i32>,
    rows: Vec<std::ops::Range<usize>>,
}

impl Legend {
    fn layout(humans: usize, width: u32) -> Result<Legend, String> {
        let mut entries = vec![(0, 0, "Robot (gold, path in black)".to_string())];
        for i in 0..humans.min(10) {
            entries.push((1, i, format!("Human {}", i + 1)));
        }
        entries.push((2, 0, "Robot goal".into()));
        let font = tstyle(17);
        let widths = entries
            .iter()
            .map(|(_, _, text)| Ok(font.font.box_size(text).msg()?.0 as i32 + 24 + 26))
            .collect::<Result<Vec<i32>, String>>()?;
        let mut rows = Vec::new();
        let (mut start, mut used) = (0, 0);
        for (k, ew) in widths.iter().enumerate() {
            if k > start && used + ew > width as i32 - 16 {
                rows.push(start..k);
                (start, used) = (k, 0);
            }
            used += ew;
        }
        rows.push(start..entries.len());
        Ok(Legend {
            entries,
            widths,
            rows,
        })
    }

    fn row_width(&self, row: &std::ops::Range<usize>) -> i32 {
        self.widths[row.clone()].iter().sum()
    }

    fn height(&self) -> u32 {
        LEGEND_H + LEGEND_ROW_H * (self.rows.len() as u32 - 1)
    }
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    rec: &EpisodeRecord,
    view: View,
    opts: &TrajectoryOptions,
) -> Result<(), String> {
    let (title_area, plot_area) = area.split_vertically(PANEL_TITLE_H);
    let (tw, _) = title_area.dim_in_pixel();
    let end = rec.frames.last().map(|f| f.t).unwrap_or(0.0);
    title_area
        .draw(&Text::new(
            format!("{title} ({}, t = {end:.2} s)", rec.outcome.as_str()),
            (tw as i32 / 2, PANEL_TITLE_H as i32 / 2 + 4),
            tstyle(22).pos(Pos::new(HPos::Center, VPos::Center)),
        ))
        .msg()?;
    let mut chart = ChartBuilder::on(&plot_area)
        .margin(MARGIN)
        .x_label_area_size(X_LABEL_H)
        .y_label_area_size(Y_LABEL_W)
        .build_cartesian_2d(view.x0..view.x1, view.y0..view.y1)
        .msg()?;
    chart
        .configure_mesh()
        .x_desc("x (m)")
        .y_desc("y (m)")
        .axis_desc_style((FONT, 18))
        .label_style((FONT, 15))
        .light_line_style(GRID_LIGHT)
        .bold_line_style(GRID_BOLD)
        .x_label_formatter(&|x| format!("{x:.0}"))
        .y_label_formatter(&|y| format!("{y:.0}"))
        .draw()
        .msg()?;

    // Pixels per metre, for the size of the time labels.
    let (pw, _) = chart.plotting_area().dim_in_pixel();
    let scale = pw as f64 / (view.x1 - view.x0);
    let n_humans = rec.frames.iter().map(|f| f.humans.len()).max().unwrap_or(0);

    crate::world::draw_obstacles(&mut chart, &view, &rec.obstacles)?;

    // Paths.
    for i in 0..n_humans {
        let path: Vec<(f64, f64)> = rec
            .frames
            .iter()
            .filter_map(|f| f.humans.get(i).map(|h| (h[0], h[1])))
            .collect();
        for piece in view.clip_path(&path) {
            chart
                .draw_series(std::iter::once(PathElement::new(
                    piece,
                    human_colour(i).stroke_width(2),
                )))
                .msg()?;
        }
    }
    let robot_path: Vec<(f64, f64)> = rec
        .frames
        .iter()
        .map(|f| (f.robot[0], f.robot[1]))
        .collect();
    for piece in view.clip_path(&robot_path) {
        chart
            .draw_series(std::iter::once(PathElement::new(
                piece,
                ROBOT_EDGE.stroke_width(2),
            )))
            .msg()?;
    }

    // Goal.
    let g = (rec.robot_goal[0], rec.robot_goal[1]);
    if view.contains(g) {
        let s = star(g, 0.32);
        chart
            .draw_series(std::iter::once(Polygon::new(
                s.clone(),
                GOAL_COLOUR.filled(),
            )))
            .msg()?;
        chart
            .draw_series(std::iter::once(PathElement::new(s, BLACK.stroke_width(1))))
            .msg()?;
    }

    // Circles at the sampled times, humans first so the robot stays on top.
    let frames = sampled_frames(rec.frames.len(), rec.env.time_step, opts.every);
    let mut labels = TimeLabels::default();
    for &k in &frames {
        let f = &rec.frames[k];
        for (i, h) in f.humans.iter().enumerate() {
            let r = human_radius(rec, i);
            if view.circle((h[0], h[1]), r).is_some() {
                let c = human_colour(i);
                draw_disc(
                    &mut chart,
                    &view,
                    (h[0], h[1]),
                    r,
                    scale,
                    c.mix(0.12).filled(),
                    c.stroke_width(2),
                )?;
                if view.contains((h[0], h[1])) {
                    labels.push(i, fmt_time(f.t), (h[0], h[1]), r);
                }
            }
        }
    }
    for &k in &frames {
        let f = &rec.frames[k];
        let c = (f.robot[0], f.robot[1]);
        if view.circle(c, rec.robot_radius).is_some() {
            draw_disc(
                &mut chart,
                &view,
                c,
                rec.robot_radius,
                scale,
                ROBOT_FILL.mix(0.55).filled(),
                ROBOT_EDGE.stroke_width(2),
            )?;
            if view.contains(c) {
                labels.push(usize::MAX, fmt_time(f.t), c, rec.robot_radius);
            }
        }
    }
    if opts.time_labels {
        for (text, p, r) in labels.labels {
            let size = (r * scale * 0.8).clamp(9.0, 15.0);
            chart
                .draw_series(std::iter::once(Text::new(
                    text,
                    p,
                    tstyle(size).pos(Pos::new(HPos::Center, VPos::Center)),
                )))
                .msg()?;
        }
    }
    Ok(())
}

fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    legend: &Legend,
    opts: &TrajectoryOptions,
) -> Result<(), String> {
    let (w, h) = area.dim_in_pixel();
    let font = tstyle(17);
    let left = Pos::new(HPos::Left, VPos::Center);
    let mut y = 18 - LEGEND_ROW_H as i32;
    for row in &legend.rows {
        y += LEGEND_ROW_H as i32;
        let mut x = ((w as i32 - legend.row_width(row)) / 2).max(8);
        for k in row.clone() {
            let (kind, i, text) = &legend.entries[k];
            let c = (x + 9, y);
            match kind {
                0 => {
                    area.draw(&Circle::new(c, 9, ROBOT_FILL.mix(0.55).filled()))
                        .msg()?;
                    area.draw(&Circle::new(c, 9, ROBOT_EDGE.stroke_width(2)))
                        .msg()?;
                }
                1 => {
                    let col = human_colour(*i);
                    area.draw(&Circle::new(c, 9, col.mix(0.12).filled()))
                        .msg()?;
                    area.draw(&Circle::new(c, 9, col.stroke_width(2))).msg()?;
                }
                _ => {
                    let s: Vec<(i32, i32)> = star((c.0 as f64, c.1 as f64), 10.0)
                        .into_iter()
                        .map(|(px, py)| (px.round() as i32, (2.0 * c.1 as f64 - py).round() as i32))
                        .collect();
                    area.draw(&Polygon::new(s, GOAL_COLOUR.filled())).msg()?;
                }
            }
            area.draw(&Text::new(text.clone(), (x + 24, y), font.pos(left)))
                .msg()?;
            x += legend.widths[k];
        }
    }
    let note = if opts.time_labels {
        format!(
            "Circles: agents at their true radius every {} s, labelled with the time (s); lines: paths",
            fmt_time(opts.every)
        )
    } else {
        format!(
            "Circles: agents at their true radius every {} s; lines: paths",
            fmt_time(opts.every)
        )
    };
    area.draw(&Text::new(
        note,
        (w as i32 / 2, (h as i32 + y + 10) / 2 + 4),
        tstyle(15)
            .color(&RGBColor(70, 70, 70))
            .pos(Pos::new(HPos::Center, VPos::Center)),
    ))
    .msg()?;
    Ok(())
}

/// The time labels of the drawn circles. An agent that has not moved since its last drawn
/// circle keeps one label, the latest, instead of two written on top of each other.
#[derive(Default)]
struct TimeLabels {
    labels: Vec<(String, (f64, f64), f64)>,
    /// Per agent (`usize::MAX`: the robot), the index of its last label.
    last: std::collections::HashMap<usize, usize>,
}

impl TimeLabels {
    fn push(&mut self, agent: usize, text: String, p: (f64, f64), r: f64) {
        if let Some(&j) = self.last.get(&agent) {
            let q = self.labels[j].1;
            if (p.0 - q.0).hypot(p.1 - q.1) < 0.25 * r {
                self.labels[j] = (text, p, r);
                return;
            }
        }
        self.last.insert(agent, self.labels.len());
        self.labels.push((text, p, r));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Regression: with 5 humans an 800-pixel figure cut "Human 5" and dropped "Robot goal"
    /// off its right edge; the legend now wraps onto rows that fit.
    #[test]
    fn legend_wraps_instead_of_running_off_the_figure() {
        ensure_fonts();
        let one_panel = Legend::layout(5, 800).unwrap();
        assert_eq!(one_panel.rows.len(), 2);
        assert!(
            one_panel
                .rows
                .iter()
                .all(|r| one_panel.row_width(r) <= 800 - 16)
        );
        assert_eq!(one_panel.rows.last().unwrap().end, one_panel.entries.len());
        assert_eq!(Legend::layout(5, 1600).unwrap().rows.len(), 1);
        assert_eq!(Legend::layout(1, 800).unwrap().rows.len(), 1);
    }
}
