//! `herd generalise`: trained robots and ORCA in worlds they were not trained in.

use std::path::{Path, PathBuf};

use clap::Args;
use herd_report::generalisation::{generalisation, markdown, write as write_table};
use herd_viz::label_runs;

#[derive(Args, Debug)]
pub struct GeneraliseArgs {
    /// Finished run folders of `herd train` (labelled by folder name).
    #[arg(required = true)]
    pub runs: Vec<PathBuf>,
    /// Where generalisation.md and generalisation.json go.
    #[arg(long, default_value = "runs/generalisation")]
    pub out: PathBuf,
    /// Test cases per world.
    #[arg(long, default_value_t = 500)]
    pub episodes: u64,
}

pub fn run(args: GeneraliseArgs) -> anyhow::Result<()> {
    if !(1..=1000).contains(&args.episodes) {
        anyhow::bail!(
            "--episodes {}: must be 1 to 1000 (the test phase's cases)",
            args.episodes
        );
    }
    write(&label_runs(&args.runs), &args.out, args.episodes)
}

/// Tests `runs` and ORCA, writes the table into `out` and prints it.
pub fn write(runs: &[(String, PathBuf)], out: &Path, episodes: u64) -> anyhow::Result<()> {
    let rows = generalisation(runs, episodes)?;
    write_table(out, &rows, episodes)?;
    print!("{}", markdown(&rows, episodes));
    eprintln!("wrote {}", out.join("generalisation.md").display());
    Ok(())
}
