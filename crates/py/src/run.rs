//! Training and evaluation from Python: `herd train` and `herd test` as functions, running in
//! Rust with the GIL released. Metrics come back as JSON text, the same bytes `--json` prints.

use std::path::Path;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};

use herd_learn::reproduce::{ReproduceOptions, Table, markdown_of, run_config, selected};
use herd_learn::{Progress, RunConfig, TrainEnd, TrainOptions, load_policy};
use herd_sim::{EnvConfig, EpisodeSummary, Metrics, Phase};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::{guard, value_error};

/// One progress event as a dict (`"event"` names it).
fn progress_dict<'py>(py: Python<'py>, p: &Progress) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    match p {
        Progress::Init { stage, done, total } => {
            d.set_item("event", "init")?;
            d.set_item("stage", stage + 1)?;
            d.set_item("done", done)?;
            d.set_item("total", total)?;
        }
        Progress::Imitation { stage, epoch, loss } => {
            d.set_item("event", "imitation")?;
            d.set_item("stage", stage + 1)?;
            d.set_item("epoch", epoch + 1)?;
            d.set_item("loss", loss)?;
        }
        Progress::Episode {
            stage,
            stage_episode,
            episodes,
            epsilon,
            outcome,
            recent_success,
            ..
        } => {
            d.set_item("event", "episode")?;
            d.set_item("stage", stage + 1)?;
            d.set_item("episode", stage_episode)?;
            d.set_item("episodes", episodes)?;
            d.set_item("epsilon", epsilon)?;
            d.set_item("outcome", outcome.as_str())?;
            d.set_item("recent_success", recent_success)?;
        }
        Progress::Validation {
            stage,
            stage_episode,
            metrics,
        } => {
            d.set_item("event", "validation")?;
            d.set_item("stage", stage + 1)?;
            d.set_item("episode", stage_episode)?;
            // A dict (as `herd test` returns), built from the same JSON `--json` prints.
            let text = serde_json::to_string(metrics).expect("serialisable");
            let metrics = py.import("json")?.call_method1("loads", (text,))?;
            d.set_item("metrics", metrics)?;
        }
        Progress::UpdateValidation { update, metrics } => {
            d.set_item("event", "validation")?;
            d.set_item("update", update)?;
            let text = serde_json::to_string(metrics).expect("serialisable");
            let metrics = py.import("json")?.call_method1("loads", (text,))?;
            d.set_item("metrics", metrics)?;
        }
        Progress::Update {
            update,
            updates,
            steps,
            episodes,
            success_rate,
            mean_return,
        } => {
            d.set_item("event", "update")?;
            d.set_item("update", update + 1)?;
            d.set_item("updates", updates)?;
            d.set_item("steps", steps)?;
            d.set_item("episodes", episodes)?;
            d.set_item("success_rate", success_rate)?;
            d.set_item("mean_return", mean_return)?;
        }
        Progress::Testing => d.set_item("event", "testing")?,
    }
    Ok(d)
}

/// Trains (or resumes) the run of `config_path` (None: SPEC's defaults) with `sets`
/// (`key=value` overrides) into `out`. Returns the test metrics as JSON, or raises what
/// stopped it (KeyboardInterrupt after a checkpoint that `resume=True` continues, or the
/// callback's exception).
/// `config_text` (a TOML text, e.g. from [`reproduce_config`]) replaces the file.
#[pyfunction]
#[pyo3(signature = (config_path, sets, out, resume=false, quick=false, on_progress=None, config_text=None))]
#[allow(clippy::too_many_arguments)]
pub fn train(
    py: Python<'_>,
    config_path: Option<&str>,
    sets: Vec<String>,
    out: &str,
    resume: bool,
    quick: bool,
    on_progress: Option<Py<PyAny>>,
    config_text: Option<&str>,
) -> PyResult<String> {
    guard(|| {
        let mut cfg = match (config_path, config_text) {
            (Some(p), _) => RunConfig::load(Path::new(p), &sets),
            (None, Some(text)) => RunConfig::from_toml(text, "herd.sweep", &sets),
            (None, None) => RunConfig::from_toml("", "herd.train", &sets),
        }
        .map_err(value_error)?;
        if quick {
            cfg = cfg.quick();
        }
        let dir = Path::new(out);
        std::fs::create_dir_all(dir)
            .map_err(|e| value_error(format!("{out}: cannot create the run folder: {e}")))?;
        let stop = AtomicBool::new(false);
        let raised: Mutex<Option<PyErr>> = Mutex::new(None);
        let mut report = |p: &Progress| {
            Python::attach(|py| {
                let r = py.check_signals().and_then(|_| match &on_progress {
                    Some(cb) => cb.call1(py, (progress_dict(py, p)?,)).map(|_| ()),
                    None => Ok(()),
                });
                if let Err(e) = r {
                    raised.lock().expect("not poisoned").get_or_insert(e);
                    stop.store(true, Ordering::Relaxed);
                }
            })
        };
        let end = py.detach(|| {
            herd_learn::train(
                &cfg,
                dir,
                TrainOptions {
                    resume,
                    progress: Some(&mut report),
                    stop: Some(&stop),
                },
            )
        });
        if let Some(e) = raised.lock().expect("not poisoned").take() {
            return Err(e);
        }
        match end.map_err(value_error)? {
            TrainEnd::Finished { test, .. } => {
                Ok(serde_json::to_string(&test).expect("serialisable"))
            }
            TrainEnd::Stopped { episodes } => Err(value_error(format!(
                "{out}: stopped after {episodes} episodes; continue with resume=True"
            ))),
        }
    })
}

/// `herd test --model RUN_DIR --phase PHASE --first-case FIRST --episodes N --json`.
#[pyfunction]
#[pyo3(signature = (run_dir, episodes=None, first_case=0, phase="test"))]
pub fn test(
    py: Python<'_>,
    run_dir: &str,
    episodes: Option<u64>,
    first_case: u64,
    phase: &str,
) -> PyResult<String> {
    guard(|| {
        let phase: Phase = phase.parse().map_err(value_error)?;
        let episodes = episodes.unwrap_or(phase.default_episodes());
        if first_case.saturating_add(episodes) > phase.capacity() {
            return Err(value_error(format!(
                "first_case + episodes = {}: the {phase} phase has {} cases",
                first_case.saturating_add(episodes),
                phase.capacity()
            )));
        }
        let (run, mut policy) = load_policy(Path::new(run_dir)).map_err(value_error)?;
        let m = py
            .detach(|| {
                herd_sim::evaluate(
                    &run.env,
                    &mut policy,
                    phase,
                    first_case..first_case + episodes,
                    &mut [],
                )
            })
            .map_err(value_error)?;
        Ok(serde_json::to_string(&m).expect("serialisable"))
    })
}

/// SPEC §8's metrics of episode summaries (JSON list of the envs' `info["episode"]`).
#[pyfunction]
pub fn metrics(summaries_json: &str) -> PyResult<String> {
    let eps: Vec<EpisodeSummary> = serde_json::from_str(summaries_json)
        .map_err(|e| value_error(format!("episode summaries: {e}")))?;
    Ok(serde_json::to_string(&Metrics::from_episodes(&eps)).expect("serialisable"))
}

/// SPEC's default `[env]` as JSON (every option of the Python env, with its default).
/// `human_model` is written out too: a resolved config leaves it out while it is ORCA.
#[pyfunction]
pub fn default_env() -> String {
    let cfg = EnvConfig::default();
    let mut env = serde_json::to_value(&cfg).expect("serialisable");
    env["human_model"] = serde_json::to_value(&cfg.human_model).expect("serialisable");
    env.to_string()
}

fn table_options(
    table: &str,
    out: &str,
    seeds: u64,
    episodes: Option<u64>,
    only: Vec<String>,
    sets: Vec<String>,
) -> PyResult<ReproduceOptions> {
    let table: Table = table.parse().map_err(value_error)?;
    Ok(ReproduceOptions {
        table,
        seeds,
        episodes,
        out: out.into(),
        only,
        sets,
        seed: None,
    })
}

/// The recipe names of a table (`"table1"`, `"crowdnav"` or `"ppo"`).
#[pyfunction]
pub fn recipes(table: &str) -> PyResult<Vec<&'static str>> {
    let table: Table = table.parse().map_err(value_error)?;
    Ok(table.recipes().iter().map(|r| r.name).collect())
}

/// The resolved configuration (TOML) of `recipe`'s run with `seed` in `table`, exactly as
/// `herd reproduce --episodes EPISODES --set …` makes it.
#[pyfunction]
#[pyo3(signature = (table, recipe, seed, episodes=None, sets=Vec::new()))]
pub fn reproduce_config(
    table: &str,
    recipe: &str,
    seed: u64,
    episodes: Option<u64>,
    sets: Vec<String>,
) -> PyResult<String> {
    let opts = table_options(table, "", 1, episodes, vec![recipe.to_string()], sets)?;
    let r = selected(&opts).map_err(value_error)?;
    let cfg = run_config(&r[0], seed, &opts).map_err(value_error)?;
    Ok(cfg.to_toml())
}

/// `herd reproduce`'s report of the finished runs in `out` (`<table>.md`, `<table>.json`,
/// `figures/`): the markdown table.
#[pyfunction]
#[pyo3(signature = (table, out, seeds, episodes=None, only=Vec::new(), sets=Vec::new()))]
pub fn write_report(
    py: Python<'_>,
    table: &str,
    out: &str,
    seeds: u64,
    episodes: Option<u64>,
    only: Vec<String>,
    sets: Vec<String>,
) -> PyResult<String> {
    guard(|| {
        let opts = table_options(table, out, seeds, episodes, only, sets)?;
        let (rows, _) = py
            .detach(|| herd_report::write_report(&opts))
            .map_err(value_error)?;
        Ok(markdown_of(opts.table, &rows))
    })
}
