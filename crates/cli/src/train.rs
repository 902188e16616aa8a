//! `herd train` and `herd test`.
//!
//! Ctrl-C (SIGINT) or SIGTERM stops a training run at the end of the RL episode in progress,
//! after a checkpoint ([`crate::interrupt`]): `--resume` continues it with the same bytes as a
//! run that never stopped, and the exit status of a run stopped so is 130. When stderr is not
//! a terminal, progress is plain lines ([`progress::Lines`]) instead of a bar.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::Args;
use herd_learn::{Learning, Progress, RunConfig, TrainEnd, TrainOptions, load_policy_with, train};

use crate::interrupt::{self, STOP, STOPPED};
use crate::progress;
use crate::world::{OutputArgs, WorldArgs, run_cases};

#[derive(Args, Debug)]
pub struct TrainArgs {
    /// The run's TOML configuration (see configs/; an empty file gives SPEC's defaults).
    pub config: PathBuf,
    /// The run folder [default: runs/CONFIG_NAME, the config file's name without .toml].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Continue the run in --out from its last checkpoint.
    #[arg(long)]
    pub resume: bool,
    /// Shorten the recipe (fewer episodes and demonstrations, same code path).
    #[arg(long)]
    pub quick: bool,
    /// Override a configuration field: --set train.episodes=200 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    #[command(flatten)]
    pub progress: progress::ProgressArgs,
}

/// The resolved configuration of a `herd train` call.
pub fn resolve(args: &TrainArgs) -> anyhow::Result<RunConfig> {
    let mut cfg = RunConfig::load(&args.config, &args.sets)?;
    if args.quick {
        cfg = cfg.quick();
    }
    Ok(cfg)
}

/// Trains (or resumes) a run: exit status 0 when finished, [`STOPPED`] when interrupted.
pub fn run_train(args: TrainArgs) -> anyhow::Result<ExitCode> {
    let cfg = resolve(&args)?;
    let out = args.out.clone().unwrap_or_else(|| {
        let stem = args
            .config
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "run".into());
        PathBuf::from("runs").join(stem)
    });
    // A resume creates nothing: a folder without a run is refused as it is.
    if !args.resume {
        std::fs::create_dir_all(&out)
            .with_context(|| format!("cannot create {}", out.display()))?;
    }
    // The bar counts RL episodes of every stage, or PPO updates.
    let total = match &cfg.train {
        Learning::Value(t) => t.episodes * cfg.stages().len() as u64,
        Learning::Ppo(p) => p.updates(),
    };
    let bar = progress::bar(total, "train");
    let mut lines = args.progress.lines()?;
    let mut on_progress = |p: &Progress| match lines.as_mut() {
        None => show_on_bar(&bar, p),
        Some(lines) => lines.print(p, Some(total)),
    };
    interrupt::catch()?;
    let end = train(
        &cfg,
        &out,
        TrainOptions {
            resume: args.resume,
            progress: Some(&mut on_progress),
            stop: Some(&STOP),
        },
    )?;
    bar.finish_and_clear();
    Ok(report_end(&args, &out, end, cfg.train.algorithm()))
}

/// Says how a run ended (the test's metrics, or how to resume) and gives its exit status.
fn report_end(args: &TrainArgs, out: &std::path::Path, end: TrainEnd, algorithm: &str) -> ExitCode {
    match end {
        TrainEnd::Finished { test, wall_seconds } => {
            println!(
                "{}: test success {:.3} collision {:.3} timeout {:.3} time {} reward {:.4} ({:.0} s)",
                out.display(),
                test.success_rate,
                test.collision_rate,
                test.timeout_rate,
                test.nav_time
                    .map_or("—".to_string(), |t| format!("{t:.2} s")),
                test.discounted_reward,
                wall_seconds
            );
            ExitCode::SUCCESS
        }
        TrainEnd::Stopped { episodes } => {
            let units = if algorithm == "ppo" {
                "updates"
            } else {
                "RL episodes"
            };
            eprintln!(
                "{}: stopped after {episodes} {units}, with a checkpoint; continue with \
                 `herd train {} --out {} --resume` (and the same --set and --quick)",
                out.display(),
                args.config.display(),
                out.display()
            );
            ExitCode::from(STOPPED)
        }
    }
}

/// Shows a training event on the terminal's progress bar.
fn show_on_bar(bar: &indicatif::ProgressBar, p: &Progress) {
    match p {
        Progress::Init { stage, done, total } => {
            bar.set_message(format!("stage {} memory {done}/{total}", stage + 1));
        }
        Progress::Imitation { stage, epoch, loss } => {
            bar.set_message(format!(
                "stage {} IL epoch {} loss {loss:.5}",
                stage + 1,
                epoch + 1
            ));
        }
        Progress::Episode {
            stage,
            done,
            epsilon,
            recent_success,
            ..
        } => {
            bar.set_position(*done);
            bar.set_message(format!(
                "stage {} ε {epsilon:.3} success(100) {recent_success:.2}",
                stage + 1
            ));
        }
        Progress::Update {
            update,
            success_rate,
            ..
        } => {
            bar.set_position(update + 1);
            bar.set_message(format!("update success {success_rate:.2}"));
        }
        Progress::Validation { .. } | Progress::UpdateValidation { .. } => {
            bar.println(progress::line(p))
        }
        Progress::Testing => bar.set_message("testing".to_string()),
    }
}

#[derive(Args, Debug)]
pub struct TestArgs {
    /// A finished run folder of `herd train` (its config.toml and model.safetensors).
    #[arg(long)]
    pub model: PathBuf,
    /// Test with another value of an env.* or policy.* field of the run's config (repeatable;
    /// e.g. policy.lookahead_reward=sparse, env.reward.discomfort_scale=paper). A PPO run
    /// has no `[policy]`: env.* only.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    #[command(flatten)]
    pub world: WorldArgs,
    #[command(flatten)]
    pub output: OutputArgs,
}

pub fn run_test(args: TestArgs) -> anyhow::Result<()> {
    let (run, mut policy) = load_policy_with(&args.model, &args.sets)?;
    policy.set_annotate(args.output.records_anything());
    let env = args.world.apply(run.env)?;
    policy
        .check_world(&env)
        .map_err(|m| anyhow::anyhow!("{}: {m}", args.model.display()))?;
    run_cases(env, &mut policy, &args.world, &args.output)
}
