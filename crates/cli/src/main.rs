//! `herd`: the command-line front end. Argument parsing and wiring only; the work is done by
//! the library crates.

#![forbid(unsafe_code)]

mod figures;
mod generalise;
mod interrupt;
mod progress;
mod reproduce;
mod simulate;
mod summarise;
mod train;
mod view;
mod world;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// mimalloc, not the system allocator: the networks' layers allocate their outputs and caches
/// at every call, and glibc's allocator returns large freed blocks to the kernel and faults
/// them in again (two thirds of a DS-RNN edge RNN's forward, `scripts/bench-torch`). Values and
/// bits do not depend on the allocator.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

#[derive(Parser)]
#[command(
    name = "herd",
    version,
    about = "Human-aware robot navigation in crowds: simulate, train, evaluate"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run RVO2-style ORCA scenes from a JSON file and print every step of every agent.
    Orca {
        /// Scene file with `cases[]` (and optionally `linear_programs[]`), the schema of the
        /// reference `vectors.json`.
        scene: PathBuf,
    },
    /// Run a non-learned (or trained) robot policy over evaluation cases and report metrics.
    Simulate(simulate::SimulateArgs),
    /// Train a robot (SARL, CADRL, LSTM-RL or OM-SARL) with a recipe (configs/*.toml).
    Train(train::TrainArgs),
    /// Evaluate a trained run on the test cases (SPEC §8 metrics).
    Test(train::TestArgs),
    /// Reproduce the paper's Table I: every recipe for several seeds, resumable.
    Reproduce(reproduce::ReproduceArgs),
    /// Test trained robots and ORCA in worlds they were not trained in (10 humans, square
    /// crossing, randomized humans, a visible robot, social-force and extended-SFM humans).
    Generalise(generalise::GeneraliseArgs),
    /// Learning curves of training runs (PNG and SVG), and their trajectories on a test case.
    Plot(figures::PlotArgs),
    /// Animate an episode record as a GIF.
    Render(figures::RenderArgs),
    /// Table finished run folders over seeds: a row each, then mean ± 95% interval.
    Summarise(summarise::SummariseArgs),
    /// One self-contained HTML page to watch episodes (side by side, with what the policy
    /// thought) and a run's learning curves, in any browser, offline.
    View(view::ViewArgs),
    /// List the built-in scenarios (`--scenario NAME`), one line each; with a name or a
    /// file, print that scenario with every field of its world, as a scenario file.
    Scenarios {
        /// A built-in scenario's name or a scenario file to resolve.
        scenario: Option<String>,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let done = |r: anyhow::Result<()>| r.map(|()| ExitCode::SUCCESS);
    let result = match cli.command {
        Command::Orca { scene } => done(orca(&scene)),
        Command::Simulate(args) => done(simulate::run(args)),
        // Finished (0) or stopped by Ctrl-C / SIGTERM after a checkpoint (130).
        Command::Train(args) => train::run_train(args),
        Command::Test(args) => done(train::run_test(args)),
        Command::Reproduce(args) => reproduce::run(args),
        Command::Generalise(args) => done(generalise::run(args)),
        Command::Plot(args) => done(figures::run_plot(args)),
        Command::Render(args) => done(figures::run_render(args)),
        Command::Summarise(args) => done(summarise::run(args)),
        Command::View(args) => done(view::run(args)),
        Command::Scenarios { scenario } => done(scenarios(scenario.as_deref())),
    };
    match result {
        Ok(code) => code,
        // A closed pipe (`herd orca … | head`) is the reader's choice, not an error.
        Err(e) if is_broken_pipe(&e) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}

fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

fn scenarios(which: Option<&str>) -> anyhow::Result<()> {
    use herd_sim::scenarios;
    let Some(name) = which else {
        let all = scenarios::builtin();
        let width = all.iter().map(|s| s.name.len()).max().unwrap_or(0);
        for s in &all {
            world::print_line(&format!("{:width$}  {}", s.name, s.description))?;
        }
        return Ok(());
    };
    let scenario = scenarios::load(name)?;
    let mut cfg = scenario.world(&toml::Table::new())?;
    cfg.name = None;
    let mut table = toml::Table::new();
    table.insert("name".into(), scenario.name.into());
    table.insert("description".into(), scenario.description.into());
    table.insert("env".into(), toml::Value::try_from(&cfg)?);
    world::print_line(toml::to_string(&table)?.trim_end())
}

fn orca(scene: &std::path::Path) -> anyhow::Result<()> {
    let file = herd_sim::scene::SceneFile::load(scene)?;
    let out = file.run();
    world::print_line(&serde_json::to_string(&out)?)
}
