//! `crowd_rollout`: a crowd stepped alone by a human motion model, in PySocialForce's
//! conventions (behind `herd.crowd.rollout`, which documents them): `extended_sfm`
//! (`herd_sim::extended_sfm`) or `social_force` (the CrowdNav family's,
//! `herd_sim::social_force`, with CrowdNav's human radius and preferred speed, every agent
//! seeing every other).
//!
//! `state` `(n, 7)` rows `[x, y, vx, vy, gx, gy, τ]` (or `(n, 6)`, τ = 0.5), `obstacles`
//! `(m, 4)` segments `(x1, x2, y1, y2)`, `groups` lists of row indices; the result is a
//! `(steps, n, 4)` float64 array of `[x, y, vx, vy]` after each step, computed with the GIL
//! released.

use herd_sim::extended_sfm::{self, Crowd, PYSOCIALFORCE_DT, Params};
use herd_sim::social_force::social_force_velocity;
use herd_sim::{EnvConfig, FullState, SimError};
use numpy::{PyArray1, PyArray3, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;

use crate::{guard, value_error};

/// The models `crowd_rollout` knows, for its error message.
pub const MODELS: &[&str] = &["extended_sfm", "social_force"];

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
        let mut out = output(steps, rows.len())?;
        if model == "social_force" {
            social_force_rollout(py, &rows, &segments, &groups, dt, &mut out)?;
        } else {
            let dt = dt.unwrap_or(PYSOCIALFORCE_DT);
            let mut crowd = Crowd::from_rows(&rows, &p).map_err(value_error)?;
            py.detach(|| {
                extended_sfm::rollout_into(&mut crowd, &segments, &groups, &p, dt, &mut out)
            })
            .map_err(value_error)?;
        }
        PyArray1::from_vec(py, out).reshape([steps, rows.len(), 4])
    })
}

/// A zeroed buffer for `steps × n × 4` values, or an error saying to roll out fewer steps.
fn output(steps: usize, n: usize) -> PyResult<Vec<f64>> {
    let values = steps
        .checked_mul(n * 4)
        .filter(|&v| v <= MAX_VALUES)
        .ok_or_else(|| {
            value_error(format!(
                "steps = {steps}: {steps} steps of {n} agents would return more than 2^31 \
                 values; roll out fewer steps at a time (the state after the last step starts \
                 the next rollout)"
            ))
        })?;
    let mut out = Vec::new();
    out.try_reserve_exact(values).map_err(|_| {
        value_error(format!(
            "steps = {steps}: no memory for {values} values; roll out fewer steps"
        ))
    })?;
    out.resize(values, 0.0);
    Ok(out)
}

/// The CrowdNav family's social force on a crowd alone: agents of CrowdNav's human radius
/// and preferred speed (`EnvConfig`'s defaults), each seeing all the others; every velocity
/// from the state at t, then everyone moves (p += v'·Δt), as `CrowdEnv::step` moves humans.
/// Δt defaults to CrowdNav's 0.25 s and must be in (0, 2/KI) = (0, 2) s.
fn social_force_rollout(
    py: Python<'_>,
    rows: &[[f64; 7]],
    segments: &[[f64; 4]],
    groups: &[Vec<usize>],
    dt: Option<f64>,
    out: &mut [f64],
) -> PyResult<()> {
    if !segments.is_empty() || !groups.is_empty() {
        return Err(value_error(
            "model = \"social_force\" has no obstacle or group terms: pass obstacles=None and \
             groups=None, or use model=\"extended_sfm\"",
        ));
    }
    let cfg = EnvConfig::default();
    let dt = dt.unwrap_or(cfg.time_step);
    if !(dt > 0.0 && dt < 2.0 / herd_sim::social_force::KI) {
        return Err(value_error(SimError::invalid(
            "dt",
            dt,
            "in (0, 2) s: positive, and below 2/KI, beyond which the explicit Euler step of \
             the driving force oscillates (None gives CrowdNav's 0.25)",
        )));
    }
    // The extended model's checks of the state (finite values, τ > 0) hold here too.
    Crowd::from_rows(rows, &Params::default()).map_err(value_error)?;
    let mut agents: Vec<FullState> = rows
        .iter()
        .map(|r| FullState {
            px: r[0],
            py: r[1],
            vx: r[2],
            vy: r[3],
            radius: cfg.human_radius,
            gx: r[4],
            gy: r[5],
            v_pref: cfg.human_v_pref,
            theta: 0.0,
            omega: 0.0,
        })
        .collect();
    let n = agents.len();
    py.detach(|| {
        for frame in out.chunks_exact_mut(4 * n.max(1)) {
            let seen: Vec<_> = agents.iter().map(FullState::observable).collect();
            let v: Vec<(f64, f64)> = (0..n)
                .map(|i| {
                    let others = seen.iter().enumerate().filter(|&(j, _)| j != i);
                    social_force_velocity(&agents[i], others.map(|(_, o)| o), dt)
                })
                .collect();
            for ((a, (vx, vy)), row) in agents.iter_mut().zip(v).zip(frame.chunks_exact_mut(4)) {
                (a.vx, a.vy) = (vx, vy);
                a.px += vx * dt;
                a.py += vy * dt;
                row.copy_from_slice(&[a.px, a.py, a.vx, a.vy]);
            }
        }
    });
    Ok(())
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
