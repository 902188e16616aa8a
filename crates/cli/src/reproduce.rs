//! `herd reproduce`: a results table over seeds (the paper's Table I, the SARL paper's
//! comparison of CrowdNav's family with `--table crowdnav`, or the policy-gradient
//! benchmarks of `configs/ppo/` with `--table ppo`). Ctrl-C stops the run in
//! progress with a checkpoint, as in `herd train` (exit 130; the same command resumes), and
//! when stderr is not a terminal progress is plain lines.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use herd_learn::reproduce::{
    ReproduceOptions, Reproduced, RunEvent, Table, markdown_of, reproduce,
};
use herd_learn::trainer::Progress;

use crate::interrupt::{self, STOP, STOPPED};
use crate::progress;

#[derive(Args, Debug)]
pub struct ReproduceArgs {
    /// Which table: `table1` (the paper's), `crowdnav` (the SARL paper's comparison:
    /// ORCA, CADRL, LSTM-RL, SARL, OM-SARL, and SARL with a unicycle robot) or `ppo` (the
    /// PPO benchmarks of configs/ppo/: PPO in the paper's world, DS-RNN, CrowdNav++, HEIGHT,
    /// and SARL in DS-RNN's world).
    #[arg(long, default_value = "table1")]
    pub table: Table,
    /// Seeds per recipe (seed 0, 1, …).
    #[arg(long, default_value_t = 3)]
    pub seeds: u64,
    /// RL episodes per stage of the value learner [default: the paper's 10,000]; refused
    /// with a PPO recipe selected (its budget is env steps: --set train.total_steps=N).
    #[arg(long)]
    pub episodes: Option<u64>,
    /// Folder of the runs and of TABLE.md / TABLE.json [default: runs/TABLE].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Only these recipes, comma-separated (table1: rl-demo, rl-il-demo, rl-her-demo, rl,
    /// rl-rs, rl-her-cl; crowdnav: cadrl, lstm-rl, sarl, om-sarl, sarl-unicycle; ppo: paper,
    /// dsrnn, crowdnav-pp, height, sarl-dsrnn).
    #[arg(long, value_delimiter = ',')]
    pub only: Vec<String>,
    /// Override a configuration field of every run (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// Train only seed K of each recipe (one cell: what one worker of a cluster runs); the
    /// table covers every finished seed below max(--seeds, K + 1).
    #[arg(long, value_name = "K")]
    pub seed: Option<u64>,
    /// Also test every finished seed-0 model (and ORCA) in worlds it was not trained in,
    /// into generalisation.md / generalisation.json (see `herd generalise`).
    #[arg(long)]
    pub generalisation: bool,
    #[command(flatten)]
    pub progress: progress::ProgressArgs,
}

/// A run's progress on its bar: a value run's episodes of the stage, a PPO run's updates.
fn show(b: &indicatif::ProgressBar, p: &Progress) {
    match p {
        Progress::Episode {
            stage,
            stage_episode,
            episodes,
            recent_success,
            ..
        } => {
            b.set_length(*episodes);
            b.set_position(stage_episode + 1);
            b.set_message(format!(
                "stage {} success(100) {recent_success:.2}",
                stage + 1
            ));
        }
        Progress::Update {
            update, updates, ..
        } => {
            b.set_length(*updates);
            b.set_position(update + 1);
            b.set_message("PPO updates");
        }
        _ => {}
    }
}

/// Trains, tables and draws: exit status 0 when the table is written, [`STOPPED`] when a
/// Ctrl-C stopped a run (with its checkpoint).
pub fn run(args: ReproduceArgs) -> anyhow::Result<ExitCode> {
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
    let mut lines = args.progress.lines()?;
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
            if let Some(lines) = lines.as_mut() {
                lines.print(p, None);
            } else if let Some(b) = &bar {
                show(b, p);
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
    interrupt::catch()?;
    let rows = match reproduce(&opts, &mut on_event, Some(&STOP))? {
        Reproduced::Table(rows) => rows,
        Reproduced::Stopped { dir, episodes } => {
            eprintln!(
                "{}: stopped after {episodes} RL episodes (PPO: updates), with a checkpoint; \
                 the same `herd reproduce` command resumes it",
                dir.display()
            );
            return Ok(ExitCode::from(STOPPED));
        }
    };
    for p in herd_report::table_figures(&opts)? {
        eprintln!("wrote {}", p.display());
    }
    if args.generalisation {
        let names = &mut opts.table.recipes().iter().map(|r| r.name);
        let runs = herd_report::seed0_runs(&opts.out, names)?;
        crate::generalise::write(&runs, &opts.out, 500)?;
    }
    print!("{}", markdown_of(opts.table, &rows));
    let stem = opts.table.stem();
    eprintln!(
        "wrote {} and {}",
        out.join(format!("{stem}.md")).display(),
        out.join(format!("{stem}.json")).display()
    );
    Ok(ExitCode::SUCCESS)
}
