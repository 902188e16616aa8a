//! Learning curves (the paper's Figures 2–4): success rate, collision rate, navigation time
//! and discounted reward against training episodes, one 2×2 figure, several runs overlaid —
//! or several groups of runs (the seeds of a recipe), each as its mean and the band from its
//! lowest to its highest run ([`crate::bands`]).
//!
//! PPO runs draw the same figure against environment steps: their training curve is the
//! success rate of the episodes that ended in the last updates ([`smooth_updates`]; the log
//! has no training collision rate, navigation time or discounted reward — its `mean_return`
//! is undiscounted — so those panels show validation only), their validations
//! ([`ppo_validation_curves`]) markers as a value run's. The two kinds of run do not share
//! an x axis, so one figure draws one kind.

use std::path::{Path, PathBuf};

use herd_sim::Outcome;
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::VizError;
use crate::bands::{Spread, segments, spread, training_grid, training_grid_every, validation_grid};
use crate::data::{
    PpoLogs, PpoValRow, RunKind, RunLogs, TrainRow, UpdateRow, ValRow, load_ppo_run, load_run,
    run_kind,
};
use crate::error::OrMsg;
use crate::style::{
    FONT, GRID_BOLD, GRID_LIGHT, ensure_fonts, ensure_parent, run_colour, tstyle, with_ext,
};

/// Options of [`plot_learning_curves`].
#[derive(Clone, Debug, PartialEq)]
pub struct CurveOptions {
    /// Moving-average window over training episodes of value runs (default 200).
    pub window: usize,
    /// Moving-average window over updates of PPO runs (default 10).
    pub update_window: usize,
    /// Figure size in pixels (default 1600×1000).
    pub width: u32,
    pub height: u32,
    /// Figure title; None gives "Learning curves".
    pub title: Option<String>,
    /// At most this many points per training curve (evenly thinned; default 2000), which
    /// keeps the SVG small for long runs.
    pub max_points: usize,
}

impl Default for CurveOptions {
    fn default() -> Self {
        CurveOptions {
            window: 200,
            update_window: 10,
            width: 1600,
            height: 1000,
            title: None,
            max_points: 2000,
        }
    }
}

/// The four plotted quantities of one series, each as `(x, value)` points: x is the training
/// episode (value runs) or the environment steps (PPO runs).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Curves {
    /// Success rate (0–1).
    pub success: Vec<(f64, f64)>,
    /// Collision rate (0–1).
    pub collision: Vec<(f64, f64)>,
    /// Mean navigation time of the successful episodes (s); episodes (or validations)
    /// without a success have no point.
    pub nav_time: Vec<(f64, f64)>,
    /// Mean discounted reward.
    pub reward: Vec<(f64, f64)>,
}

/// Training curves: for each episode, the statistics of the trailing window of `window`
/// episodes ending at it (shorter at the start of the run; none before a quarter window,
/// or half the run if it is shorter). `rows` must be sorted by episode.
pub fn smooth_training(rows: &[TrainRow], window: usize) -> Curves {
    let w = window.max(1);
    let n = rows.len();
    // Prefix sums: successes, collisions, success time, reward (non-finite rewards count 0).
    let mut succ = vec![0u64; n + 1];
    let mut coll = vec![0u64; n + 1];
    let mut succ_time = vec![0.0f64; n + 1];
    let mut reward = vec![0.0f64; n + 1];
    let mut reward_n = vec![0u64; n + 1];
    for (i, r) in rows.iter().enumerate() {
        let ok = r.outcome == Outcome::ReachGoal && r.time.is_finite();
        succ[i + 1] = succ[i] + ok as u64;
        coll[i + 1] = coll[i] + (r.outcome == Outcome::Collision) as u64;
        succ_time[i + 1] = succ_time[i] + if ok { r.time } else { 0.0 };
        let fin = r.discounted_reward.is_finite();
        reward[i + 1] = reward[i] + if fin { r.discounted_reward } else { 0.0 };
        reward_n[i + 1] = reward_n[i] + fin as u64;
    }
    // The first points average fewer episodes; those of fewer than a quarter window (or half
    // the run, for short runs) are too noisy to show.
    let min_count = (w / 4).max(1).min((n / 2).max(1));
    let mut c = Curves::default();
    for (i, r) in rows.iter().enumerate() {
        let (lo, hi) = ((i + 1).saturating_sub(w), i + 1);
        if hi - lo < min_count {
            continue;
        }
        let len = (hi - lo) as f64;
        let x = r.episode as f64;
        c.success.push((x, (succ[hi] - succ[lo]) as f64 / len));
        c.collision.push((x, (coll[hi] - coll[lo]) as f64 / len));
        let ns = succ[hi] - succ[lo];
        if ns > 0 {
            c.nav_time
                .push((x, (succ_time[hi] - succ_time[lo]) / ns as f64));
        }
        let nr = reward_n[hi] - reward_n[lo];
        if nr > 0 {
            c.reward.push((x, (reward[hi] - reward[lo]) / nr as f64));
        }
    }
    c
}

/// One validation as the curves take it: its x, success and collision rates, navigation
/// time (none when no episode succeeded) and discounted reward.
struct Validation {
    x: f64,
    success: f64,
    collision: f64,
    nav_time: Option<f64>,
    reward: f64,
}

/// One point per validation, at its x; non-finite values are left out.
fn curves_of(points: impl Iterator<Item = Validation>) -> Curves {
    let mut c = Curves::default();
    let push = |to: &mut Vec<(f64, f64)>, x: f64, y: f64| {
        if y.is_finite() {
            to.push((x, y));
        }
    };
    for v in points {
        push(&mut c.success, v.x, v.success);
        push(&mut c.collision, v.x, v.collision);
        if let Some(t) = v.nav_time {
            push(&mut c.nav_time, v.x, t);
        }
        push(&mut c.reward, v.x, v.reward);
    }
    c
}

/// Validation curves: one point per validation row (non-finite values are left out).
pub fn validation_curves(rows: &[ValRow]) -> Curves {
    curves_of(rows.iter().map(|r| Validation {
        x: r.episode as f64,
        success: r.success_rate,
        collision: r.collision_rate,
        nav_time: r.nav_time,
        reward: r.discounted_reward,
    }))
}

/// A PPO run's training curve: for each update, the share of the episodes that ended in the
/// trailing window of `window` updates ending at it that reached the goal, at the update's
/// `steps` (each update's `success_rate` weighted by its `episodes`). Only the success
/// curve: `updates.csv` has no collision rate or navigation time, and its `mean_return` is
/// an undiscounted return, not the discounted reward. As [`smooth_training`], no point
/// before a quarter window (or half the run), nor for a window in which no episode ended.
/// `rows` must be sorted by update.
pub fn smooth_updates(rows: &[UpdateRow], window: usize) -> Curves {
    let w = window.max(1);
    let n = rows.len();
    // Prefix sums of the episodes that ended and of those that reached the goal.
    let mut ended = vec![0u64; n + 1];
    let mut succ = vec![0u64; n + 1];
    for (i, r) in rows.iter().enumerate() {
        let s = r.success_rate * r.episodes as f64;
        let (e, s) = if s.is_finite() {
            (r.episodes, s.round() as u64)
        } else {
            (0, 0)
        };
        ended[i + 1] = ended[i] + e;
        succ[i + 1] = succ[i] + s;
    }
    let min_count = (w / 4).max(1).min((n / 2).max(1));
    let mut c = Curves::default();
    for (i, r) in rows.iter().enumerate() {
        let (lo, hi) = ((i + 1).saturating_sub(w), i + 1);
        let episodes = ended[hi] - ended[lo];
        if hi - lo < min_count || episodes == 0 {
            continue;
        }
        let rate = (succ[hi] - succ[lo]) as f64 / episodes as f64;
        c.success.push((r.steps as f64, rate));
    }
    c
}

/// A PPO run's validation curves: one point per row of its `val.csv`, at its `steps`
/// (non-finite values are left out).
pub fn ppo_validation_curves(rows: &[PpoValRow]) -> Curves {
    curves_of(rows.iter().map(|r| Validation {
        x: r.steps as f64,
        success: r.success_rate,
        collision: r.collision_rate,
        nav_time: r.nav_time,
        reward: r.discounted_reward,
    }))
}

fn thin(points: &[(f64, f64)], max_points: usize) -> Vec<(f64, f64)> {
    let max_points = max_points.max(2);
    if points.len() <= max_points {
        return points.to_vec();
    }
    let stride = points.len().div_ceil(max_points);
    let mut out: Vec<(f64, f64)> = points.iter().step_by(stride).copied().collect();
    if let Some(&last) = points.last()
        && out.last() != Some(&last)
    {
        out.push(last);
    }
    out
}

struct Series {
    label: String,
    colour: RGBColor,
    train: Curves,
    val: Curves,
    /// A group's bands: training (with its grid step) and validation.
    bands: Option<(Spread, f64, Spread)>,
    has_val: bool,
    /// Episodes where the curriculum stage changes (in any run of the group).
    stage_changes: Vec<f64>,
}

impl Series {
    /// One run as it is, or a group of runs as its mean and band.
    fn of_group(label: &str, colour: RGBColor, runs: &[RunLogs], opts: &CurveOptions) -> Series {
        let train: Vec<Curves> = runs
            .iter()
            .map(|r| smooth_training(&r.train, opts.window))
            .collect();
        let val: Vec<Curves> = runs.iter().map(|r| validation_curves(&r.val)).collect();
        let mut stage_changes: Vec<f64> = runs
            .iter()
            .flat_map(|r| {
                r.train
                    .windows(2)
                    .filter(|w| w[0].stage != w[1].stage)
                    .map(|w| w[1].episode as f64)
            })
            .collect();
        stage_changes.sort_by(f64::total_cmp);
        stage_changes.dedup();
        let has_val = runs.iter().all(|r| !r.val.is_empty());
        let (grid, step) = training_grid(&train, opts.max_points);
        Series::of_curves(
            label,
            colour,
            (train, val),
            has_val,
            stage_changes,
            (grid, step),
        )
    }

    /// A PPO run, or a group of them, as [`Series::of_group`] (no curriculum stages).
    fn of_ppo_group(
        label: &str,
        colour: RGBColor,
        runs: &[PpoLogs],
        opts: &CurveOptions,
    ) -> Series {
        let train: Vec<Curves> = runs
            .iter()
            .map(|r| smooth_updates(&r.updates, opts.update_window))
            .collect();
        let val: Vec<Curves> = runs.iter().map(|r| ppo_validation_curves(&r.val)).collect();
        let has_val = runs.iter().all(|r| !r.val.is_empty());
        // The environment steps of one update: no grid finer than the runs' points.
        let update_steps = runs
            .iter()
            .flat_map(|r| {
                r.updates
                    .windows(2)
                    .map(|w| w[1].steps.saturating_sub(w[0].steps))
            })
            .max()
            .unwrap_or(1) as f64;
        let grid = training_grid_every(&train, opts.max_points, update_steps);
        Series::of_curves(label, colour, (train, val), has_val, Vec::new(), grid)
    }

    /// One run's curves as they are, or a group's as their mean and band (training on
    /// `grid`, with its step).
    fn of_curves(
        label: &str,
        colour: RGBColor,
        (train, val): (Vec<Curves>, Vec<Curves>),
        has_val: bool,
        stage_changes: Vec<f64>,
        (grid, step): (Vec<f64>, f64),
    ) -> Series {
        if let ([t], [v]) = (&train[..], &val[..]) {
            return Series {
                label: label.to_string(),
                colour,
                train: t.clone(),
                val: v.clone(),
                bands: None,
                has_val,
                stage_changes,
            };
        }
        let t = spread(&train, &grid, step);
        let v = spread(&val, &validation_grid(&val), 0.5);
        Series {
            label: format!("{label} ({} seeds)", train.len()),
            colour,
            train: t.mean.clone(),
            val: v.mean.clone(),
            bands: Some((t, step, v)),
            has_val,
            stage_changes,
        }
    }
}

#[derive(Clone, Copy)]
enum Quantity {
    Success,
    Collision,
    NavTime,
    Reward,
}

impl Quantity {
    fn title(self) -> &'static str {
        match self {
            Quantity::Success => "Success rate",
            Quantity::Collision => "Collision rate",
            Quantity::NavTime => "Navigation time of successful episodes",
            Quantity::Reward => "Discounted reward",
        }
    }
    fn y_desc(self) -> &'static str {
        match self {
            Quantity::Success => "success rate (fraction of episodes)",
            Quantity::Collision => "collision rate (fraction of episodes)",
            Quantity::NavTime => "navigation time (s)",
            Quantity::Reward => "discounted reward (per episode)",
        }
    }
    fn pick(self, c: &Curves) -> &[(f64, f64)] {
        match self {
            Quantity::Success => &c.success,
            Quantity::Collision => &c.collision,
            Quantity::NavTime => &c.nav_time,
            Quantity::Reward => &c.reward,
        }
    }
    /// The range always shown (data may widen it).
    fn base_range(self) -> Option<(f64, f64)> {
        match self {
            Quantity::Success | Quantity::Collision => Some((0.0, 1.0)),
            Quantity::NavTime => Some((0.0, 1.0)),
            Quantity::Reward => None,
        }
    }
}

fn decimals(span: f64) -> usize {
    if span >= 20.0 {
        0
    } else if span >= 2.0 {
        1
    } else if span >= 0.2 {
        2
    } else {
        3
    }
}

/// Plots the learning curves of `runs` (label, run folder holding `train.csv` and optionally
/// `val.csv`) into `<out_stem>.png` and `<out_stem>.svg`; returns both paths.
///
/// Training curves are moving averages over `opts.window` episodes (see
/// [`smooth_training`]); validations are markers joined by a line of the run's colour.
///
/// PPO run folders (`updates.csv`) are drawn against environment steps, their training
/// success rate over `opts.update_window` updates ([`smooth_updates`]). The runs must all be
/// value runs or all PPO runs (a [`VizError::Input`] names them otherwise); a folder that is
/// neither is a [`VizError::Run`].
pub fn plot_learning_curves(
    runs: &[(String, PathBuf)],
    out_stem: &Path,
    opts: &CurveOptions,
) -> Result<Vec<PathBuf>, VizError> {
    let groups: Vec<(String, Vec<PathBuf>)> = runs
        .iter()
        .map(|(label, dir)| (label.clone(), vec![dir.clone()]))
        .collect();
    plot_seed_curves(&groups, out_stem, opts)
}

/// Like [`plot_learning_curves`], one series per group of runs (label, run folders): a
/// group of one run is drawn as that run, a larger group as the mean of its runs with a
/// shaded band from the lowest to the highest run (training) and a bar over the same range
/// at each validation (see [`crate::bands`]).
pub fn plot_seed_curves(
    groups: &[(String, Vec<PathBuf>)],
    out_stem: &Path,
    opts: &CurveOptions,
) -> Result<Vec<PathBuf>, VizError> {
    let png = with_ext(out_stem, "png");
    let svg = with_ext(out_stem, "svg");
    if groups.is_empty() || groups.iter().any(|g| g.1.is_empty()) {
        return Err(VizError::input(
            &png,
            "no training runs given (or a group without runs)",
        ));
    }
    if opts.width < 400 || opts.height < 300 {
        return Err(VizError::input(
            &png,
            format!(
                "figure size {}×{} px is too small (at least 400×300)",
                opts.width, opts.height
            ),
        ));
    }
    let kind = figure_kind(groups, &png)?;
    let mut series = Vec::new();
    for (i, (label, dirs)) in groups.iter().enumerate() {
        series.push(match kind {
            RunKind::Value => {
                let logs: Vec<RunLogs> = dirs
                    .iter()
                    .map(|dir| load_run(label, dir))
                    .collect::<Result<_, _>>()?;
                Series::of_group(label, run_colour(i), &logs, opts)
            }
            RunKind::Ppo => {
                let logs: Vec<PpoLogs> = dirs
                    .iter()
                    .map(|dir| load_ppo_run(label, dir))
                    .collect::<Result<_, _>>()?;
                Series::of_ppo_group(label, run_colour(i), &logs, opts)
            }
        });
    }
    ensure_fonts();
    ensure_parent(&png)?;
    {
        let root = BitMapBackend::new(&png, (opts.width, opts.height)).into_drawing_area();
        draw_figure(&root, &series, kind, opts)
            .and_then(|_| root.present().msg())
            .map_err(|message| VizError::Draw {
                path: png.clone(),
                message,
            })?;
    }
    {
        let root = SVGBackend::new(&svg, (opts.width, opts.height)).into_drawing_area();
        draw_figure(&root, &series, kind, opts)
            .and_then(|_| root.present().msg())
            .map_err(|message| VizError::Draw {
                path: svg.clone(),
                message,
            })?;
    }
    Ok(vec![png, svg])
}

/// The one kind of run of all `groups`' folders (their x axes differ); value and PPO runs
/// together are an error naming both and the fix, a folder of neither one naming it.
fn figure_kind(groups: &[(String, Vec<PathBuf>)], png: &Path) -> Result<RunKind, VizError> {
    let mut value = Vec::new();
    let mut ppo = Vec::new();
    for dir in groups.iter().flat_map(|g| &g.1) {
        match run_kind(dir)? {
            RunKind::Value => value.push(dir.display().to_string()),
            RunKind::Ppo => ppo.push(dir.display().to_string()),
        }
    }
    match (value.is_empty(), ppo.is_empty()) {
        (_, true) => Ok(RunKind::Value),
        (true, false) => Ok(RunKind::Ppo),
        (false, false) => Err(VizError::input(
            png,
            format!(
                "cannot draw value runs ({}) and PPO runs ({}) in one figure: value runs are \
                 plotted against training episodes, PPO runs against environment steps; plot \
                 them separately, one figure for each kind",
                value.join(", "),
                ppo.join(", ")
            ),
        )),
    }
}

/// The x axis of a figure of `kind` runs: its description and its tick labels.
fn x_axis(kind: RunKind) -> (&'static str, fn(&f64) -> String) {
    match kind {
        RunKind::Value => ("training episode", |x| format!("{x:.0}")),
        RunKind::Ppo => ("environment steps (all worlds)", steps_label),
    }
}

/// A tick of environment steps: `0`, `500k`, `1.5M`.
fn steps_label(x: &f64) -> String {
    let short = |v: f64, unit: &str| {
        let t = format!("{v:.2}");
        format!("{}{unit}", t.trim_end_matches('0').trim_end_matches('.'))
    };
    match x.abs() {
        a if a >= 1e6 => short(x / 1e6, "M"),
        a if a >= 1e3 => short(x / 1e3, "k"),
        _ => format!("{x:.0}"),
    }
}

/// The figure's subtitle: what its lines and markers are.
fn subtitle(series: &[Series], kind: RunKind, opts: &CurveOptions) -> String {
    let mut subtitle = match kind {
        RunKind::Value => format!(
            "lines: training, moving average over {} episodes; markers: validation",
            opts.window.max(1)
        ),
        RunKind::Ppo => format!(
            "line: training success rate of the episodes ended in the last {} updates; \
             markers: validation (collision rate, navigation time, discounted reward: \
             validation only)",
            opts.update_window.max(1)
        ),
    };
    if series.iter().any(|s| s.bands.is_some()) {
        subtitle.push_str("; over seeds: their mean, shaded from the lowest to the highest");
    }
    if series.iter().any(|s| !s.stage_changes.is_empty()) {
        subtitle.push_str("; thin vertical lines: curriculum stage change");
    }
    subtitle
}

fn draw_figure<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    series: &[Series],
    kind: RunKind,
    opts: &CurveOptions,
) -> Result<(), String> {
    root.fill(&WHITE).msg()?;
    let (w, _) = root.dim_in_pixel();
    let title_font = tstyle(28);
    let legend_font = tstyle(18);

    // Legend entries: (text, colour, is validation).
    let mut entries: Vec<(String, RGBColor, bool)> = Vec::new();
    for s in series {
        entries.push((s.label.clone(), s.colour, false));
        if s.has_val {
            entries.push((format!("{} (val)", s.label), s.colour, true));
        }
    }
    // Lay the entries out in rows.
    const SAMPLE: i32 = 46;
    let mut rows: Vec<Vec<(i32, usize)>> = vec![Vec::new()];
    let mut x = 0i32;
    let mut widths = Vec::new();
    for (i, (text, _, _)) in entries.iter().enumerate() {
        let tw = root.estimate_text_size(text, &legend_font).msg()?.0 as i32;
        let ew = SAMPLE + 8 + tw + 32;
        if x > 0 && x + ew > w as i32 - 40 {
            rows.push(Vec::new());
            x = 0;
        }
        rows.last_mut().expect("a row").push((x, i));
        widths.push(ew);
        x += ew;
    }
    let title_h = 44;
    let row_h = 28;
    let subtitle_h = 24;
    let header_h = title_h + subtitle_h + rows.len() as u32 * row_h + 8;

    let (header, body) = root.split_vertically(header_h);
    let title = opts
        .title
        .clone()
        .unwrap_or_else(|| "Learning curves".into());
    let centre = Pos::new(HPos::Center, VPos::Center);
    header
        .draw(&Text::new(
            title,
            (w as i32 / 2, title_h as i32 / 2 + 4),
            title_font.pos(centre),
        ))
        .msg()?;
    header
        .draw(&Text::new(
            subtitle(series, kind, opts),
            (w as i32 / 2, title_h as i32 + subtitle_h as i32 / 2 - 2),
            tstyle(16).color(&RGBColor(80, 80, 80)).pos(centre),
        ))
        .msg()?;
    for (r, row) in rows.iter().enumerate() {
        let total: i32 = row.iter().map(|&(_, i)| widths[i]).sum();
        let x0 = (w as i32 - total) / 2;
        let y = (title_h + subtitle_h + r as u32 * row_h) as i32 + row_h as i32 / 2;
        for &(dx, i) in row {
            let (text, colour, is_val) = &entries[i];
            let x = x0 + dx;
            if *is_val {
                header
                    .draw(&PathElement::new(
                        vec![(x, y), (x + SAMPLE, y)],
                        colour.stroke_width(1),
                    ))
                    .msg()?;
                for mx in [x + 8, x + SAMPLE - 8] {
                    header
                        .draw(&Circle::new((mx, y), 5, colour.filled()))
                        .msg()?;
                }
            } else {
                header
                    .draw(&PathElement::new(
                        vec![(x, y), (x + SAMPLE, y)],
                        colour.stroke_width(3),
                    ))
                    .msg()?;
            }
            header
                .draw(&Text::new(
                    text.clone(),
                    (x + SAMPLE + 8, y),
                    legend_font.pos(Pos::new(HPos::Left, VPos::Center)),
                ))
                .msg()?;
        }
    }

    let x_max = series
        .iter()
        .flat_map(|s| {
            [
                &s.train.success,
                &s.train.reward,
                &s.val.success,
                &s.val.reward,
            ]
        })
        .flat_map(|v| v.iter().map(|p| p.0))
        .fold(1.0f64, f64::max);
    let panels = body.split_evenly((2, 2));
    let quantities = [
        Quantity::Success,
        Quantity::Collision,
        Quantity::NavTime,
        Quantity::Reward,
    ];
    for (area, q) in panels.iter().zip(quantities) {
        draw_panel(area, series, q, (x_max, kind), opts)?;
    }
    Ok(())
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    series: &[Series],
    q: Quantity,
    (x_max, kind): (f64, RunKind),
    opts: &CurveOptions,
) -> Result<(), String> {
    let (x_desc, x_label) = x_axis(kind);
    let (mut lo, mut hi) = q.base_range().unwrap_or((f64::INFINITY, f64::NEG_INFINITY));
    for s in series {
        let mut all: Vec<&Curves> = vec![&s.train, &s.val];
        if let Some((t, _, v)) = &s.bands {
            all.extend([&t.lo, &t.hi, &v.lo, &v.hi]);
        }
        for &(_, y) in all.into_iter().flat_map(|c| q.pick(c)) {
            lo = lo.min(y);
            hi = hi.max(y);
        }
    }
    if !(lo.is_finite() && hi.is_finite()) {
        (lo, hi) = (0.0, 1.0);
    }
    if hi - lo < 1e-9 {
        (lo, hi) = (lo - 0.1, hi + 0.1);
    }
    let pad = (hi - lo) * 0.04;
    let (y0, y1) = (lo - pad, hi + pad);
    let x1 = x_max * 1.02;
    let y_dec = decimals(y1 - y0);

    let mut chart = ChartBuilder::on(area)
        .caption(q.title(), (FONT, 22))
        .margin(12)
        .margin_right(28)
        .x_label_area_size(52)
        .y_label_area_size(78)
        .build_cartesian_2d(0.0..x1, y0..y1)
        .msg()?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(q.y_desc())
        .axis_desc_style((FONT, 18))
        .label_style((FONT, 15))
        .light_line_style(GRID_LIGHT)
        .bold_line_style(GRID_BOLD)
        .x_label_formatter(&x_label)
        .y_label_formatter(&|y| format!("{y:.y_dec$}"))
        .x_labels(8)
        .y_labels(8)
        .draw()
        .msg()?;
    for s in series {
        if let Some(bands) = &s.bands {
            draw_bands(&mut chart, s.colour, q, bands)?;
        }
    }
    for s in series {
        for &x in &s.stage_changes {
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(x, y0), (x, y1)],
                    s.colour.mix(0.6).stroke_width(1),
                )))
                .msg()?;
        }
        let train = thin(q.pick(&s.train), opts.max_points);
        if !train.is_empty() {
            chart
                .draw_series(LineSeries::new(train, s.colour.stroke_width(2)))
                .msg()?;
        }
        let val = q.pick(&s.val).to_vec();
        if !val.is_empty() {
            chart
                .draw_series(LineSeries::new(val.clone(), s.colour.stroke_width(1)))
                .msg()?;
            chart
                .draw_series(val.iter().map(|&p| Circle::new(p, 4, s.colour.filled())))
                .msg()?;
            chart
                .draw_series(
                    val.iter()
                        .map(|&p| Circle::new(p, 4, WHITE.stroke_width(1))),
                )
                .msg()?;
        }
    }
    Ok(())
}

/// A group's band: a shaded area under its training mean, a bar at each validation.
fn draw_bands<DB: DrawingBackend>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    colour: RGBColor,
    q: Quantity,
    (train, step, val): &(Spread, f64, Spread),
) -> Result<(), String> {
    for seg in segments(q.pick(&train.lo), q.pick(&train.hi), 1.5 * step) {
        let mut outline: Vec<(f64, f64)> = seg.iter().map(|p| (p.0, p.1)).collect();
        outline.extend(seg.iter().rev().map(|p| (p.0, p.2)));
        chart
            .draw_series(std::iter::once(Polygon::new(
                outline,
                colour.mix(0.18).filled(),
            )))
            .msg()?;
    }
    for (l, h) in q.pick(&val.lo).iter().zip(q.pick(&val.hi)) {
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![*l, (h.0, h.1)],
                colour.mix(0.7).stroke_width(2),
            )))
            .msg()?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(episode: u64, outcome: Outcome, time: f64, reward: f64) -> TrainRow {
        TrainRow {
            episode,
            stage: 1,
            stage_episode: episode,
            humans: 1,
            epsilon: 0.5,
            outcome,
            steps: 10,
            time,
            discounted_reward: reward,
            loss: None,
        }
    }

    #[test]
    fn moving_average_over_a_trailing_window() {
        let rows = vec![
            row(0, Outcome::ReachGoal, 10.0, 1.0),
            row(1, Outcome::Collision, 3.0, -0.25),
            row(2, Outcome::Timeout, 25.0, 0.0),
            row(3, Outcome::ReachGoal, 12.0, 0.5),
        ];
        let c = smooth_training(&rows, 2);
        assert_eq!(
            c.success,
            vec![(0.0, 1.0), (1.0, 0.5), (2.0, 0.0), (3.0, 0.5)]
        );
        assert_eq!(
            c.collision,
            vec![(0.0, 0.0), (1.0, 0.5), (2.0, 0.5), (3.0, 0.0)]
        );
        // No success in the window of episodes 1–2: no point.
        assert_eq!(c.nav_time, vec![(0.0, 10.0), (1.0, 10.0), (3.0, 12.0)]);
        assert_eq!(c.reward[1], (1.0, 0.375));
        assert_eq!(c.reward[3], (3.0, 0.25));
        let thinned = thin(&c.success, 2);
        assert_eq!(thinned.first(), Some(&(0.0, 1.0)));
        assert_eq!(thinned.last(), Some(&(3.0, 0.5)));
    }
}
