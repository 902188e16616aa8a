//! `summarise`: a table of any finished run folders — the seeds of a recipe that is not one
//! of `herd_learn::reproduce`'s tables — one row per run from its `test.json` and
//! `train.csv`, then their mean ± the half-width of the 95% Student-t interval
//! (`mean ± t_{0.975, n−1}·s/√n`, [`stat`]) when there are two or more.
//!
//! RL episodes are the rows of `train.csv` (one per RL episode, every stage), so a gated
//! curriculum's runs are compared by what they cost, not by their budget. A PPO run folder
//! (one with `updates.csv`, [`herd_runlog::is_ppo_folder`]) has no RL episodes: its cost is
//! its env steps and updates (`updates.csv`'s last `steps` and its rows). The table has the
//! columns its runs fill: `RL episodes` when any run is a value run, `Env steps` and
//! `Updates` when any is a PPO run, `—` in a cell a run does not fill. The logs are read
//! through `herd_runlog`, the schema the learners write.

use std::path::{Path, PathBuf};

use herd_learn::TestReport;
use herd_learn::reproduce::{cell, read_test, stat};
use herd_runlog::{Row, TrainRow, UpdateRow};
use herd_viz::label_runs;

use crate::ReportError;

/// One finished run.
#[derive(Debug)]
pub struct RunSummary {
    /// The run folder's name.
    pub name: String,
    pub test: TestReport,
    /// What the run cost, by its learner.
    pub cost: Cost,
}

/// What a run cost to train.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Cost {
    /// A value run: rows of `train.csv`, RL episodes over every stage.
    Episodes(u64),
    /// A PPO run: env steps (all worlds) and updates, from `updates.csv`.
    Ppo { steps: u64, updates: u64 },
}

impl Cost {
    fn rl_episodes(self) -> Option<f64> {
        match self {
            Cost::Episodes(n) => Some(n as f64),
            Cost::Ppo { .. } => None,
        }
    }
    fn steps(self) -> Option<f64> {
        match self {
            Cost::Ppo { steps, .. } => Some(steps as f64),
            Cost::Episodes(_) => None,
        }
    }
    fn updates(self) -> Option<f64> {
        match self {
            Cost::Ppo { updates, .. } => Some(updates as f64),
            Cost::Episodes(_) => None,
        }
    }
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
    let cost = if herd_runlog::is_ppo_folder(dir) {
        let rows: Vec<UpdateRow> = read_log(dir)?;
        Cost::Ppo {
            steps: rows.last().map_or(0, |r| r.steps),
            updates: rows.len() as u64,
        }
    } else {
        Cost::Episodes(read_log::<TrainRow>(dir)?.len() as u64)
    };
    Ok(RunSummary { name, test, cost })
}

/// The rows of `R`'s log in `dir`.
fn read_log<R: Row>(dir: &Path) -> Result<Vec<R>, ReportError> {
    herd_runlog::read(&dir.join(R::LOG.file)).map_err(|e| ReportError::Viz(e.into()))
}

/// A cost column of the table: its heading and how to read it from a run's cost.
type CostColumn = (&'static str, fn(Cost) -> Option<f64>);

/// The cost columns: RL episodes (value runs), env steps and updates (PPO runs).
const COSTS: [CostColumn; 3] = [
    ("RL episodes", Cost::rl_episodes),
    ("Env steps", Cost::steps),
    ("Updates", Cost::updates),
];

/// The cost columns that some run of `runs` fills.
fn cost_columns(runs: &[RunSummary]) -> Vec<CostColumn> {
    COSTS
        .into_iter()
        .filter(|(_, get)| runs.iter().any(|r| get(r.cost).is_some()))
        .collect()
}

/// The cost cells of a row: each column's value, with commas, or `—`.
fn cost_cells(
    columns: &[CostColumn],
    value: impl Fn(fn(Cost) -> Option<f64>) -> Option<f64>,
) -> String {
    columns
        .iter()
        .map(|(_, get)| value(*get).map_or("—".into(), thousands))
        .collect::<Vec<_>>()
        .join(" | ")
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
    let costs = cost_columns(runs);
    let headings: Vec<&str> = costs.iter().map(|c| c.0).collect();
    let mut s = format!(
        "| Run | Success | Collision | Danger | Time (s) | Reward | {} | Wall time |\n\
         |---|---|---|---|---|---|{}---|\n",
        headings.join(" | "),
        "---|".repeat(costs.len()),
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
            cost_cells(&costs, |get| get(r.cost)),
            minutes(r.test.run_wall_seconds),
        ));
    }
    if runs.len() > 1 {
        s.push_str(&mean_row(runs, &costs));
    }
    s
}

fn mean_row(runs: &[RunSummary], costs: &[CostColumn]) -> String {
    let cells: Vec<String> = METRICS
        .iter()
        .map(|(get, d)| {
            let values: Vec<Option<f64>> = runs.iter().map(|r| get(&r.test)).collect();
            cell(&stat(&values), *d)
        })
        .collect();
    let n = runs.len() as f64;
    // The mean over the runs that fill the column.
    let mean = |get: fn(Cost) -> Option<f64>| {
        let v: Vec<f64> = runs.iter().filter_map(|r| get(r.cost)).collect();
        (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
    };
    let wall = runs.iter().map(|r| r.test.run_wall_seconds).sum::<f64>() / n;
    format!(
        "| mean of {} seeds | {} | {} | {} |\n",
        runs.len(),
        cells.join(" | "),
        cost_cells(costs, mean),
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
    use super::{markdown, read_runs, thousands};

    const TEST_JSON: &str = r#"{"episodes": 2, "steps": 20, "success_rate": 0.5,
        "collision_rate": 0.5, "timeout_rate": 0.0, "nav_time": 10.0,
        "danger_per_episode": 0.25, "danger_step_fraction": 0.1, "min_danger_distance": null,
        "discounted_reward": 0.125, "path_length": null, "wall_seconds": 1.0,
        "run_wall_seconds": 120.0}"#;

    fn folder(name: &str, files: &[(&str, String)]) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("herd-summary-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("test.json"), TEST_JSON).unwrap();
        for (file, text) in files {
            std::fs::write(dir.join(file), text).unwrap();
        }
        dir
    }

    #[test]
    fn summarise_tables_a_ppo_run_folder_by_its_env_steps_and_updates() {
        use herd_runlog::ppo;
        let updates = format!(
            "{}\n0,2048,0.0003,3,1.5,0.5,0.1,0.2,1.3,0.01,0.1,0.5\n\
             1,4096,0.0003,4,1.5,0.5,0.1,0.2,1.3,0.01,0.1,0.5\n",
            ppo::UPDATES.header
        );
        let val = format!("{}\n0,0,0.5,0.5,0,10,0.25,0.125\n", ppo::VAL.header);
        let dir = folder("ppo", &[("updates.csv", updates), ("val.csv", val)]);
        let md = markdown(&read_runs(std::slice::from_ref(&dir)).unwrap());
        assert!(
            md.starts_with(
                "| Run | Success | Collision | Danger | Time (s) | Reward | Env steps | Updates \
                 | Wall time |\n|---|---|---|---|---|---|---|---|---|\n"
            ),
            "{md}"
        );
        assert!(
            md.contains("| 0.500 | 0.500 | 0.25 | 10.00 | 0.1250 | 4,096 | 2 | 2 min |"),
            "{md}"
        );
        // Beside a value run, each fills its own columns.
        let train = format!(
            "{}\n0,1,0,5,0.5,ReachGoal,10,2.5,0.9,\n",
            herd_runlog::value::TRAIN.header
        );
        let value = folder("value", &[("train.csv", train)]);
        let md = markdown(&read_runs(&[value, dir]).unwrap());
        assert!(
            md.contains("| RL episodes | Env steps | Updates | Wall time |"),
            "{md}"
        );
        assert!(md.contains("| 1 | — | — | 2 min |"), "{md}");
        assert!(md.contains("| — | 4,096 | 2 | 2 min |"), "{md}");
        assert!(md.contains("| mean of 2 seeds |"), "{md}");
        assert!(md.contains("| 1 | 4,096 | 2 | 2 min |"), "{md}");
    }

    #[test]
    fn summarise_refuses_a_train_csv_that_is_not_the_schemas() {
        let dir = folder("bad", &[("train.csv", "episode,oops\n0,1\n".into())]);
        let err = read_runs(&[dir]).unwrap_err().to_string();
        assert!(err.contains("train.csv") && err.contains("header"), "{err}");
    }

    #[test]
    fn thousands_puts_commas_every_three_digits() {
        assert_eq!(thousands(0.0), "0");
        assert_eq!(thousands(999.0), "999");
        assert_eq!(thousands(12_333.4), "12,333");
        assert_eq!(thousands(1_234_567.0), "1,234,567");
        assert_eq!(thousands(-1_000.0), "-1,000");
    }
}
