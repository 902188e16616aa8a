//! Scenarios from Python: `herd.scenarios()` and the envs' `scenario=` option, resolved by
//! `herd_sim::scenarios` (a built-in name or a scenario file, the env's other options on top
//! as a run's `[env]` fields are on top of its `scenario`).

use herd_sim::scenarios::{self as sim, CROWDNAV_PLACEMENTS};
use pyo3::prelude::*;

use crate::{guard, value_error};

/// The built-in scenarios as `(name, description)`, in `herd scenarios`' order.
#[pyfunction]
pub fn scenarios() -> Vec<(String, String)> {
    sim::builtin()
        .into_iter()
        .map(|s| (s.name, s.description))
        .collect()
}

/// The world of `scenario` with `overrides_json` on top, resolved and validated, as the
/// `[env]` JSON the envs are made of. `scenario`: a built-in scenario, a path to a scenario
/// file, or one of CrowdNav's placements (`circle`, `square`, …: the `scenario` field itself,
/// SPEC's world); `overrides_json`: a JSON object of `[env]` fields replacing the scenario's
/// one by one (tables merge key by key). Errors name the scenario's file and the field.
#[pyfunction]
pub fn scenario_env(scenario: &str, overrides_json: &str) -> PyResult<String> {
    guard(|| {
        let value: serde_json::Value = serde_json::from_str(overrides_json)
            .map_err(|e| value_error(format!("scenario_env: overrides are not JSON: {e}")))?;
        let toml::Value::Table(mut overrides) = to_toml(&value, "")? else {
            return Err(value_error("scenario_env: overrides must be a JSON object"));
        };
        let cfg = if CROWDNAV_PLACEMENTS.contains(&scenario) {
            overrides.insert("scenario".into(), toml::Value::String(scenario.into()));
            let cfg = sim::deserialize(overrides)
                .map_err(|m| value_error(format!("herd/CrowdNav-v0 option {m}")))?;
            cfg.validate().map_err(value_error)?;
            cfg
        } else {
            sim::env_config(scenario, &overrides)
                .map_err(|e| value_error(format!("herd/CrowdNav-v0 scenario={scenario:?}: {e}")))?
        };
        Ok(serde_json::to_string(&cfg).expect("an EnvConfig serialises"))
    })
}

/// `v` as TOML; `None` (JSON null) is refused, naming the option at `path`.
fn to_toml(v: &serde_json::Value, path: &str) -> PyResult<toml::Value> {
    use serde_json::Value as J;
    Ok(match v {
        J::Null => {
            return Err(value_error(format!(
                "herd/CrowdNav-v0 option {path} = None: give a value, or leave the option out \
                 to keep the scenario's"
            )));
        }
        J::Bool(b) => toml::Value::Boolean(*b),
        J::Number(n) => match n.as_i64() {
            Some(i) => toml::Value::Integer(i),
            None => toml::Value::Float(n.as_f64().unwrap_or(f64::NAN)),
        },
        J::String(s) => toml::Value::String(s.clone()),
        J::Array(items) => toml::Value::Array(
            items
                .iter()
                .enumerate()
                .map(|(k, x)| to_toml(x, &format!("{path}[{k}]")))
                .collect::<PyResult<_>>()?,
        ),
        J::Object(map) => toml::Value::Table(
            map.iter()
                .map(|(k, x)| {
                    let p = if path.is_empty() {
                        k.clone()
                    } else {
                        format!("{path}.{k}")
                    };
                    Ok((k.clone(), to_toml(x, &p)?))
                })
                .collect::<PyResult<_>>()?,
        ),
    })
}
