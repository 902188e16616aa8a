//! `herd plot` and `herd render`.

use std::path::PathBuf;

use clap::Args;
use herd_sim::EpisodeRecord;
use herd_viz::{
    CurveOptions, RenderOptions, group_by_seed, label_runs, plot_learning_curves, plot_seed_curves,
    render_gif,
};

#[derive(Args, Debug)]
pub struct PlotArgs {
    /// Run folders of `herd train`, overlaid: value runs (train.csv, val.csv) against
    /// training episodes, or PPO runs (updates.csv, val.csv) against environment steps —
    /// one kind per figure.
    #[arg(required = true)]
    pub runs: Vec<PathBuf>,
    /// Output stem: writes OUT.png and OUT.svg (and OUT-caseK.png/.svg for
    /// --case).
    #[arg(long, default_value = "curves")]
    pub out: PathBuf,
    /// Smoothing window of the training curves: episodes of value runs (default 200),
    /// updates of PPO runs (default 10).
    #[arg(long)]
    pub window: Option<usize>,
    /// Also draw each run's trajectory on this test case, side by side (needs finished
    /// runs with a model).
    #[arg(long)]
    pub case: Option<u64>,
    /// Draw the seeds of a recipe (folders named RECIPE-seedK, as `herd reproduce`
    /// writes them) as one curve, their mean, shaded from the lowest to the highest seed.
    #[arg(long)]
    pub over_seeds: bool,
}

pub fn run_plot(args: PlotArgs) -> anyhow::Result<()> {
    let runs = label_runs(&args.runs);
    let defaults = CurveOptions::default();
    let opts = CurveOptions {
        window: args.window.unwrap_or(defaults.window),
        update_window: args.window.unwrap_or(defaults.update_window),
        ..defaults
    };
    let written = if args.over_seeds {
        plot_seed_curves(&group_by_seed(&runs), &args.out, &opts)?
    } else {
        plot_learning_curves(&runs, &args.out, &opts)?
    };
    for p in written {
        eprintln!("wrote {}", p.display());
    }
    if let Some(case) = args.case {
        let stem = PathBuf::from(format!("{}-case{case}", args.out.display()));
        for p in herd_report::trajectories_of_runs(&runs, case, &stem)? {
            eprintln!("wrote {}", p.display());
        }
    }
    Ok(())
}

#[derive(Args, Debug)]
pub struct RenderArgs {
    /// An episode record (JSON) written by --record or --failures.
    pub record: PathBuf,
    /// The animated GIF to write.
    #[arg(long)]
    pub gif: PathBuf,
    /// Milliseconds per frame (250 = real time at dt = 0.25 s).
    #[arg(long, default_value_t = 250)]
    pub frame_ms: u32,
    /// Draw the lidar's rays (records of worlds with a lidar).
    #[arg(long)]
    pub lidar_rays: bool,
}

pub fn run_render(args: RenderArgs) -> anyhow::Result<()> {
    let rec = EpisodeRecord::load(&args.record)?;
    let opts = RenderOptions {
        frame_delay_ms: args.frame_ms,
        lidar_rays: args.lidar_rays,
        ..RenderOptions::default()
    };
    let s = render_gif(&rec, &args.gif, &opts)?;
    eprintln!(
        "wrote {} ({} frames, {}×{})",
        args.gif.display(),
        s.frames,
        s.width,
        s.height
    );
    Ok(())
}
