//! `reproduce`: the paper's Table I — every recipe for K seeds, one `train` run each, then
//! `table1.md` and `table1.json` with the mean and a 95% confidence interval over seeds.
//!
//! Resumable: a run whose `test.json` exists is finished and skipped; a run folder with a
//! `config.toml` but no `test.json` is resumed from its checkpoint; anything else starts. A
//! `test.json` that does not parse is an error naming it, never silently mixed in.
//!
//! The interval is `mean ± t_{0.975, n−1}·s/√n` (Student's t, s the sample standard
//! deviation); with one seed there is none.

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::config::RunConfig;
use crate::error::{LearnError, write_atomic};
use crate::trainer::{Progress, TestReport, TrainOptions, train};

/// The paper's Table I values of one row: success, collision, danger, time (s), reward.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct PaperRow {
    pub success: f64,
    pub collision: f64,
    pub danger: f64,
    pub time: Option<f64>,
    pub reward: f64,
}

/// One Table I recipe.
#[derive(Clone, Copy, Debug)]
pub struct Recipe {
    /// File stem in `configs/` and run-folder prefix.
    pub name: &'static str,
    /// Uses demonstrations.
    pub demo: bool,
    /// The method as the paper writes it.
    pub method: &'static str,
    /// The recipe's TOML (the same text as `configs/<name>.toml`).
    pub toml: &'static str,
    pub paper: PaperRow,
}

/// The six rows of Table I, in the paper's order.
pub const RECIPES: [Recipe; 6] = [
    Recipe {
        name: "rl-demo",
        demo: true,
        method: "RL",
        toml: include_str!("../../../configs/rl-demo.toml"),
        paper: PaperRow {
            success: 1.00,
            collision: 0.00,
            danger: 0.47,
            time: Some(10.58),
            reward: 0.3342,
        },
    },
    Recipe {
        name: "rl-il-demo",
        demo: true,
        method: "RL+IL",
        toml: include_str!("../../../configs/rl-il-demo.toml"),
        paper: PaperRow {
            success: 1.00,
            collision: 0.00,
            danger: 0.23,
            time: Some(10.72),
            reward: 0.3320,
        },
    },
    Recipe {
        name: "rl-her-demo",
        demo: true,
        method: "RL+HER",
        toml: include_str!("../../../configs/rl-her-demo.toml"),
        paper: PaperRow {
            success: 1.00,
            collision: 0.00,
            danger: 0.17,
            time: Some(10.57),
            reward: 0.3370,
        },
    },
    Recipe {
        name: "rl",
        demo: false,
        method: "RL",
        toml: include_str!("../../../configs/rl.toml"),
        paper: PaperRow {
            success: 0.00,
            collision: 0.00,
            danger: 0.00,
            time: None,
            reward: 0.0,
        },
    },
    Recipe {
        name: "rl-rs",
        demo: false,
        method: "RL+RS",
        toml: include_str!("../../../configs/rl-rs.toml"),
        paper: PaperRow {
            success: 0.78,
            collision: 0.22,
            danger: 1.23,
            time: Some(11.48),
            reward: 0.1420,
        },
    },
    Recipe {
        name: "rl-her-cl",
        demo: false,
        method: "RL+HER+CL",
        toml: include_str!("../../../configs/rl-her-cl.toml"),
        paper: PaperRow {
            success: 0.97,
            collision: 0.03,
            danger: 0.27,
            time: Some(12.32),
            reward: 0.2642,
        },
    },
];

/// What to reproduce.
#[derive(Clone, Debug)]
pub struct ReproduceOptions {
    pub seeds: u64,
    /// RL episodes per stage (the paper's 10,000 unless set).
    pub episodes: Option<u64>,
    pub out: PathBuf,
    /// Only these recipes (all when empty).
    pub only: Vec<String>,
    /// Extra `--set` overrides for every run.
    pub sets: Vec<String>,
}

/// Mean and 95% interval of one metric over seeds.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Stat {
    pub mean: Option<f64>,
    /// Half-width of the 95% interval (None with fewer than 2 values).
    pub ci95: Option<f64>,
    pub n: usize,
}

/// One finished row of the table.
#[derive(Clone, Debug, Serialize)]
pub struct TableRow {
    pub recipe: String,
    pub demo: bool,
    pub method: String,
    pub seeds: usize,
    pub success: Stat,
    pub collision: Stat,
    pub danger: Stat,
    pub time: Stat,
    pub reward: Stat,
    pub paper: PaperRow,
    /// Test episodes of each run.
    pub test_episodes: u64,
    /// Wall time of each run (s), in seed order.
    pub wall_seconds: Vec<f64>,
    pub runs: Vec<String>,
}

/// Student's t quantile t_{0.975, df}.
fn t975(df: usize) -> f64 {
    const T: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
        2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
        2.052, 2.048, 2.045, 2.042,
    ];
    if df == 0 {
        f64::NAN
    } else {
        T.get(df - 1).copied().unwrap_or(1.96)
    }
}

/// Mean and 95% half-width of the values present.
pub fn stat(values: &[Option<f64>]) -> Stat {
    let v: Vec<f64> = values.iter().flatten().copied().collect();
    let n = v.len();
    if n == 0 {
        return Stat {
            mean: None,
            ci95: None,
            n,
        };
    }
    let mean = v.iter().sum::<f64>() / n as f64;
    let ci95 = (n >= 2).then(|| {
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
        t975(n - 1) * (var / n as f64).sqrt()
    });
    Stat {
        mean: Some(mean),
        ci95,
        n,
    }
}

/// The run folder of `recipe` and `seed`.
pub fn run_dir(out: &Path, recipe: &str, seed: u64) -> PathBuf {
    out.join(format!("{recipe}-seed{seed}"))
}

/// The resolved configuration of one run of the table.
pub fn run_config(r: &Recipe, seed: u64, opts: &ReproduceOptions) -> Result<RunConfig, LearnError> {
    let mut sets = vec![format!("seed={seed}")];
    if let Some(e) = opts.episodes {
        sets.push(format!("train.episodes={e}"));
    }
    sets.extend(opts.sets.iter().cloned());
    RunConfig::from_toml(r.toml, &format!("configs/{}.toml", r.name), &sets)
}

/// Reads a finished run's `test.json`; `None` if the run is not finished.
pub fn read_test(dir: &Path) -> Result<Option<TestReport>, LearnError> {
    let p = dir.join("test.json");
    if !p.exists() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(&p).map_err(|e| LearnError::io(&p, e))?;
    serde_json::from_str(&text).map(Some).map_err(|e| {
        LearnError::run(
            &p,
            format!("corrupt test.json ({e}); delete this run folder to redo the run"),
        )
    })
}

/// Which recipes `opts` selects; unknown names are an error.
pub fn selected(opts: &ReproduceOptions) -> Result<Vec<Recipe>, LearnError> {
    for o in &opts.only {
        if !RECIPES.iter().any(|r| r.name == o) {
            let names: Vec<&str> = RECIPES.iter().map(|r| r.name).collect();
            return Err(LearnError::Config {
                source_name: "--only".into(),
                message: format!("unknown recipe `{o}` (allowed: {})", names.join(", ")),
            });
        }
    }
    Ok(RECIPES
        .iter()
        .filter(|r| opts.only.is_empty() || opts.only.iter().any(|o| o == r.name))
        .copied()
        .collect())
}

/// What `reproduce` tells its caller about each run.
#[derive(Clone, Debug)]
pub enum RunEvent<'a> {
    Skipped {
        dir: &'a Path,
    },
    Started {
        dir: &'a Path,
        resumed: bool,
    },
    Progress {
        dir: &'a Path,
        progress: &'a Progress,
    },
    Finished {
        dir: &'a Path,
        report: &'a TestReport,
    },
}

/// Runs (or resumes, or skips) every selected run, then writes the table.
pub fn reproduce(
    opts: &ReproduceOptions,
    on_event: &mut dyn FnMut(RunEvent),
) -> Result<Vec<TableRow>, LearnError> {
    std::fs::create_dir_all(&opts.out).map_err(|e| LearnError::io(&opts.out, e))?;
    let recipes = selected(opts)?;
    for r in &recipes {
        for seed in 0..opts.seeds {
            let dir = run_dir(&opts.out, r.name, seed);
            if read_test(&dir)?.is_some() {
                on_event(RunEvent::Skipped { dir: &dir });
                continue;
            }
            let cfg = run_config(r, seed, opts)?;
            let resume = dir.join("config.toml").exists();
            on_event(RunEvent::Started {
                dir: &dir,
                resumed: resume,
            });
            let mut forward = |p: &Progress| {
                on_event(RunEvent::Progress {
                    dir: &dir,
                    progress: p,
                })
            };
            train(
                &cfg,
                &dir,
                TrainOptions {
                    resume,
                    stop_after: None,
                    progress: Some(&mut forward),
                },
            )?;
            let report = read_test(&dir)?
                .ok_or_else(|| LearnError::run(&dir, "no test.json after training"))?;
            on_event(RunEvent::Finished {
                dir: &dir,
                report: &report,
            });
        }
    }
    let rows = table(opts)?;
    write_table(&opts.out, &rows)?;
    Ok(rows)
}

/// The table from whatever runs are finished in `opts.out`, for every recipe (not only the
/// selected ones, so that a table computed over several sittings is whole); rows with no
/// finished run are left out.
pub fn table(opts: &ReproduceOptions) -> Result<Vec<TableRow>, LearnError> {
    let mut rows = Vec::new();
    for r in RECIPES {
        let mut reports = Vec::new();
        let mut runs = Vec::new();
        for seed in 0..opts.seeds {
            let dir = run_dir(&opts.out, r.name, seed);
            if let Some(t) = read_test(&dir)? {
                reports.push(t);
                runs.push(dir.display().to_string());
            }
        }
        if reports.is_empty() {
            continue;
        }
        let col = |f: &dyn Fn(&TestReport) -> Option<f64>| -> Vec<Option<f64>> {
            reports.iter().map(f).collect()
        };
        rows.push(TableRow {
            recipe: r.name.to_string(),
            demo: r.demo,
            method: r.method.to_string(),
            seeds: reports.len(),
            success: stat(&col(&|t| Some(t.metrics.success_rate))),
            collision: stat(&col(&|t| Some(t.metrics.collision_rate))),
            danger: stat(&col(&|t| Some(t.metrics.danger_per_episode))),
            time: stat(&col(&|t| t.metrics.nav_time)),
            reward: stat(&col(&|t| Some(t.metrics.discounted_reward))),
            paper: r.paper,
            test_episodes: reports[0].metrics.episodes,
            wall_seconds: reports.iter().map(|t| t.run_wall_seconds).collect(),
            runs,
        });
    }
    Ok(rows)
}

fn cell(s: &Stat, digits: usize) -> String {
    match (s.mean, s.ci95) {
        (None, _) => "—".to_string(),
        (Some(m), None) => format!("{m:.digits$}"),
        (Some(m), Some(c)) => format!("{m:.digits$} ± {c:.digits$}"),
    }
}

/// The table as Markdown.
pub fn markdown(rows: &[TableRow]) -> String {
    let mut s = String::from(
        "| Demo | Method | Success | Collision | Danger | Time (s) | Reward | Paper (S / C / D / T / R) | Seeds | Wall time per run |\n\
         |---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let p = &r.paper;
        let wall: Vec<String> = r
            .wall_seconds
            .iter()
            .map(|&w| {
                if w < 120.0 {
                    format!("{w:.0} s")
                } else {
                    format!("{:.0} min", w / 60.0)
                }
            })
            .collect();
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {:.2} / {:.2} / {:.2} / {} / {:.4} | {} | {} |\n",
            if r.demo { "use" } else { "not use" },
            r.method,
            cell(&r.success, 3),
            cell(&r.collision, 3),
            cell(&r.danger, 2),
            cell(&r.time, 2),
            cell(&r.reward, 4),
            p.success,
            p.collision,
            p.danger,
            p.time.map_or("—".to_string(), |t| format!("{t:.2}")),
            p.reward,
            r.seeds,
            wall.join(", "),
        ));
    }
    let episodes = rows.first().map_or(500, |r| r.test_episodes);
    s.push_str(&format!(
        "\nMeans over seeds ± half-width of the 95% Student-t interval; {episodes} test episodes \
         per run. Danger = Danger steps per episode (the paper's definition); time = mean \
         navigation time of successful episodes.\n"
    ));
    s
}

/// Writes `table1.md` and `table1.json` into `out`.
pub fn write_table(out: &Path, rows: &[TableRow]) -> Result<(), LearnError> {
    write_atomic(&out.join("table1.md"), markdown(rows).as_bytes())?;
    let json = serde_json::to_string_pretty(rows).expect("serialisable");
    write_atomic(&out.join("table1.json"), json.as_bytes())
}
