//! `herd simulate`: a robot policy over the cases of a phase.

use std::io::Write;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, bail};
use clap::{Args, ValueEnum};
use herd_sim::{
    ActionSpace, CrowdEnv, EnvConfig, EpisodeSummary, LinearPolicy, Metrics, OrcaPolicy, Phase,
    RandomPolicy, RobotPolicy, ScenarioKind, run_episode,
};
use serde::Serialize;

use crate::progress;

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum PolicyKind {
    Orca,
    Linear,
    Random,
    /// A trained SARL robot (needs --model).
    Sarl,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum PhaseArg {
    Train,
    Val,
    Test,
}

impl From<PhaseArg> for Phase {
    fn from(p: PhaseArg) -> Phase {
        match p {
            PhaseArg::Train => Phase::Train,
            PhaseArg::Val => Phase::Val,
            PhaseArg::Test => Phase::Test,
        }
    }
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum ScenarioArg {
    Circle,
    Square,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum ActionsArg {
    /// The paper's 9 actions.
    Paper,
    /// CrowdNav's 81 actions.
    Crowdnav,
}

/// The world and case selection, shared by every command that runs episodes.
#[derive(Args, Debug, Clone)]
pub struct WorldArgs {
    /// Which cases: test (seeds 1000+K), val (seeds K) or train (seeds 2000+K).
    #[arg(long, value_enum, default_value = "test")]
    pub phase: PhaseArg,
    /// Number of episodes [default: 500 for test, 100 for val and train].
    #[arg(long)]
    pub episodes: Option<u64>,
    /// Index of the first case within the phase.
    #[arg(long, default_value_t = 0)]
    pub first_case: u64,
    /// Number of humans.
    #[arg(long)]
    pub humans: Option<usize>,
    /// Scenario.
    #[arg(long, value_enum)]
    pub scenario: Option<ScenarioArg>,
    /// Humans see the robot (default: invisible robot, the paper's setting).
    #[arg(long)]
    pub visible: bool,
    /// Humans draw v_pref ~ U(0.5, 1.5) and radius ~ U(0.3, 0.5).
    #[arg(long)]
    pub randomize_attributes: bool,
}

impl WorldArgs {
    /// Applies the options to an environment configuration.
    pub fn apply(&self, mut cfg: EnvConfig) -> EnvConfig {
        if let Some(h) = self.humans {
            cfg.humans = h;
        }
        if let Some(s) = self.scenario {
            cfg.scenario = match s {
                ScenarioArg::Circle => ScenarioKind::Circle,
                ScenarioArg::Square => ScenarioKind::Square,
            };
        }
        cfg.robot_visible |= self.visible;
        cfg.randomize_attributes |= self.randomize_attributes;
        cfg
    }

    /// The case range, checked against the phase's capacity.
    pub fn cases(&self) -> anyhow::Result<(Phase, std::ops::Range<u64>)> {
        let phase: Phase = self.phase.into();
        let n = self.episodes.unwrap_or_else(|| phase.default_episodes());
        let end = self.first_case.saturating_add(n);
        if end > phase.capacity() {
            bail!(
                "--first-case {} with --episodes {n}: the {phase} phase has cases 0 to {} \
                 (CrowdNav's case capacity); lower --first-case or --episodes",
                self.first_case,
                phase.capacity() - 1
            );
        }
        Ok((phase, self.first_case..end))
    }
}

/// Where episode results go, shared by `simulate` and `test`.
#[derive(Args, Debug, Clone)]
pub struct OutputArgs {
    /// Write every episode's record (JSON) into this directory.
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// Write one JSON line per episode to this file.
    #[arg(long)]
    pub per_episode: Option<PathBuf>,
    /// Print one JSON object with the metrics instead of a table.
    #[arg(long)]
    pub json: bool,
    /// A gallery of failures: the record, trajectory figure (PNG, SVG) and animation (GIF)
    /// of every Collision and Timeout episode, in this directory.
    #[arg(long)]
    pub failures: Option<PathBuf>,
    /// Also write an animated GIF of this case (into --record, --failures or the current
    /// directory).
    #[arg(long, value_name = "CASE")]
    pub render: Option<u64>,
}

impl OutputArgs {
    /// Whether any episode will be recorded (so a learned policy should keep its
    /// attention weights and action values).
    pub fn records_anything(&self) -> bool {
        self.record.is_some() || self.failures.is_some() || self.render.is_some()
    }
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
    /// Run folder of a trained model, for --policy sarl.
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
    let mut cfg = args.world.apply(EnvConfig::default());
    let mut policy: Box<dyn RobotPolicy> = match args.policy {
        PolicyKind::Sarl => {
            let Some(dir) = &args.model else {
                bail!("--policy sarl needs --model RUN_DIR (a folder written by `herd train`)");
            };
            let (env, mut p) = crate::train::load_policy(dir)?;
            cfg = args.world.apply(env);
            p.annotate = args.output.records_anything();
            Box::new(p)
        }
        PolicyKind::Orca => Box::new(OrcaPolicy::new(args.safety_space)),
        PolicyKind::Linear => Box::new(LinearPolicy),
        PolicyKind::Random => Box::new(RandomPolicy::new(
            match args.actions {
                ActionsArg::Paper => ActionSpace::Paper,
                ActionsArg::Crowdnav => ActionSpace::Crowdnav,
            },
            args.seed,
        )),
    };
    cfg.validate()?;
    evaluate(cfg, policy.as_mut(), &args.world, &args.output)
}

/// One line of `--per-episode`.
#[derive(Serialize)]
struct EpisodeLine<'a> {
    case: u64,
    seed: u64,
    outcome: &'a str,
    steps: u64,
    time: f64,
}

/// What `--json` prints: the metrics plus the wall time.
#[derive(Serialize)]
struct Report<'a> {
    #[serde(flatten)]
    metrics: &'a Metrics,
    wall_seconds: f64,
}

/// Runs the policy over the selected cases and reports (shared with `herd test`).
pub fn evaluate(
    cfg: EnvConfig,
    policy: &mut dyn RobotPolicy,
    world: &WorldArgs,
    output: &OutputArgs,
) -> anyhow::Result<()> {
    let (phase, cases) = world.cases()?;
    for dir in [&output.record, &output.failures].into_iter().flatten() {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create directory {}", dir.display()))?;
    }
    if let Some(case) = output.render
        && !cases.contains(&case)
    {
        bail!(
            "--render {case}: not among the cases run ({} to {}); widen --first-case/--episodes",
            cases.start,
            cases.end.saturating_sub(1)
        );
    }
    let mut per_episode = match &output.per_episode {
        Some(p) => Some(std::io::BufWriter::new(
            std::fs::File::create(p).with_context(|| format!("cannot create {}", p.display()))?,
        )),
        None => None,
    };
    let mut env = CrowdEnv::new(cfg);
    let bar = progress::bar(cases.end - cases.start, policy.name());
    let start = Instant::now();
    let mut summaries: Vec<EpisodeSummary> = Vec::with_capacity(cases.clone().count());
    for case in cases {
        let render = output.render == Some(case);
        let record = output.record.is_some() || output.failures.is_some() || render;
        let (s, rec) = run_episode(&mut env, policy, phase, case, record)?;
        if let Some(rec) = rec {
            if let Some(dir) = &output.record {
                rec.save(&dir.join(format!("{phase}_{case:04}.json")))?;
            }
            if let Some(dir) = &output.failures
                && rec.outcome != herd_sim::Outcome::ReachGoal
            {
                crate::figures::gallery_entry(&rec, dir)?;
            }
            if render {
                let dir = output
                    .record
                    .as_ref()
                    .or(output.failures.as_ref())
                    .cloned()
                    .unwrap_or_else(|| PathBuf::from("."));
                let path = dir.join(format!("{phase}_{case:04}.gif"));
                crate::figures::gif(&rec, &path)?;
                eprintln!("wrote {}", path.display());
            }
        }
        if let Some(w) = per_episode.as_mut() {
            let line = EpisodeLine {
                case: s.case,
                seed: s.seed,
                outcome: s.outcome.as_str(),
                steps: s.steps,
                time: s.time,
            };
            writeln!(w, "{}", serde_json::to_string(&line)?)?;
        }
        summaries.push(s);
        bar.inc(1);
    }
    let wall_seconds = start.elapsed().as_secs_f64();
    bar.finish_and_clear();
    if let Some(mut w) = per_episode {
        w.flush()?;
    }
    let metrics = Metrics::from_episodes(&summaries);
    if output.json {
        let report = Report {
            metrics: &metrics,
            wall_seconds,
        };
        crate::print_line(&serde_json::to_string(&report)?)?;
    } else {
        print_table(policy.name(), phase, &metrics, wall_seconds);
    }
    Ok(())
}

fn opt(v: Option<f64>, unit: &str) -> String {
    v.map_or("—".to_string(), |x| format!("{x:.2}{unit}"))
}

fn print_table(name: &str, phase: Phase, m: &Metrics, wall: f64) {
    println!("policy {name}, {phase} phase, {} episodes", m.episodes);
    println!("  success            {:.3}", m.success_rate);
    println!("  collision          {:.3}", m.collision_rate);
    println!("  timeout            {:.3}", m.timeout_rate);
    println!("  navigation time    {}", opt(m.nav_time, " s"));
    println!("  danger / episode   {:.2}", m.danger_per_episode);
    println!("  danger step frac.  {:.3}", m.danger_step_fraction);
    println!("  min danger dist.   {}", opt(m.min_danger_distance, " m"));
    println!("  discounted reward  {:.4}", m.discounted_reward);
    println!("  path length        {}", opt(m.path_length, " m"));
    println!(
        "  {} steps in {:.3} s ({:.0} steps/s)",
        m.steps,
        wall,
        m.steps as f64 / wall.max(1e-9)
    );
}
