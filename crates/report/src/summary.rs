//! `summarise`: a table of any finished run folders — the seeds of a recipe that is not one
//! of `herd_learn::reproduce`'s tables — one row per run from its `test.json` and
//! `train.csv`, then their mean ± the half-width of the 95% Student-t interval
//! (`mean ± t_{0.975, n−1}·s/√n`, [`stat`]) when there are two or more.
//!
//! RL episodes are the rows of `train.csv` (one per RL episode, every stage), so a gated
//! curriculum's runs are compared by what they cost, not by their budget.

use std::path::{Path, PathBuf};

use herd_learn::TestReport;
use herd_learn::reproduce::{cell, read_test, stat};
use herd_viz::label_runs;

use crate::ReportError;

/// One finished run.
#[derive(Debug)]
pub struct RunSummary {
    /// The run folder's name.
    pub name: String,
    pub test: TestReport,
    /// Rows of `train.csv`: RL episodes over every stage.
    pub rl_episodes: u64,
}

/// Reads the finished runs in `dirs`, in the order given, labelled by folder name
/// ([`label_runs`]). A folder without `test.json` is an error naming it (an unfinished run
/// tabled as if finished would be a silent mix).
pub fn read_runs(dirs: &[PathBuf]) -> Result<Vec<RunSummary>, ReportError> {
    label_runs(dirs)
        .into_iter()
        .map(|(name, dir)| read_run(name, &dir))
        .collect()
}

fn read_run(name: String, dir: &Path) -> Result<RunSummary, ReportError> {
    let test = read_test(dir)?.ok_or_else(|| ReportError::Run {
        path: dir.to_path_buf(),
        message: "no test.json: not a finished run (resume it with `herd train CONFIG \
                      --out DIR --resume`, or leave it out)"
            .into(),
    })?;
    let csv = dir.join("train.csv");
    let text = std::fs::read_to_string(&csv).map_err(|err| ReportError::Io {
        path: csv.clone(),
        err,
    })?;
    let rows = text.lines().filter(|l| !l.is_empty()).count();
    Ok(RunSummary {
        name,
        test,
        rl_episodes: rows.saturating_sub(1) as u64,
    })
}

/// A metric of the table: how to read it from a test report, and its digits.
type Metric = (fn(&TestReport) -> Option<f64>, usize);

/// The five test metrics of the table.
const METRICS: [Metric; 5] = [
    (|t| Some(t.metrics.success_rate), 3),
    (|t| Some(t.metrics.collision_rate), 3),
    (|t| Some(t.metrics.danger_per_episode), 2),
    (|t| t.metrics.nav_time, 2),
    (|t| Some(t.metrics.discounted_reward), 4),
];

/// The runs as Markdown: a row each, then `mean of N seeds` when there are two or more.
pub fn markdown(runs: &[RunSummary]) -> String {
    let mut s = String::from(
        "| Run | Success | Collision | Danger | Time (s) | Reward | RL episodes | Wall time |\n\
         |---|---|---|---|---|---|---|---|\n",
    );
    for r in runs {
        let cells: Vec<String> = METRICS
            .iter()
            .map(|(get, d)| get(&r.test).map_or("—".into(), |x| format!("{x:.d$}")))
            .collect();
        s.push_str(&format!(
            "| {} | {} | {} | {} |\n",
            r.name,
            cells.join(" | "),
            thousands(r.rl_episodes as f64),
            minutes(r.test.run_wall_seconds),
        ));
    }
    if runs.len() > 1 {
        s.push_str(&mean_row(runs));
    }
    s
}

fn mean_row(runs: &[RunSummary]) -> String {
    let cells: Vec<String> = METRICS
        .iter()
        .map(|(get, d)| {
            let values: Vec<Option<f64>> = runs.iter().map(|r| get(&r.test)).collect();
            cell(&stat(&values), *d)
        })
        .collect();
    let n = runs.len() as f64;
    let episodes = runs.iter().map(|r| r.rl_episodes as f64).sum::<f64>() / n;
    let wall = runs.iter().map(|r| r.test.run_wall_seconds).sum::<f64>() / n;
    format!(
        "| mean of {} seeds | {} | {} | {} |\n",
        runs.len(),
        cells.join(" | "),
        thousands(episodes),
        minutes(wall),
    )
}

fn minutes(seconds: f64) -> String {
    format!("{:.0} min", seconds / 60.0)
}

/// `x` rounded to a whole number with commas between thousands (12,333).
fn thousands(x: f64) -> String {
    let digits = format!("{x:.0}");
    let (sign, digits) = digits
        .strip_prefix('-')
        .map_or(("", digits.as_str()), |d| ("-", d));
    let mut out = String::new();
    for (i, c) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i) % 3 == 0 {
            out.push(',');
        }
        out.push(c);
    }
    format!("{sign}{out}")
}

#[cfg(test)]
mod tests {
    use super::thousands;

    #[test]
    fn thousands_puts_commas_every_three_digits() {
        assert_eq!(thousands(0.0), "0");
        assert_eq!(thousands(999.0), "999");
        assert_eq!(thousands(12_333.4), "12,333");
        assert_eq!(thousands(1_234_567.0), "1,234,567");
        assert_eq!(thousands(-1_000.0), "-1,000");
    }
}
