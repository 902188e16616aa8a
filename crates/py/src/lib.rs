//! herd-py: the compiled module `herd._herd` behind the Python package `herd`.
//!
//! Principal types: [`worlds::PyWorlds`] (N crowd worlds over `herd_sim::Worlds`, the core of
//! the Gymnasium env and vector env written in Python), [`policy::PyPolicy`] (a trained run's
//! `LookaheadPolicy`, acting on all worlds in one call), [`run`]'s `train`/`test` and
//! [`crowd`]'s `crowd_rollout` (a crowd stepped alone, behind `herd.crowd.rollout`) and
//! [`scenarios`]' built-in worlds and `scenario=` option. The
//! Gymnasium classes themselves live in `python/herd` (the checker and Stable-Baselines3 need
//! real Python subclasses); this module only moves numbers.
//!
//! `Python (herd.CrowdNavEnv / CrowdNavVectorEnv) → PyWorlds → herd_sim::Worlds →
//! numpy arrays`, with the GIL released while worlds step and policies decide.
//!
//! Errors: every failure is a `ValueError` (bad values, configs, run folders) or `TypeError`
//! (wrong kinds of argument, from PyO3's extraction) carrying the CLI's message; a panic, which
//! would be a bug, is caught and raised as `RuntimeError`, never as `PanicException`. One
//! `Worlds` or `Policy` called from a second thread while the first is inside it (its GIL
//! released) raises `RuntimeError` saying it is not thread-safe and what to use instead.

#![forbid(unsafe_code)]

use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use std::sync::{Mutex, MutexGuard, TryLockError};

/// mimalloc, as the `herd` binary: training from Python allocates as the CLI does (see
/// `crates/cli/src/main.rs`). A `Vec` handed to numpy (`PyArray1::from_vec`) is freed by
/// this module's own drop, so through the same allocator.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

pub mod crowd;
pub mod policy;
pub mod run;
pub mod scenarios;
pub mod worlds;

/// Any error as a `ValueError` with its message.
pub(crate) fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// `m` locked, or a `RuntimeError` saying `busy` while another thread holds it. Python objects
/// that release the GIL inside a call take their state this way: waiting with the GIL held
/// would deadlock the holder, which needs the GIL to return. A panic caught by [`guard`]
/// leaves the state between two calls, so a poisoned lock is still usable.
pub(crate) fn try_lock<'a, T>(m: &'a Mutex<T>, busy: &str) -> PyResult<MutexGuard<'a, T>> {
    match m.try_lock() {
        Ok(g) => Ok(g),
        Err(TryLockError::Poisoned(e)) => Ok(e.into_inner()),
        Err(TryLockError::WouldBlock) => Err(PyRuntimeError::new_err(busy.to_string())),
    }
}

/// Runs `f`, turning a panic into a `RuntimeError` (a panic is a bug of herd's; it must not
/// reach Python as `PanicException`, which is not an `Exception`).
pub(crate) fn guard<T>(f: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(payload) => {
            let msg = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".into());
            Err(PyRuntimeError::new_err(format!(
                "herd internal error (please report it): {msg}"
            )))
        }
    }
}

/// The run folder's logs, as `herd_runlog` defines them: learner (`"value"`, `"ppo"`) →
/// file name → its columns in order. Python reads the logs by these names.
#[pyfunction]
fn log_columns() -> std::collections::BTreeMap<
    &'static str,
    std::collections::BTreeMap<&'static str, Vec<&'static str>>,
> {
    herd_runlog::LEARNERS
        .iter()
        .map(|(learner, logs)| {
            let files = logs.iter().map(|l| (l.file, l.columns.to_vec())).collect();
            (*learner, files)
        })
        .collect()
}

/// `herd view`'s page of `paths` (records, folders of records, run folders; `case`: the
/// test case run folders' policies play) as one HTML document. The GIL is released while
/// it is made (playing a case runs a policy).
#[pyfunction]
#[pyo3(signature = (paths, case=None))]
fn view_page(
    py: Python<'_>,
    paths: Vec<std::path::PathBuf>,
    case: Option<u64>,
) -> PyResult<String> {
    guard(|| {
        py.detach(|| herd_view::collect(&paths, case).map(|page| herd_view::render(&page)))
            .map_err(value_error)
    })
}

#[pymodule]
fn _herd(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<worlds::PyWorlds>()?;
    m.add_class::<policy::PyPolicy>()?;
    m.add_function(wrap_pyfunction!(run::train, m)?)?;
    m.add_function(wrap_pyfunction!(run::test, m)?)?;
    m.add_function(wrap_pyfunction!(run::metrics, m)?)?;
    m.add_function(wrap_pyfunction!(run::default_env, m)?)?;
    m.add_function(wrap_pyfunction!(run::recipes, m)?)?;
    m.add_function(wrap_pyfunction!(run::reproduce_config, m)?)?;
    m.add_function(wrap_pyfunction!(run::write_report, m)?)?;
    m.add_function(wrap_pyfunction!(worlds::rust_step_rate, m)?)?;
    m.add_function(wrap_pyfunction!(policy::rust_policy_rate, m)?)?;
    m.add_function(wrap_pyfunction!(crowd::crowd_rollout, m)?)?;
    m.add_function(wrap_pyfunction!(scenarios::scenarios, m)?)?;
    m.add_function(wrap_pyfunction!(scenarios::scenario_env, m)?)?;
    m.add_function(wrap_pyfunction!(log_columns, m)?)?;
    m.add_function(wrap_pyfunction!(view_page, m)?)?;
    m.add("EVENT_NAMES", herd_sim::batch::EVENT_NAMES.to_vec())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
