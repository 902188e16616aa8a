//! `herd train` and `herd test`.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use herd_learn::{Progress, RunConfig, TrainEnd, TrainOptions, load_policy_with, train};

use crate::progress;
use crate::world::{OutputArgs, WorldArgs, run_cases};

#[derive(Args, Debug)]
pub struct TrainArgs {
    /// The run's TOML configuration (see configs/; an empty file gives SPEC's defaults).
    pub config: PathBuf,
    /// The run folder [default: runs/<config name>].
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
}

/// The resolved configuration of a `herd train` call.
pub fn resolve(args: &TrainArgs) -> anyhow::Result<RunConfig> {
    let mut cfg = RunConfig::load(&args.config, &args.sets)?;
    if args.quick {
        cfg = cfg.quick();
    }
    Ok(cfg)
}

pub fn run_train(args: TrainArgs) -> anyhow::Result<()> {
    let cfg = resolve(&args)?;
    let out = args.out.clone().unwrap_or_else(|| {
        let stem = args
            .config
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "run".into());
        PathBuf::from("runs").join(stem)
    });
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    let stages = cfg.stages();
    let bar = progress::bar(cfg.train.episodes * stages.len() as u64, "train");
    let mut on_progress = |p: &Progress| match p {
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
            epsilon,
            recent_success,
            ..
        } => {
            bar.inc(1);
            bar.set_message(format!(
                "stage {} ε {epsilon:.3} success(100) {recent_success:.2}",
                stage + 1
            ));
        }
        Progress::Validation {
            stage,
            stage_episode,
            metrics,
        } => {
            bar.println(format!(
                "val stage {} episode {stage_episode}: success {:.2} collision {:.2} time {}",
                stage + 1,
                metrics.success_rate,
                metrics.collision_rate,
                metrics
                    .nav_time
                    .map_or("—".to_string(), |t| format!("{t:.2} s"))
            ));
        }
        Progress::Testing => bar.set_message("testing".to_string()),
    };
    let end = train(
        &cfg,
        &out,
        TrainOptions {
            resume: args.resume,
            stop_after: None,
            progress: Some(&mut on_progress),
            stop: None,
        },
    )?;
    bar.finish_and_clear();
    if let TrainEnd::Finished { test, wall_seconds } = end {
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
    }
    Ok(())
}

#[derive(Args, Debug)]
pub struct TestArgs {
    /// A finished run folder of `herd train` (its config.toml and model.safetensors).
    #[arg(long)]
    pub model: PathBuf,
    /// Test with another value of an env.* or policy.* field of the run's config (repeatable;
    /// e.g. policy.lookahead_reward=sparse, env.reward.discomfort_scale=paper).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    #[command(flatten)]
    pub world: WorldArgs,
    #[command(flatten)]
    pub output: OutputArgs,
}

pub fn run_test(args: TestArgs) -> anyhow::Result<()> {
    let (run, mut policy) = load_policy_with(&args.model, &args.sets)?;
    policy.annotate = args.output.records_anything();
    let env = args.world.apply(run.env);
    env.validate()?;
    run_cases(env, &mut policy, &args.world, &args.output)
}
