//! `herd reproduce`: a results table over seeds (the paper's Table I, or the SARL paper's
//! comparison of CrowdNav's family with `--table crowdnav`).

use std::path::PathBuf;

use clap::Args;
use herd_learn::reproduce::{ReproduceOptions, RunEvent, Table, markdown_of, reproduce};
use herd_learn::trainer::Progress;

use crate::progress;

#[derive(Args, Debug)]
pub struct ReproduceArgs {
    /// Which table: `table1` (the paper's) or `crowdnav` (the SARL paper's comparison:
    /// ORCA, CADRL, LSTM-RL, SARL, OM-SARL, and SARL with a unicycle robot).
    #[arg(long, default_value = "table1")]
    pub table: Table,
    /// Seeds per recipe (seed 0, 1, …).
    #[arg(long, default_value_t = 3)]
    pub seeds: u64,
    /// RL episodes per stage [default: the paper's 10,000].
    #[arg(long)]
    pub episodes: Option<u64>,
    /// Folder of the runs and of <table>.md / <table>.json [default: runs/<table>].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Only these recipes, comma-separated (table1: rl-demo, rl-il-demo, rl-her-demo, rl,
    /// rl-rs, rl-her-cl; crowdnav: cadrl, lstm-rl, sarl, om-sarl, sarl-unicycle).
    #[arg(long, value_delimiter = ',')]
    pub only: Vec<String>,
    /// Override a configuration field of every run (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// Train only seed K of each recipe (one cell: what one worker of a cluster runs); the
    /// table covers every finished seed below max(--seeds, K + 1).
    #[arg(long, value_name = "K")]
    pub seed: Option<u64>,
}

pub fn run(args: ReproduceArgs) -> anyhow::Result<()> {
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("runs").join(args.table.stem()));
    let opts = ReproduceOptions {
        table: args.table,
        seeds: args.seeds,
        episodes: args.episodes,
        out: out.clone(),
        only: args.only.clone(),
        sets: args.sets.clone(),
        seed: args.seed,
    };
    let mut bar: Option<indicatif::ProgressBar> = None;
    let mut on_event = |e: RunEvent| match e {
        RunEvent::Skipped { dir } => eprintln!("{}: finished, skipped", dir.display()),
        RunEvent::Started { dir, resumed } => {
            eprintln!(
                "{}: {}",
                dir.display(),
                if resumed { "resuming" } else { "starting" }
            );
            bar = Some(progress::bar(0, &dir.display().to_string()));
        }
        RunEvent::Progress { progress: p, .. } => {
            if let (
                Some(b),
                Progress::Episode {
                    stage,
                    stage_episode,
                    episodes,
                    recent_success,
                    ..
                },
            ) = (&bar, p)
            {
                b.set_length(*episodes);
                b.set_position(stage_episode + 1);
                b.set_message(format!(
                    "stage {} success(100) {recent_success:.2}",
                    stage + 1
                ));
            }
        }
        RunEvent::Finished { dir, report } => {
            if let Some(b) = bar.take() {
                b.finish_and_clear();
            }
            eprintln!(
                "{}: success {:.3} collision {:.3} in {:.0} s",
                dir.display(),
                report.metrics.success_rate,
                report.metrics.collision_rate,
                report.run_wall_seconds
            );
        }
    };
    let rows = reproduce(&opts, &mut on_event)?;
    match opts.table {
        Table::Table1 => figures(&opts)?,
        Table::Crowdnav => figures_crowdnav(&opts)?,
    }
    print!("{}", markdown_of(opts.table, &rows));
    let stem = opts.table.stem();
    eprintln!(
        "wrote {} and {}",
        out.join(format!("{stem}.md")).display(),
        out.join(format!("{stem}.json")).display()
    );
    Ok(())
}

/// The paper's figures from the seed-0 runs that are finished: learning curves of the rows
/// with demonstrations (Fig. 2) and without (Figs. 3–4), and trajectories of RL+IL and
/// RL+HER+CL on one test case (Fig. 5).
fn figures(opts: &ReproduceOptions) -> anyhow::Result<()> {
    use herd_learn::reproduce::RECIPES;
    let dir = opts.out.join("figures");
    std::fs::create_dir_all(&dir)?;
    let finished = |name: &str| finished_seed0(opts, name);
    for (stem, demo) in [("curves-with-demo", true), ("curves-without-demo", false)] {
        let mut runs = Vec::new();
        for r in RECIPES.iter().filter(|r| r.demo == demo) {
            if let Some(run) = finished(r.name)? {
                runs.push(run);
            }
        }
        if !runs.is_empty() {
            for p in herd_viz::plot_learning_curves(&runs, &dir.join(stem), &Default::default())? {
                eprintln!("wrote {}", p.display());
            }
        }
    }
    let mut pair = Vec::new();
    for name in ["rl-il-demo", "rl-her-cl"] {
        if let Some(run) = finished(name)? {
            pair.push(run);
        }
    }
    if !pair.is_empty() {
        let stem = dir.join("trajectories-case0");
        for p in crate::figures::trajectories_of_runs(&pair, 0, &stem)? {
            eprintln!("wrote {}", p.display());
        }
    }
    Ok(())
}

/// The seed-0 run of `name` as (label, folder), if it is finished.
fn finished_seed0(
    opts: &ReproduceOptions,
    name: &str,
) -> anyhow::Result<Option<(String, PathBuf)>> {
    use herd_learn::reproduce::{read_test, run_dir};
    let d = run_dir(&opts.out, name, 0);
    Ok(read_test(&d)?.map(|_| (name.to_string(), d)))
}

/// The comparison's figures from the finished seed-0 runs: the learners' learning curves
/// and every learner's trajectory on test case 0.
fn figures_crowdnav(opts: &ReproduceOptions) -> anyhow::Result<()> {
    use herd_learn::reproduce::CROWDNAV_RECIPES;
    let dir = opts.out.join("figures");
    std::fs::create_dir_all(&dir)?;
    let mut runs = Vec::new();
    for r in &CROWDNAV_RECIPES {
        if let Some(run) = finished_seed0(opts, r.name)? {
            runs.push(run);
        }
    }
    if runs.is_empty() {
        return Ok(());
    }
    for p in herd_viz::plot_learning_curves(&runs, &dir.join("curves"), &Default::default())? {
        eprintln!("wrote {}", p.display());
    }
    let stem = dir.join("trajectories-case0");
    for p in crate::figures::trajectories_of_runs(&runs, 0, &stem)? {
        eprintln!("wrote {}", p.display());
    }
    Ok(())
}
