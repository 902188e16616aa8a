//! What every command that runs episodes shares: the world and case options, the outputs
//! of an evaluation, and the report. The episodes themselves run in `herd_sim::evaluate`.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, bail};
use clap::{Args, ValueEnum};
use herd_sim::{
    EnvConfig, EpisodeRecord, EpisodeSink, EpisodeSummary, HumanModels, Kinematics, Metrics,
    PerEpisodeLines, Phase, RecordDir, RobotPolicy, ScenarioKind, SimError,
};
use herd_viz::{FailureGallery, RenderCase, RenderOptions};
use serde::Serialize;

use crate::progress;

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
pub enum KinematicsArg {
    Holonomic,
    Unicycle,
    DsrnnUnicycle,
    CrowdnavPpUnicycle,
    Turtlebot,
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
    /// The world: a built-in scenario (`herd scenarios` lists them: circle_crossing,
    /// square_crossing, dsrnn, crowdnav_pp, height, hallway, doorway, lounge; circle and
    /// square are CrowdNav's placements in the given world) or a scenario file (.toml).
    /// The other options apply on top of it.
    #[arg(long, value_name = "NAME|FILE")]
    pub scenario: Option<String>,
    /// Humans see the robot (default: invisible robot, the paper's setting).
    #[arg(long)]
    pub visible: bool,
    /// Humans draw v_pref ~ U(0.5, 1.5) and radius ~ U(0.3, 0.5).
    #[arg(long)]
    pub randomize_attributes: bool,
    /// The robot's kinematics [default: the model's, else holonomic].
    #[arg(long, value_enum)]
    pub kinematics: Option<KinematicsArg>,
    /// How the humans move: orca, social_force, extended_sfm, or a mixture each human draws
    /// from per episode, e.g. orca=0.5,social_force=0.5 [default: the model's, else orca].
    #[arg(long, value_name = "MODEL")]
    pub human_model: Option<HumanModels>,
}

impl WorldArgs {
    /// Applies the options to an environment configuration: `--scenario` first (a
    /// scenario file's world replaces `cfg`; circle and square only set its placement),
    /// then the others on top. The result is validated.
    pub fn apply(&self, mut cfg: EnvConfig) -> anyhow::Result<EnvConfig> {
        match self.scenario.as_deref() {
            Some("circle" | "circle_crossing") => cfg.scenario = ScenarioKind::Circle,
            Some("square" | "square_crossing") => cfg.scenario = ScenarioKind::Square,
            Some(s) => cfg = herd_sim::scenarios::env_config(s, &toml::Table::new())?,
            None => {}
        }
        if let Some(h) = self.humans {
            cfg.humans = h;
            if cfg.min_humans.is_some_and(|m| m > h) {
                cfg.min_humans = Some(h);
            }
        }
        if let Some(k) = self.kinematics {
            cfg.kinematics = match k {
                KinematicsArg::Holonomic => Kinematics::Holonomic,
                KinematicsArg::Unicycle => Kinematics::Unicycle,
                KinematicsArg::DsrnnUnicycle => Kinematics::DsrnnUnicycle,
                KinematicsArg::CrowdnavPpUnicycle => Kinematics::CrowdnavPpUnicycle,
                KinematicsArg::Turtlebot => Kinematics::Turtlebot,
            };
        }
        if let Some(m) = &self.human_model {
            cfg.human_model = m.clone();
        }
        cfg.robot_visible |= self.visible;
        cfg.randomize_attributes |= self.randomize_attributes;
        cfg.validate()?;
        Ok(cfg)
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
    /// Draw the lidar's rays in the GIFs of --failures and --render (worlds with a lidar).
    #[arg(long)]
    pub lidar_rays: bool,
}

impl OutputArgs {
    /// Whether any episode will be recorded (so a learned policy should keep its
    /// attention weights and action values).
    pub fn records_anything(&self) -> bool {
        self.record.is_some() || self.failures.is_some() || self.render.is_some()
    }

    /// How the GIFs of --failures and --render are drawn.
    fn gif_options(&self) -> RenderOptions {
        RenderOptions {
            lidar_rays: self.lidar_rays,
            ..RenderOptions::default()
        }
    }
}

/// Advances a progress bar once per episode.
struct Tick(indicatif::ProgressBar);

impl EpisodeSink for Tick {
    fn episode(&mut self, _: &EpisodeSummary, _: Option<&EpisodeRecord>) -> Result<(), SimError> {
        self.0.inc(1);
        Ok(())
    }
}

/// What `--json` prints: the metrics plus the wall time.
#[derive(Serialize)]
struct Report<'a> {
    #[serde(flatten)]
    metrics: &'a Metrics,
    wall_seconds: f64,
}

/// Runs the policy over the selected cases into the requested outputs and reports (shared
/// by `herd simulate` and `herd test`).
pub fn run_cases(
    cfg: EnvConfig,
    policy: &mut dyn RobotPolicy,
    world: &WorldArgs,
    output: &OutputArgs,
) -> anyhow::Result<()> {
    let (phase, cases) = world.cases()?;
    if let Some(space) = policy.action_space() {
        space
            .check(cfg.kinematics, "the policy's action set")
            .map_err(|m| anyhow::anyhow!("{m} (--kinematics)"))?;
    }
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
    let mut sinks: Vec<Box<dyn EpisodeSink>> = Vec::new();
    if let Some(p) = &output.per_episode {
        sinks.push(Box::new(PerEpisodeLines::create(p)?));
    }
    if let Some(dir) = &output.record {
        sinks.push(Box::new(RecordDir { dir: dir.clone() }));
    }
    if let Some(dir) = &output.failures {
        sinks.push(Box::new(FailureGallery {
            dir: dir.clone(),
            gif: output.gif_options(),
        }));
    }
    let mut render = output.render.map(|case| RenderCase {
        case,
        dir: output
            .record
            .as_ref()
            .or(output.failures.as_ref())
            .cloned()
            .unwrap_or_else(|| PathBuf::from(".")),
        gif: output.gif_options(),
        written: None,
    });
    let bar = progress::bar(cases.end - cases.start, policy.name());
    let mut tick = Tick(bar.clone());
    let start = Instant::now();
    let metrics = {
        let mut all: Vec<&mut dyn EpisodeSink> =
            sinks.iter_mut().map(|s| s.as_mut() as _).collect();
        if let Some(r) = render.as_mut() {
            all.push(r);
        }
        all.push(&mut tick);
        herd_sim::evaluate(&cfg, policy, phase, cases, &mut all)?
    };
    let wall_seconds = start.elapsed().as_secs_f64();
    bar.finish_and_clear();
    if let Some(path) = render.and_then(|r| r.written) {
        eprintln!("wrote {}", path.display());
    }
    if output.json {
        let report = Report {
            metrics: &metrics,
            wall_seconds,
        };
        print_line(&serde_json::to_string(&report)?)?;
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
    let split = [
        ("with humans", m.collision_human_rate),
        ("with obstacles", m.collision_obstacle_rate),
        ("with walls", m.collision_wall_rate),
    ];
    for (what, rate) in split {
        if let Some(r) = rate {
            println!("    {what:<16} {r:.3}");
        }
    }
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

/// Prints one line to stdout, returning (not panicking on) a closed pipe.
pub fn print_line(line: &str) -> anyhow::Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    out.write_all(line.as_bytes())?;
    out.write_all(b"\n")?;
    out.flush()?;
    Ok(())
}
