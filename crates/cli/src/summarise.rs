//! `herd summarise`: a table of any finished run folders (the seeds of a recipe of one's
//! own), their mean ± the 95% Student-t interval over them.

use std::path::PathBuf;

use clap::Args;
use herd_learn::error::write_atomic;
use herd_report::summary::{markdown, read_runs};

#[derive(Args, Debug)]
pub struct SummariseArgs {
    /// Finished run folders of `herd train` (a row each, labelled by folder name, in the
    /// order given).
    #[arg(required = true)]
    pub runs: Vec<PathBuf>,
    /// Write the Markdown table here (atomically) instead of to stdout.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

pub fn run(args: SummariseArgs) -> anyhow::Result<()> {
    let md = markdown(&read_runs(&args.runs)?);
    match &args.out {
        Some(path) => write_atomic(path, md.as_bytes())?,
        None => print!("{md}"),
    }
    Ok(())
}
