//! `herd simulate`: a robot policy over the cases of a phase.

use std::path::PathBuf;

use crate::world::{OutputArgs, WorldArgs, run_cases};
use anyhow::bail;
use clap::{Args, ValueEnum};
use herd_sim::{ActionSpace, EnvConfig, LinearPolicy, OrcaPolicy, RandomPolicy, RobotPolicy};

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum PolicyKind {
    Orca,
    Linear,
    Random,
    /// A trained robot of any network kind (needs --model; `sarl` is an alias).
    #[value(alias = "sarl")]
    Learned,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum ActionsArg {
    /// The paper's 9 actions.
    Paper,
    /// CrowdNav's 81 holonomic actions.
    Crowdnav,
    /// CrowdNav's 81 unicycle actions (needs --kinematics unicycle).
    CrowdnavUnicycle,
    /// HEIGHT's 9 TurtleBot changes of speed and turn rate (needs --kinematics turtlebot).
    Turtlebot,
}

#[derive(Args, Debug)]
pub struct SimulateArgs {
    /// The robot's policy.
    #[arg(long, value_enum, default_value = "orca")]
    pub policy: PolicyKind,
    #[command(flatten)]
    pub world: WorldArgs,
    /// Safety space of the ORCA robot (m), added to every radius in its ORCA.
    #[arg(long, default_value_t = 0.0)]
    pub safety_space: f64,
    /// Action set of the random policy.
    #[arg(long, value_enum, default_value = "paper")]
    pub actions: ActionsArg,
    /// Seed of the random policy.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Run folder of a trained model, for --policy learned.
    #[arg(long)]
    pub model: Option<PathBuf>,
    #[command(flatten)]
    pub output: OutputArgs,
}

pub fn run(args: SimulateArgs) -> anyhow::Result<()> {
    if !(args.safety_space.is_finite() && args.safety_space >= 0.0) {
        bail!(
            "--safety-space {}: must be a finite number ≥ 0 (metres)",
            args.safety_space
        );
    }
    let mut base = EnvConfig::default();
    let mut policy: Box<dyn RobotPolicy> = match args.policy {
        PolicyKind::Learned => {
            let Some(dir) = &args.model else {
                bail!("--policy learned needs --model RUN_DIR (a folder written by `herd train`)");
            };
            let (run, mut p) = herd_learn::load_policy(dir)?;
            p.check_world(&args.world.apply(run.env.clone())?)
                .map_err(|m| anyhow::anyhow!("{}: {m}", dir.display()))?;
            base = run.env;
            p.set_annotate(args.output.records_anything());
            Box::new(p)
        }
        PolicyKind::Orca => Box::new(OrcaPolicy::new(args.safety_space)),
        PolicyKind::Linear => Box::new(LinearPolicy),
        PolicyKind::Random => Box::new(RandomPolicy::new(
            match args.actions {
                ActionsArg::Paper => ActionSpace::Paper,
                ActionsArg::Crowdnav => ActionSpace::Crowdnav,
                ActionsArg::CrowdnavUnicycle => ActionSpace::CrowdnavUnicycle,
                ActionsArg::Turtlebot => ActionSpace::Turtlebot,
            },
            args.seed,
        )),
    };
    let cfg = args.world.apply(base)?;
    run_cases(cfg, policy.as_mut(), &args.world, &args.output)
}
