//! Run folders as a library: loading a finished run's network and policy, so that the CLI,
//! the figures and the Python bindings all load trained robots the same way.

use std::path::Path;

use herd_nn::ValueNet;

use crate::config::RunConfig;
use crate::error::LearnError;
use crate::policy::LookaheadPolicy;

/// The final network of a finished run folder: its `config.toml` and `model.safetensors`.
pub fn load_run(dir: &Path) -> Result<(RunConfig, Box<dyn ValueNet>), LearnError> {
    load_run_with(dir, &[])
}

/// [`load_run`] with `--set key=value` overrides of the run's `[env]` and `[policy]` (the
/// world it is tested in and how it looks ahead). `[model]` and `[train]` fields are refused:
/// the first would not fit the saved weights, the second does nothing at test time.
pub fn load_run_with(
    dir: &Path,
    sets: &[String],
) -> Result<(RunConfig, Box<dyn ValueNet>), LearnError> {
    if let Some(bad) = sets
        .iter()
        .find(|s| !(s.starts_with("env.") || s.starts_with("policy.")))
    {
        return Err(LearnError::run(
            dir,
            format!(
                "--set {bad}: a trained run can only be tested with other env.* or policy.* \
                 fields (its model and training are fixed); retrain to change the rest"
            ),
        ));
    }
    let config_path = dir.join("config.toml");
    if !config_path.exists() {
        return Err(LearnError::run(
            dir,
            "not a herd run folder (no config.toml); pass the --out folder of `herd train`",
        ));
    }
    let cfg = RunConfig::load(&config_path, sets)?;
    let model_path = dir.join("model.safetensors");
    if !model_path.exists() {
        return Err(LearnError::run(
            dir,
            "has no final model.safetensors yet: the run is not finished (continue it with \
             `herd train CONFIG --out DIR --resume`)",
        ));
    }
    crate::checkpoint::verify_model(dir)?;
    let net = cfg.model.load(&model_path)?;
    Ok((cfg, net))
}

/// The trained robot of a finished run folder, with the run's configuration (its `[env]`
/// is the world it was trained for).
pub fn load_policy(dir: &Path) -> Result<(RunConfig, LookaheadPolicy), LearnError> {
    load_policy_with(dir, &[])
}

/// [`load_policy`] with `--set` overrides of `[env]` and `[policy]` ([`load_run_with`]).
pub fn load_policy_with(
    dir: &Path,
    sets: &[String],
) -> Result<(RunConfig, LookaheadPolicy), LearnError> {
    let (cfg, net) = load_run_with(dir, sets)?;
    let encoder = cfg.encoder().map_err(|m| LearnError::run(dir, m))?;
    let policy = LookaheadPolicy::new(net, encoder, cfg.effective_policy()).named(cfg.model.kind());
    Ok((cfg, policy))
}
