//! herd-report: what a results table leaves behind once its runs are finished — the table
//! (`<table>.md`, `<table>.json`, from `herd_learn::reproduce`) and its figures (learning
//! curves and test-case trajectories, drawn by `herd_viz`). `herd reproduce` and the Python
//! sweeps (`herd.sweep`) both write their reports here, so they cannot differ.
//!
//! Principal items: [`write_report`] (table and figures), [`table_figures`],
//! [`trajectories_of_runs`], [`finished_seeds`], [`ReportError`]; [`generalisation`] tests trained robots in
//! worlds they were not trained in; [`summary`] tables any finished run folders over seeds.
//!
//! `finished run folders → reproduce::table → <table>.md/json + figures/`.

#![forbid(unsafe_code)]

pub mod generalisation;
pub mod summary;

use std::path::{Path, PathBuf};

use herd_learn::LearnError;
use herd_learn::reproduce::{
    CROWDNAV_RECIPES, PPO_RECIPES, RECIPES, ReproduceOptions, Table, TableRow, read_test, run_dir,
    table, write_table,
};
use herd_sim::{CrowdEnv, Phase, SimError, run_episode};
use herd_viz::{
    TrajectoryOptions, VizError, plot_learning_curves, plot_seed_curves, plot_trajectories,
};

/// What can go wrong while reporting; every message names the file.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error(transparent)]
    Learn(#[from] LearnError),
    #[error(transparent)]
    Viz(#[from] VizError),
    #[error(transparent)]
    Sim(#[from] SimError),
    #[error("{}: {err}", path.display())]
    Io { path: PathBuf, err: std::io::Error },
    /// A run folder that cannot be reported on.
    #[error("{}: {message}", path.display())]
    Run { path: PathBuf, message: String },
}

/// The table of the finished runs in `opts.out` and its figures; returns the rows and the
/// figure files written.
pub fn write_report(opts: &ReproduceOptions) -> Result<(Vec<TableRow>, Vec<PathBuf>), ReportError> {
    let rows = table(opts)?;
    write_table(opts.table, &opts.out, &rows)?;
    let figures = table_figures(opts)?;
    Ok((rows, figures))
}

/// The table's figures from its finished seed-0 runs (into `opts.out/figures`). Table I:
/// learning curves with demonstrations (Fig. 2) and without (Figs. 3–4), trajectories of
/// RL+IL and RL+HER+CL on test case 0 (Fig. 5). The comparison: every learner's curves and
/// its trajectory on test case 0. Once a recipe has a second finished seed, each curve
/// figure also comes `-over-seeds`: every recipe's finished seeds as their mean and band.
/// The PPO table: the PPO recipes' curves (against env steps) and the value recipe's
/// (`curves-sarl-dsrnn`, against RL episodes: `herd_viz` refuses the two in one figure), and
/// each recipe's trajectory on test case 0 of its own world.
pub fn table_figures(opts: &ReproduceOptions) -> Result<Vec<PathBuf>, ReportError> {
    let dir = opts.out.join("figures");
    std::fs::create_dir_all(&dir).map_err(|err| ReportError::Io {
        path: dir.clone(),
        err,
    })?;
    let finished = |names: &mut dyn Iterator<Item = &str>| seed0_runs(&opts.out, names);
    let mut written = Vec::new();
    let mut curves = |names: &[&str], stem: &str| -> Result<(), ReportError> {
        let runs = finished(&mut names.iter().copied())?;
        if !runs.is_empty() {
            let path = dir.join(stem);
            written.extend(plot_learning_curves(&runs, &path, &Default::default())?);
        }
        let groups = finished_seeds(&opts.out, names, opts.seeds_to_table())?;
        if groups.iter().any(|g| g.1.len() > 1) {
            let path = dir.join(format!("{stem}-over-seeds"));
            written.extend(plot_seed_curves(&groups, &path, &Default::default())?);
        }
        Ok(())
    };
    let pair = match opts.table {
        Table::Table1 => {
            for (stem, demo) in [("curves-with-demo", true), ("curves-without-demo", false)] {
                let names: Vec<&str> = RECIPES
                    .iter()
                    .filter(|r| r.demo == demo)
                    .map(|r| r.name)
                    .collect();
                curves(&names, stem)?;
            }
            finished(&mut ["rl-il-demo", "rl-her-cl"].into_iter())?
        }
        Table::Crowdnav => {
            let names: Vec<&str> = CROWDNAV_RECIPES.iter().map(|r| r.name).collect();
            curves(&names, "curves")?;
            finished(&mut names.into_iter())?
        }
        Table::Ppo => {
            let (mut ppo, mut value) = (Vec::new(), Vec::new());
            for r in &PPO_RECIPES {
                if r.is_ppo()? { &mut ppo } else { &mut value }.push(r.name);
            }
            curves(&ppo, "curves")?;
            for name in value {
                curves(&[name], &format!("curves-{name}"))?;
            }
            finished(&mut PPO_RECIPES.iter().map(|r| r.name))?
        }
    };
    if !pair.is_empty() {
        written.extend(trajectories_of_runs(
            &pair,
            0,
            &dir.join("trajectories-case0"),
        )?);
    }
    Ok(written)
}

/// The finished seed-0 runs of `names` in `out`, as (recipe, folder).
pub fn seed0_runs(
    out: &Path,
    names: &mut dyn Iterator<Item = &str>,
) -> Result<Vec<(String, PathBuf)>, ReportError> {
    let names: Vec<&str> = names.collect();
    let groups = finished_seeds(out, &names, 0..1)?;
    Ok(groups
        .into_iter()
        .map(|(name, mut dirs)| (name, dirs.remove(0)))
        .collect())
}

/// The finished runs of `names` in `out` over `seeds`, one group per recipe that has any.
pub fn finished_seeds(
    out: &Path,
    names: &[&str],
    seeds: std::ops::Range<u64>,
) -> Result<Vec<(String, Vec<PathBuf>)>, ReportError> {
    let mut groups = Vec::new();
    for name in names {
        let mut dirs = Vec::new();
        for seed in seeds.clone() {
            let d = run_dir(out, name, seed);
            if read_test(&d)?.is_some() {
                dirs.push(d);
            }
        }
        if !dirs.is_empty() {
            groups.push((name.to_string(), dirs));
        }
    }
    Ok(groups)
}

/// Plays test case `case` with each run's final model and draws the episodes side by side.
pub fn trajectories_of_runs(
    runs: &[(String, PathBuf)],
    case: u64,
    stem: &Path,
) -> Result<Vec<PathBuf>, ReportError> {
    let mut panels = Vec::new();
    for (label, dir) in runs {
        let (run, mut policy) = herd_learn::load_policy(dir)?;
        let mut env = CrowdEnv::new(run.env);
        let (_, rec) = run_episode(&mut env, &mut policy, Phase::Test, case, true)?;
        panels.push((format!("{label}, test case {case}"), rec.expect("recorded")));
    }
    Ok(plot_trajectories(
        &panels,
        stem,
        &TrajectoryOptions::default(),
    )?)
}
