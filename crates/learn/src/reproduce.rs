//! `reproduce`: a results table — every recipe for K seeds, one `train` run each, then
//! `<table>.md` and `<table>.json` with the mean and a 95% confidence interval over seeds
//! beside the published numbers. Three tables ([`Table`]): the paper's Table I
//! ([`RECIPES`], `table1.md`), the SARL paper's comparison of CrowdNav's family
//! ([`CROWDNAV_RECIPES`], `crowdnav.md`: ORCA, computed on the spot since it learns nothing,
//! then CADRL, LSTM-RL, SARL, OM-SARL and SARL with a unicycle robot), and the policy-gradient
//! benchmarks of `configs/ppo/` ([`PPO_RECIPES`], `ppo.md`: PPO in the paper's world, DS-RNN,
//! CrowdNav++, HEIGHT, and herd's SARL in DS-RNN's world, with timeout and CrowdNav++'s
//! intrusion ratio beside success, collision and time).
//!
//! `--episodes` sets the value learner's RL episodes per stage; a PPO recipe has none (its
//! budget is `train.total_steps`), so asking for it with a PPO recipe selected is refused
//! before anything trains ([`check_options`]).
//!
//! Resumable: a run whose `test.json` exists is finished and skipped (if its `config.toml`
//! is the configuration asked for; otherwise an error, never a silent mix of protocols); a
//! run folder with a `config.toml` but no `test.json` is resumed from its checkpoint;
//! anything else starts. A `test.json` that does not parse is an error naming it, never
//! silently mixed in. A `stop` flag (Ctrl-C) stops the run in progress with a checkpoint,
//! as `train`'s does, and the table is not written: [`Reproduced::Stopped`].
//!
//! The interval is `mean ± t_{0.975, n−1}·s/√n` (Student's t, s the sample standard
//! deviation); with one seed there is none.

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::config::{Learning, RunConfig};
use crate::error::{LearnError, write_atomic};
use crate::learner::train;
use crate::trainer::{Progress, TestReport, TrainEnd, TrainOptions};

/// A paper's values of one row: success, collision, danger, time (s), reward, intrusion
/// ratio (`None`: not published).
#[derive(Clone, Copy, Debug, Serialize)]
pub struct PaperRow {
    pub success: f64,
    pub collision: Option<f64>,
    pub danger: Option<f64>,
    pub time: Option<f64>,
    pub reward: Option<f64>,
    /// CrowdNav++'s intrusion ratio (a fraction; it prints it ×100 as a %); not written
    /// when none is published, so the other tables' JSON keeps its bytes.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub intrusion: Option<f64>,
}

/// One recipe of a table.
#[derive(Clone, Copy, Debug)]
pub struct Recipe {
    /// File stem in the table's config folder and run-folder prefix.
    pub name: &'static str,
    /// Uses demonstrations (Table I's first column).
    pub demo: bool,
    /// The method as the paper writes it.
    pub method: &'static str,
    /// The recipe's TOML (the same text as `configs/…/<name>.toml`).
    pub toml: &'static str,
    /// The published numbers (`None`: a row the paper does not have).
    pub paper: Option<PaperRow>,
    /// How the published numbers read when the paper gives ranges.
    pub paper_text: Option<&'static str>,
}

impl Recipe {
    /// Whether it trains with PPO (`[train] algorithm = "ppo"`; else the value learner).
    pub fn is_ppo(&self) -> Result<bool, LearnError> {
        let cfg = RunConfig::from_toml(self.toml, self.name, &[])?;
        Ok(matches!(cfg.train, Learning::Ppo(_)))
    }
}

/// Which table to reproduce.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Table {
    /// The paper's Table I (SARL with and without demonstrations, HER, RS, CL).
    #[default]
    Table1,
    /// The SARL paper's Table I: CrowdNav's policy family in CrowdNav's protocol.
    Crowdnav,
    /// The policy-gradient benchmarks of `configs/ppo/` (PROTOCOLS.md): PPO in the paper's
    /// world, DS-RNN, CrowdNav++, HEIGHT, and herd's SARL in DS-RNN's world.
    Ppo,
}

impl Table {
    /// Its recipes, in the paper's order.
    pub fn recipes(self) -> &'static [Recipe] {
        match self {
            Table::Table1 => &RECIPES,
            Table::Crowdnav => &CROWDNAV_RECIPES,
            Table::Ppo => &PPO_RECIPES,
        }
    }

    /// Stem of its files (`table1.md`, `crowdnav.json`).
    pub fn stem(self) -> &'static str {
        match self {
            Table::Table1 => "table1",
            Table::Crowdnav => "crowdnav",
            Table::Ppo => "ppo",
        }
    }

    /// Where its recipes' TOML files are.
    pub fn config_dir(self) -> &'static str {
        match self {
            Table::Table1 => "configs",
            Table::Crowdnav => "configs/crowdnav",
            Table::Ppo => "configs/ppo",
        }
    }
}

impl std::str::FromStr for Table {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "table1" => Ok(Table::Table1),
            "crowdnav" => Ok(Table::Crowdnav),
            "ppo" => Ok(Table::Ppo),
            _ => Err(format!(
                "unknown table `{s}` (allowed: table1, crowdnav, ppo)"
            )),
        }
    }
}

const fn published(success: f64, collision: f64, time: f64, reward: f64) -> Option<PaperRow> {
    Some(PaperRow {
        success,
        collision: Some(collision),
        danger: None,
        time: Some(time),
        reward: Some(reward),
        intrusion: None,
    })
}

/// The policy-gradient benchmarks (PROTOCOLS.md; README "Policy gradient"), in the order of
/// `configs/ppo/`'s table: PPO in the paper's world, the field's three PPO benchmarks with
/// their released numbers, then herd's SARL (a value learner) in DS-RNN's world.
pub const PPO_RECIPES: [Recipe; 5] = [
    Recipe {
        name: "paper",
        demo: false,
        method: "PPO, MLP (the paper's world)",
        toml: include_str!("../../../configs/ppo/paper.toml"),
        paper: None,
        paper_text: None,
    },
    Recipe {
        name: "dsrnn",
        demo: false,
        method: "PPO, DS-RNN",
        toml: include_str!("../../../configs/ppo/dsrnn.toml"),
        paper: Some(PaperRow {
            success: 0.90,
            collision: Some(0.10),
            danger: None,
            time: Some(10.06),
            reward: None,
            intrusion: None,
        }),
        paper_text: None,
    },
    Recipe {
        name: "crowdnav-pp",
        demo: false,
        method: "PPO, CrowdNav++ (constant-velocity predictions)",
        toml: include_str!("../../../configs/ppo/crowdnav-pp.toml"),
        paper: Some(PaperRow {
            success: 0.88,
            collision: Some(0.12),
            danger: None,
            time: Some(14.14),
            reward: None,
            intrusion: Some(0.0835),
        }),
        paper_text: Some("0.88 / 0.12 / 14.14 / 8.35 % (GST predictions)"),
    },
    Recipe {
        name: "height",
        demo: false,
        method: "PPO, HEIGHT",
        toml: include_str!("../../../configs/ppo/height.toml"),
        paper: Some(PaperRow {
            success: 0.89,
            collision: None,
            danger: None,
            time: None,
            reward: None,
            intrusion: None,
        }),
        paper_text: Some("≈ 0.89 success (approximate)"),
    },
    Recipe {
        name: "sarl-dsrnn",
        demo: true,
        method: "SARL, RL+IL (value learner; DS-RNN's world)",
        toml: include_str!("../../../configs/ppo/sarl-dsrnn.toml"),
        paper: None,
        paper_text: None,
    },
];

/// The SARL paper's comparison (Chen et al., ICRA 2019, Table I, invisible robot, 5
/// humans; POLICIES.md), in its order, plus SARL with a unicycle robot.
pub const CROWDNAV_RECIPES: [Recipe; 5] = [
    Recipe {
        name: "cadrl",
        demo: true,
        method: "CADRL",
        toml: include_str!("../../../configs/crowdnav/cadrl.toml"),
        paper: published(0.78, 0.22, 10.80, 0.222),
        paper_text: None,
    },
    Recipe {
        name: "lstm-rl",
        demo: true,
        method: "LSTM-RL",
        toml: include_str!("../../../configs/crowdnav/lstm-rl.toml"),
        paper: published(0.95, 0.03, 11.82, 0.279),
        paper_text: None,
    },
    Recipe {
        name: "sarl",
        demo: true,
        method: "SARL",
        toml: include_str!("../../../configs/crowdnav/sarl.toml"),
        paper: published(0.99, 0.01, 10.55, 0.338),
        paper_text: Some("0.99–1.00 / 0.00–0.01 / 10.55 / 0.338"),
    },
    Recipe {
        name: "om-sarl",
        demo: true,
        method: "OM-SARL",
        toml: include_str!("../../../configs/crowdnav/om-sarl.toml"),
        paper: published(1.00, 0.00, 10.46, 0.342),
        paper_text: None,
    },
    Recipe {
        name: "sarl-unicycle",
        demo: true,
        method: "SARL, unicycle",
        toml: include_str!("../../../configs/crowdnav/sarl-unicycle.toml"),
        paper: None,
        paper_text: None,
    },
];

/// The SARL paper's ORCA row: success, collision, time (no reward published).
pub const CROWDNAV_ORCA: PaperRow = PaperRow {
    success: 0.43,
    collision: Some(0.57),
    danger: None,
    time: Some(10.86),
    reward: None,
    intrusion: None,
};

/// The six rows of Table I, in the paper's order.
pub const RECIPES: [Recipe; 6] = [
    Recipe {
        name: "rl-demo",
        demo: true,
        method: "RL",
        toml: include_str!("../../../configs/rl-demo.toml"),
        paper: Some(PaperRow {
            success: 1.00,
            collision: Some(0.00),
            danger: Some(0.47),
            time: Some(10.58),
            reward: Some(0.3342),
            intrusion: None,
        }),
        paper_text: None,
    },
    Recipe {
        name: "rl-il-demo",
        demo: true,
        method: "RL+IL",
        toml: include_str!("../../../configs/rl-il-demo.toml"),
        paper: Some(PaperRow {
            success: 1.00,
            collision: Some(0.00),
            danger: Some(0.23),
            time: Some(10.72),
            reward: Some(0.3320),
            intrusion: None,
        }),
        paper_text: None,
    },
    Recipe {
        name: "rl-her-demo",
        demo: true,
        method: "RL+HER",
        toml: include_str!("../../../configs/rl-her-demo.toml"),
        paper: Some(PaperRow {
            success: 1.00,
            collision: Some(0.00),
            danger: Some(0.17),
            time: Some(10.57),
            reward: Some(0.3370),
            intrusion: None,
        }),
        paper_text: None,
    },
    Recipe {
        name: "rl",
        demo: false,
        method: "RL",
        toml: include_str!("../../../configs/rl.toml"),
        paper: Some(PaperRow {
            success: 0.00,
            collision: Some(0.00),
            danger: Some(0.00),
            time: None,
            reward: Some(0.0),
            intrusion: None,
        }),
        paper_text: None,
    },
    Recipe {
        name: "rl-rs",
        demo: false,
        method: "RL+RS",
        toml: include_str!("../../../configs/rl-rs.toml"),
        paper: Some(PaperRow {
            success: 0.78,
            collision: Some(0.22),
            danger: Some(1.23),
            time: Some(11.48),
            reward: Some(0.1420),
            intrusion: None,
        }),
        paper_text: None,
    },
    Recipe {
        name: "rl-her-cl",
        demo: false,
        method: "RL+HER+CL",
        toml: include_str!("../../../configs/rl-her-cl.toml"),
        paper: Some(PaperRow {
            success: 0.97,
            collision: Some(0.03),
            danger: Some(0.27),
            time: Some(12.32),
            reward: Some(0.2642),
            intrusion: None,
        }),
        paper_text: None,
    },
];

/// What to reproduce.
#[derive(Clone, Debug)]
pub struct ReproduceOptions {
    /// Which table.
    pub table: Table,
    pub seeds: u64,
    /// RL episodes per stage (the paper's 10,000 unless set).
    pub episodes: Option<u64>,
    pub out: PathBuf,
    /// Only these recipes (all when empty).
    pub only: Vec<String>,
    /// Extra `--set` overrides for every run.
    pub sets: Vec<String>,
    /// Train only this seed (one cell per selected recipe: what a cluster worker runs);
    /// the table still covers seeds `0..max(seeds, seed + 1)` that are finished.
    pub seed: Option<u64>,
}

impl ReproduceOptions {
    /// The seeds this call trains.
    pub fn seeds_to_train(&self) -> std::ops::Range<u64> {
        match self.seed {
            Some(k) => k..k + 1,
            None => 0..self.seeds,
        }
    }

    /// The seeds the table covers.
    pub fn seeds_to_table(&self) -> std::ops::Range<u64> {
        0..self.seed.map_or(self.seeds, |k| self.seeds.max(k + 1))
    }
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
    /// Timeout rate (the PPO table only; not written for the others, whose JSON keeps its
    /// bytes).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub timeout: Option<Stat>,
    /// CrowdNav++'s intrusion ratio, a fraction, over the runs whose `test.json` has it (the
    /// PPO table only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub intrusion: Option<Stat>,
    pub paper: Option<PaperRow>,
    /// The published numbers as the paper writes them, where it gives ranges.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub paper_text: Option<String>,
    /// Test episodes of each run.
    pub test_episodes: u64,
    /// Wall time of each run (s), in seed order.
    pub wall_seconds: Vec<f64>,
    pub runs: Vec<String>,
}

/// Student's t quantile t_{0.975, df}: tabled to 30 degrees of freedom, past that the
/// Cornish–Fisher expansion in 1/df about the normal quantile z = 1.95996 (four terms,
/// within 0.0001 of the exact quantile from 30 on).
fn t975(df: usize) -> f64 {
    const T: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
        2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
        2.052, 2.048, 2.045, 2.042,
    ];
    if df == 0 {
        return f64::NAN;
    }
    if let Some(&t) = T.get(df - 1) {
        return t;
    }
    let (z, v) = (1.959_963_984_540_054_f64, df as f64);
    let terms = [
        (z.powi(3) + z) / 4.0,
        (5.0 * z.powi(5) + 16.0 * z.powi(3) + 3.0 * z) / 96.0,
        (3.0 * z.powi(7) + 19.0 * z.powi(5) + 17.0 * z.powi(3) - 15.0 * z) / 384.0,
        (79.0 * z.powi(9) + 776.0 * z.powi(7) + 1482.0 * z.powi(5)
            - 1920.0 * z.powi(3)
            - 945.0 * z)
            / 92160.0,
    ];
    z + terms
        .iter()
        .enumerate()
        .map(|(k, c)| c / v.powi(k as i32 + 1))
        .sum::<f64>()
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

/// The resolved configuration of one run of the table. `--episodes` (the value learner's
/// RL episodes per stage) with a PPO recipe is an error: PPO's budget is env steps.
pub fn run_config(r: &Recipe, seed: u64, opts: &ReproduceOptions) -> Result<RunConfig, LearnError> {
    let source = format!("{}/{}.toml", opts.table.config_dir(), r.name);
    let mut sets = vec![format!("seed={seed}")];
    if let Some(e) = opts.episodes {
        if r.is_ppo()? {
            return Err(episodes_with_ppo(r));
        }
        sets.push(format!("train.episodes={e}"));
    }
    sets.extend(opts.sets.iter().cloned());
    RunConfig::from_toml(r.toml, &source, &sets)
}

fn episodes_with_ppo(r: &Recipe) -> LearnError {
    LearnError::Config {
        source_name: "--episodes".into(),
        message: format!(
            "recipe `{}` trains with PPO, whose budget is env steps, not RL episodes per \
             stage; leave --episodes out (or give PPO's budget with --set \
             train.total_steps=N and --only the PPO recipes)",
            r.name
        ),
    }
}

/// Resolves every run `opts` trains (recipe, seed, folder, configuration) before anything
/// trains, so that a bad option, `--set` or finished folder made with another
/// configuration is refused up front rather than after hours of the runs before it.
pub fn check_options(opts: &ReproduceOptions) -> Result<Vec<(PathBuf, RunConfig)>, LearnError> {
    let mut plan = Vec::new();
    for r in selected(opts)? {
        for seed in opts.seeds_to_train() {
            let dir = run_dir(&opts.out, r.name, seed);
            let cfg = run_config(&r, seed, opts)?;
            if read_test(&dir)?.is_some() {
                same_config(&dir, &cfg)?;
            }
            plan.push((dir, cfg));
        }
    }
    Ok(plan)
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

/// A finished run counts for the table only if it was made with the configuration asked
/// for now: `--episodes 300` must not table 10,000-episode runs as 300-episode ones.
fn same_config(dir: &Path, cfg: &RunConfig) -> Result<(), LearnError> {
    let path = dir.join("config.toml");
    let made = RunConfig::load(&path, &[])?;
    if &made != cfg {
        return Err(LearnError::run(
            &path,
            "this finished run was made with another configuration than the one asked for \
             (--episodes, --set or the recipe differ); ask for the same, or reproduce into \
             another --out folder",
        ));
    }
    Ok(())
}

/// Which recipes `opts` selects; unknown names are an error.
pub fn selected(opts: &ReproduceOptions) -> Result<Vec<Recipe>, LearnError> {
    let recipes = opts.table.recipes();
    for o in &opts.only {
        if !recipes.iter().any(|r| r.name == o) {
            let names: Vec<&str> = recipes.iter().map(|r| r.name).collect();
            return Err(LearnError::Config {
                source_name: "--only".into(),
                message: format!("unknown recipe `{o}` (allowed: {})", names.join(", ")),
            });
        }
    }
    Ok(recipes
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

/// How a [`reproduce`] call ended.
#[derive(Debug)]
pub enum Reproduced {
    /// Every selected run finished; the table's rows (also written to the table's files).
    Table(Vec<TableRow>),
    /// `stop` was set: the run in `dir` stopped after `episodes` RL episodes with a
    /// checkpoint (the same call again resumes it); no table was written.
    Stopped { dir: PathBuf, episodes: u64 },
}

/// Runs (or resumes, or skips) every selected run, then writes the table; `stop` (set by a
/// Ctrl-C handler) stops the run in progress at the end of its episode, with a checkpoint.
pub fn reproduce(
    opts: &ReproduceOptions,
    on_event: &mut dyn FnMut(RunEvent),
    stop: Option<&std::sync::atomic::AtomicBool>,
) -> Result<Reproduced, LearnError> {
    let plan = check_options(opts)?;
    std::fs::create_dir_all(&opts.out).map_err(|e| LearnError::io(&opts.out, e))?;
    for (dir, cfg) in plan {
        if read_test(&dir)?.is_some() {
            on_event(RunEvent::Skipped { dir: &dir });
            continue;
        }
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
        let end = train(
            &cfg,
            &dir,
            TrainOptions {
                resume,
                progress: Some(&mut forward),
                stop,
            },
        )?;
        if let TrainEnd::Stopped { episodes } = end {
            return Ok(Reproduced::Stopped { dir, episodes });
        }
        let report =
            read_test(&dir)?.ok_or_else(|| LearnError::run(&dir, "no test.json after training"))?;
        on_event(RunEvent::Finished {
            dir: &dir,
            report: &report,
        });
    }
    let rows = table(opts)?;
    write_table(opts.table, &opts.out, &rows)?;
    Ok(Reproduced::Table(rows))
}

/// The table from whatever runs are finished in `opts.out`, for every recipe (not only the
/// selected ones, so that a table computed over several sittings is whole); rows with no
/// finished run are left out.
pub fn table(opts: &ReproduceOptions) -> Result<Vec<TableRow>, LearnError> {
    let mut rows = Vec::new();
    for r in opts.table.recipes() {
        let mut reports = Vec::new();
        let mut runs = Vec::new();
        for seed in opts.seeds_to_table() {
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
            timeout: (opts.table == Table::Ppo)
                .then(|| stat(&col(&|t| Some(t.metrics.timeout_rate)))),
            intrusion: (opts.table == Table::Ppo)
                .then(|| stat(&col(&|t| t.metrics.intrusion_ratio))),
            paper: r.paper,
            paper_text: r.paper_text.map(str::to_string),
            test_episodes: reports[0].metrics.episodes,
            wall_seconds: reports.iter().map(|t| t.run_wall_seconds).collect(),
            runs,
        });
    }
    if opts.table == Table::Crowdnav && !rows.is_empty() {
        let episodes = rows[0].test_episodes;
        rows.insert(0, orca_row(episodes)?);
    }
    Ok(rows)
}

/// The ORCA robot on the first `episodes` test cases: it learns nothing, so its row is
/// computed, not trained (a second or two).
fn orca_row(episodes: u64) -> Result<TableRow, LearnError> {
    let mut orca = herd_sim::OrcaPolicy::new(0.0);
    let env = herd_sim::EnvConfig::default();
    let start = std::time::Instant::now();
    let m = herd_sim::evaluate(&env, &mut orca, herd_sim::Phase::Test, 0..episodes, &mut [])?;
    let one = |v: f64| stat(&[Some(v)]);
    Ok(TableRow {
        recipe: "orca".into(),
        demo: false,
        method: "ORCA".into(),
        seeds: 0,
        success: one(m.success_rate),
        collision: one(m.collision_rate),
        danger: one(m.danger_per_episode),
        time: stat(&[m.nav_time]),
        reward: one(m.discounted_reward),
        timeout: None,
        intrusion: None,
        paper: Some(CROWDNAV_ORCA),
        paper_text: None,
        test_episodes: m.episodes,
        wall_seconds: vec![start.elapsed().as_secs_f64()],
        runs: Vec::new(),
    })
}

/// A table cell: `mean ± half-width` to `digits` decimals, the mean alone with one value,
/// `—` with none.
pub fn cell(s: &Stat, digits: usize) -> String {
    match (s.mean, s.ci95) {
        (None, _) => "—".to_string(),
        (Some(m), None) => format!("{m:.digits$}"),
        (Some(m), Some(c)) => format!("{m:.digits$} ± {c:.digits$}"),
    }
}

fn wall(r: &TableRow) -> String {
    let w: Vec<String> = r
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
    w.join(", ")
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or("—".to_string(), |x| format!("{x:.digits$}"))
}

/// Table I as Markdown.
pub fn markdown(rows: &[TableRow]) -> String {
    let mut s = String::from(
        "| Demo | Method | Success | Collision | Danger | Time (s) | Reward | Paper (S / C / D / T / R) | Seeds | Wall time per run |\n\
         |---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let paper = r.paper.map_or("—".to_string(), |p| {
            format!(
                "{:.2} / {} / {} / {} / {}",
                p.success,
                opt(p.collision, 2),
                opt(p.danger, 2),
                opt(p.time, 2),
                opt(p.reward, 4)
            )
        });
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {paper} | {} | {} |\n",
            if r.demo { "use" } else { "not use" },
            r.method,
            cell(&r.success, 3),
            cell(&r.collision, 3),
            cell(&r.danger, 2),
            cell(&r.time, 2),
            cell(&r.reward, 4),
            r.seeds,
            wall(r),
        ));
    }
    s.push_str(&footnote(rows));
    s
}

fn footnote(rows: &[TableRow]) -> String {
    let episodes = rows.first().map_or(500, |r| r.test_episodes);
    format!(
        "\nMeans over seeds ± half-width of the 95% Student-t interval; {episodes} test episodes \
         per run. Danger = Danger steps per episode (the paper's definition); time = mean \
         navigation time of successful episodes.\n"
    )
}

/// A row's published cell: the paper's own text, or its numbers as `success / collision /
/// time / last`, or — for a row the paper does not have.
fn published_cell(r: &TableRow, last: impl Fn(&PaperRow) -> String) -> String {
    match (&r.paper_text, r.paper) {
        (Some(t), _) => t.clone(),
        (None, Some(p)) => format!(
            "{:.2} / {} / {} / {}",
            p.success,
            opt(p.collision, 2),
            opt(p.time, 2),
            last(&p)
        ),
        (None, None) => "—".to_string(),
    }
}

/// The SARL paper's comparison as Markdown: success, collision, time and reward beside the
/// published ones (which give no danger), then herd's danger.
pub fn markdown_crowdnav(rows: &[TableRow]) -> String {
    let mut s = String::from(
        "| Method | Success | Collision | Time (s) | Reward | Danger | Published (S / C / T / R) | Seeds | Wall time per run |\n\
         |---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let paper = published_cell(r, |p| opt(p.reward, 3));
        let seeds = if r.runs.is_empty() {
            "—".to_string()
        } else {
            r.seeds.to_string()
        };
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {paper} | {seeds} | {} |\n",
            r.method,
            cell(&r.success, 3),
            cell(&r.collision, 3),
            cell(&r.time, 2),
            cell(&r.reward, 4),
            cell(&r.danger, 2),
            wall(r),
        ));
    }
    s.push_str(&footnote(rows));
    s.push_str(
        "ORCA is computed, not trained (it learns nothing). Published: Chen et al., \
         \"Crowd-Robot Interaction\", ICRA 2019, Table I (invisible robot, 5 humans), from \
         secondary summaries.\n",
    );
    s
}

/// The policy-gradient benchmarks as Markdown: success, collision, timeout, time and
/// intrusion (%) beside the published ones, then reward and danger.
pub fn markdown_ppo(rows: &[TableRow]) -> String {
    let mut s = String::from(
        "| Method | Success | Collision | Timeout | Time (s) | Intrusion (%) | Reward | Danger | Published (S / C / T / intrusion) | Seeds | Wall time per run |\n\
         |---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let none = Stat {
        mean: None,
        ci95: None,
        n: 0,
    };
    for r in rows {
        let paper = published_cell(r, |p| {
            p.intrusion
                .map_or("—".into(), |i| format!("{:.2} %", 100.0 * i))
        });
        let intrusion = r.intrusion.as_ref().unwrap_or(&none);
        let percent = Stat {
            mean: intrusion.mean.map(|m| 100.0 * m),
            ci95: intrusion.ci95.map(|c| 100.0 * c),
            n: intrusion.n,
        };
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {paper} | {} | {} |\n",
            r.method,
            cell(&r.success, 3),
            cell(&r.collision, 3),
            cell(r.timeout.as_ref().unwrap_or(&none), 3),
            cell(&r.time, 2),
            cell(&percent, 2),
            cell(&r.reward, 4),
            cell(&r.danger, 2),
            r.seeds,
            wall(r),
        ));
    }
    s.push_str(&footnote(rows));
    s.push_str(
        "Each recipe is tested on herd's 500 test cases of its own world (`configs/ppo/`); \
         intrusion is CrowdNav++'s ratio (per episode the share of steps with a visible human \
         within 0.6 m over its next 5 steps, averaged), measured only in its world. Published: \
         the released models of DS-RNN (ICRA 2021) and CrowdNav++ (ICRA 2023, GST predictor; \
         herd's recipe uses constant-velocity predictions), HEIGHT's paper (a secondary \
         reading); PPO in the paper's world and SARL in DS-RNN's world have no published row. \
         Learning curves: figures/curves (the PPO recipes, against env steps) and \
         figures/curves-sarl-dsrnn (the value learner, against RL episodes).\n",
    );
    s
}

/// The table of `table` as Markdown.
pub fn markdown_of(table: Table, rows: &[TableRow]) -> String {
    match table {
        Table::Table1 => markdown(rows),
        Table::Crowdnav => markdown_crowdnav(rows),
        Table::Ppo => markdown_ppo(rows),
    }
}

/// Writes `<stem>.md` and `<stem>.json` of `table` into `out`.
pub fn write_table(table: Table, out: &Path, rows: &[TableRow]) -> Result<(), LearnError> {
    let stem = table.stem();
    let md = markdown_of(table, rows);
    write_atomic(&out.join(format!("{stem}.md")), md.as_bytes())?;
    let json = serde_json::to_string_pretty(rows).expect("serialisable");
    write_atomic(&out.join(format!("{stem}.json")), json.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::{
        PPO_RECIPES, ReproduceOptions, Table, check_options, markdown_ppo, run_config, stat, t975,
    };
    use crate::config::Learning;

    fn ppo_opts(episodes: Option<u64>, only: &[&str]) -> ReproduceOptions {
        ReproduceOptions {
            table: Table::Ppo,
            seeds: 1,
            episodes,
            out: std::env::temp_dir().join("herd-reproduce-ppo-unit-none"),
            only: only.iter().map(|s| s.to_string()).collect(),
            sets: Vec::new(),
            seed: None,
        }
    }

    /// The PPO table is `configs/ppo/`: one recipe per file, each with that file's text, in
    /// README's order, the PPO ones PPO and `sarl-dsrnn` the value learner.
    #[test]
    fn ppo_recipes_are_the_files_of_configs_ppo() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/ppo");
        let names: Vec<&str> = PPO_RECIPES.iter().map(|r| r.name).collect();
        assert_eq!(
            names,
            ["paper", "dsrnn", "crowdnav-pp", "height", "sarl-dsrnn"]
        );
        let mut files: Vec<String> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .filter(|f| f.ends_with(".toml"))
            .collect();
        files.sort();
        let mut want: Vec<String> = names.iter().map(|n| format!("{n}.toml")).collect();
        want.sort();
        assert_eq!(
            files, want,
            "a configs/ppo file without a recipe, or the reverse"
        );
        for r in &PPO_RECIPES {
            let text = std::fs::read_to_string(dir.join(format!("{}.toml", r.name))).unwrap();
            assert_eq!(r.toml, text, "{}", r.name);
            let cfg = run_config(r, 0, &ppo_opts(None, &[])).unwrap();
            let ppo = matches!(cfg.train, Learning::Ppo(_));
            assert_eq!(ppo, r.name != "sarl-dsrnn", "{}", r.name);
            assert_eq!(r.is_ppo().unwrap(), ppo, "{}", r.name);
        }
        assert_eq!(
            ("ppo".parse::<Table>(), Table::Ppo.stem()),
            (Ok(Table::Ppo), "ppo")
        );
        assert_eq!(Table::Ppo.config_dir(), "configs/ppo");
        assert!("ppx".parse::<Table>().unwrap_err().contains("ppo"));
    }

    /// The published rows of PROTOCOLS.md: DS-RNN's and CrowdNav++'s released models,
    /// HEIGHT's approximate success; none for PPO in the paper's world or SARL in DS-RNN's.
    #[test]
    fn ppo_recipes_carry_the_published_numbers() {
        let paper = |name: &str| PPO_RECIPES.iter().find(|r| r.name == name).unwrap().paper;
        let d = paper("dsrnn").unwrap();
        assert_eq!(
            (d.success, d.collision, d.time),
            (0.90, Some(0.10), Some(10.06))
        );
        assert_eq!(d.intrusion, None);
        let c = paper("crowdnav-pp").unwrap();
        assert_eq!(
            (c.success, c.collision, c.time),
            (0.88, Some(0.12), Some(14.14))
        );
        assert_eq!(c.intrusion, Some(0.0835));
        let h = paper("height").unwrap();
        assert_eq!((h.success, h.collision, h.time), (0.89, None, None));
        assert!(PPO_RECIPES[3].paper_text.unwrap().contains("approximate"));
        assert!(paper("paper").is_none() && paper("sarl-dsrnn").is_none());
    }

    /// `--episodes` is the value learner's RL episodes per stage: with a PPO recipe
    /// selected it is refused before anything runs, naming the option, the recipe and the
    /// fix; with only the value recipe it sets its episodes.
    #[test]
    fn episodes_with_a_ppo_recipe_is_refused_naming_the_option_and_the_fix() {
        let e = check_options(&ppo_opts(Some(300), &[]))
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("--episodes: recipe `paper` trains with PPO")
                && e.contains("train.total_steps")
                && !e.contains('\n'),
            "{e}"
        );
        let plan = check_options(&ppo_opts(Some(300), &["sarl-dsrnn"])).unwrap();
        assert_eq!(plan.len(), 1);
        assert_eq!(plan[0].1.train.value().unwrap().episodes, 300);
    }

    #[test]
    fn ppo_markdown_has_timeout_and_intrusion_columns() {
        let md = markdown_ppo(&[]);
        let head = md.lines().next().unwrap();
        for col in [
            "Success",
            "Collision",
            "Timeout",
            "Time (s)",
            "Intrusion (%)",
        ] {
            assert!(head.contains(col), "{head}");
        }
        assert!(md.contains("figures/curves-sarl-dsrnn"), "{md}");
    }

    /// Past its table's 30 degrees of freedom `t975` fell back to the normal quantile 1.96,
    /// a step down from t(30) = 2.042 that made intervals over 31–120 values up to 4 %
    /// too narrow. Exact quantiles: t(40) = 2.0211, t(60) = 2.0003, t(120) = 1.9799.
    #[test]
    fn t975_past_30_degrees_of_freedom_is_not_the_normal_quantile() {
        for (df, exact) in [(31, 2.0395), (40, 2.0211), (60, 2.0003), (120, 1.9799)] {
            assert!((t975(df) - exact).abs() < 1e-4, "t975({df}) = {}", t975(df));
        }
        assert!(t975(30) > t975(31) && t975(31) > t975(1000) && t975(1000) > 1.96);
        assert!(t975(0).is_nan());
    }

    #[test]
    fn stat_is_the_mean_and_the_student_t_half_width_of_the_values_present() {
        let s = stat(&[Some(1.0), None, Some(2.0), Some(3.0)]);
        assert_eq!((s.mean, s.n), (Some(2.0), 3));
        let want = 4.303 / 3f64.sqrt();
        assert!((s.ci95.unwrap() - want).abs() < 1e-12, "{s:?}");
        let one = stat(&[Some(0.5)]);
        assert_eq!((one.mean, one.ci95, one.n), (Some(0.5), None, 1));
        assert_eq!(stat(&[None]).mean, None);
    }
}
