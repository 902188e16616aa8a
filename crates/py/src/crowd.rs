//! `crowd_rollout`: a crowd stepped alone by a human motion model, in PySocialForce's
//! conventions (behind `herd.crowd.rollout`, which documents them).
//!
//! `state` `(n, 7)` rows `[x, y, vx, vy, gx, gy, τ]` (or `(n, 6)`, τ = 0.5), `obstacles`
//! `(m, 4)` segments `(x1, x2, y1, y2)`, `groups` lists of row indices; the result is a
//! `(steps, n, 4)` float64 array of `[x, y, vx, vy]` after each step, computed with the GIL
//! released.

use herd_sim::SimError;
use herd_sim::extended_sfm::{self, Crowd, PYSOCIALFORCE_DT, Params};
use numpy::{PyArray1, PyArray3, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;

use crate::{guard, value_error};

/// The models `crowd_rollout` knows, for its error message.
pub const MODELS: &[&str] = &["extended_sfm"];

/// The most values one rollout may return (2³¹ float64s, 16 GiB).
const MAX_VALUES: usize = 1 << 31;

/// Steps a crowd `steps` times by `model` and returns every step's `[x, y, vx, vy]`.
#[pyfunction]
#[pyo3(signature = (model, state, steps, dt=None, groups=None, obstacles=None))]
pub fn crowd_rollout<'py>(
    py: Python<'py>,
    model: &str,
    state: PyReadonlyArray2<'py, f64>,
    steps: usize,
    dt: Option<f64>,
    groups: Option<Vec<Vec<usize>>>,
    obstacles: Option<PyReadonlyArray2<'py, f64>>,
) -> PyResult<Bound<'py, PyArray3<f64>>> {
    guard(|| {
        if !MODELS.contains(&model) {
            return Err(value_error(format!(
                "model = {model:?}: must be one of {MODELS:?} (PySocialForce's extended social \
                 force is \"extended_sfm\")"
            )));
        }
        let p = Params::default();
        let rows = state_rows(&state, &p)?;
        let segments = match &obstacles {
            Some(o) => segments(o)?,
            None => Vec::new(),
        };
        let groups = groups.unwrap_or_default();
        let dt = dt.unwrap_or(PYSOCIALFORCE_DT);
        let mut crowd = Crowd::from_rows(&rows, &p).map_err(value_error)?;
        extended_sfm::check(&crowd.agents, &segments, &groups, &p, dt).map_err(value_error)?;
        let n = rows.len();
        let values = steps
            .checked_mul(n * 4)
            .filter(|&v| v <= MAX_VALUES)
            .ok_or_else(|| {
                value_error(format!(
                    "steps = {steps}: {steps} steps of {n} agents would return more than \
                     2^31 values; roll out fewer steps at a time (the state after the last \
                     step starts the next rollout)"
                ))
            })?;
        let mut out = Vec::new();
        out.try_reserve_exact(values).map_err(|_| {
            value_error(format!(
                "steps = {steps}: no memory for {values} values; roll out fewer steps"
            ))
        })?;
        out.resize(values, 0.0);
        py.detach(|| extended_sfm::rollout_into(&mut crowd, &segments, &groups, &p, dt, &mut out))
            .map_err(value_error)?;
        PyArray1::from_vec(py, out).reshape([steps, n, 4])
    })
}

/// The state's rows, τ = `p.default_tau` where the state has 6 columns.
fn state_rows(state: &PyReadonlyArray2<'_, f64>, p: &Params) -> PyResult<Vec<[f64; 7]>> {
    let a = state.as_array();
    let cols = state.shape()[1];
    if cols != 6 && cols != 7 {
        return Err(value_error(SimError::invalid(
            "state",
            format!("an array of shape {:?}", state.shape()),
            "(n, 7) rows [x, y, vx, vy, gx, gy, tau] (or (n, 6), tau = 0.5)",
        )));
    }
    Ok(a.rows()
        .into_iter()
        .map(|r| {
            let tau = if cols == 7 { r[6] } else { p.default_tau };
            [r[0], r[1], r[2], r[3], r[4], r[5], tau]
        })
        .collect())
}

/// The obstacle segments `(x1, x2, y1, y2)`.
fn segments(o: &PyReadonlyArray2<'_, f64>) -> PyResult<Vec<[f64; 4]>> {
    if o.shape()[1] != 4 {
        return Err(value_error(SimError::invalid(
            "obstacles",
            format!("an array of shape {:?}", o.shape()),
            "(m, 4) segments (x1, x2, y1, y2), PySocialForce's order",
        )));
    }
    Ok(o.as_array()
        .rows()
        .into_iter()
        .map(|r| [r[0], r[1], r[2], r[3]])
        .collect())
}
