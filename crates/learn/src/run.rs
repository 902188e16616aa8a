//! Run folders as a library: loading a finished run's network and policy, so that the CLI,
//! the figures and the Python bindings all load trained robots the same way.
//!
//! [`load_policy`] gives the trained robot of either learner ([`TrainedPolicy`]): a value
//! run's [`LookaheadPolicy`] or a PPO run's [`PpoRobot`]. [`load_run`] gives a value run's
//! network alone (a PPO run has no value network: it is refused).

use std::path::Path;

use herd_nn::ValueNet;
use herd_sim::{Action, ActionSpace, CrowdEnv, EnvConfig, RobotPolicy, StepAnnotation};

use crate::config::{Learning, RunConfig};
use crate::error::LearnError;
use crate::policy::LookaheadPolicy;
use crate::ppo::{PpoConfig, PpoPolicy, PpoRobot};

/// The trained robot of a finished run folder, of either learner. As a [`RobotPolicy`] it
/// delegates to the learner's policy.
pub enum TrainedPolicy {
    /// A value run's one-step lookahead over its value network.
    Value(Box<LookaheadPolicy>),
    /// A PPO run's deterministic policy (the head's mode), with its configuration.
    Ppo {
        robot: Box<PpoRobot<PpoPolicy>>,
        cfg: Box<PpoConfig>,
    },
}

impl TrainedPolicy {
    /// The value run's lookahead policy (None for a PPO run).
    pub fn as_value(&self) -> Option<&LookaheadPolicy> {
        match self {
            TrainedPolicy::Value(p) => Some(p),
            TrainedPolicy::Ppo { .. } => None,
        }
    }
    /// [`TrainedPolicy::as_value`], mutable.
    pub fn as_value_mut(&mut self) -> Option<&mut LookaheadPolicy> {
        match self {
            TrainedPolicy::Value(p) => Some(p),
            TrainedPolicy::Ppo { .. } => None,
        }
    }
    /// The PPO run's robot and configuration (None for a value run).
    pub fn as_ppo_mut(&mut self) -> Option<(&mut PpoRobot<PpoPolicy>, &PpoConfig)> {
        match self {
            TrainedPolicy::Value(_) => None,
            TrainedPolicy::Ppo { robot, cfg } => Some((robot, cfg)),
        }
    }
    /// `"value"` or `"ppo"`.
    pub fn algorithm(&self) -> &'static str {
        match self {
            TrainedPolicy::Value(_) => "value",
            TrainedPolicy::Ppo { .. } => "ppo",
        }
    }
    /// Whether decisions keep their annotation, for records, GIFs and the viewer: the
    /// lookahead's action values and attention, or a PPO policy's distribution and value.
    pub fn set_annotate(&mut self, on: bool) {
        match self {
            TrainedPolicy::Value(p) => p.annotate = on,
            TrainedPolicy::Ppo { robot, .. } => robot.set_annotate(on),
        }
    }
    /// The most humans a world may have for this policy to act in it: a PPO network's
    /// human slots (its training world's `max_humans`); None (any) for a value policy.
    pub fn max_humans(&self) -> Option<usize> {
        match self {
            TrainedPolicy::Value(_) => None,
            TrainedPolicy::Ppo { robot, .. } => Some(robot.humans()),
        }
    }
    /// Whether the policy can act in worlds of `env` ([`TrainedPolicy::max_humans`]), and
    /// if not, why.
    pub fn check_world(&self, env: &EnvConfig) -> Result<(), String> {
        match self.max_humans() {
            Some(h) if env.max_humans() > h => Err(format!(
                "a PPO policy observes {h} human slots (its training world's), and this world \
                 has up to {} humans (env.humans + env.static_humans): test it in a world of \
                 at most {h} humans, or train a PPO run for this one",
                env.max_humans()
            )),
            _ => Ok(()),
        }
    }
}

impl RobotPolicy for TrainedPolicy {
    fn name(&self) -> &str {
        match self {
            TrainedPolicy::Value(p) => p.name(),
            TrainedPolicy::Ppo { robot, .. } => robot.name(),
        }
    }
    fn begin_episode(&mut self, seed: u64) {
        match self {
            TrainedPolicy::Value(p) => p.begin_episode(seed),
            TrainedPolicy::Ppo { robot, .. } => robot.begin_episode(seed),
        }
    }
    fn act(&mut self, env: &mut CrowdEnv) -> Action {
        match self {
            TrainedPolicy::Value(p) => p.act(env),
            TrainedPolicy::Ppo { robot, .. } => robot.act(env),
        }
    }
    fn annotation(&self) -> Option<StepAnnotation> {
        match self {
            TrainedPolicy::Value(p) => p.annotation(),
            TrainedPolicy::Ppo { robot, .. } => robot.annotation(),
        }
    }
    fn action_space(&self) -> Option<ActionSpace> {
        match self {
            TrainedPolicy::Value(p) => p.action_space(),
            TrainedPolicy::Ppo { robot, .. } => robot.action_space(),
        }
    }
}

/// The final network of a finished value run folder: its `config.toml` and
/// `model.safetensors`. A PPO run folder is refused (it has no value network).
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
    let cfg = load_config(dir, sets)?;
    if cfg.train.ppo().is_some() {
        return Err(LearnError::run(
            dir,
            "a PPO run (train.algorithm = \"ppo\"): it has a policy network, not a value \
             network; use load_policy (herd test --model, herd.Policy.load) to load its robot",
        ));
    }
    let model_path = finished_model(dir)?;
    let net = cfg.model.load(&model_path)?;
    Ok((cfg, net))
}

/// The run folder's configuration with `sets`, once the folder is known to be a run's.
fn load_config(dir: &Path, sets: &[String]) -> Result<RunConfig, LearnError> {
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
    let plain = RunConfig::load(&config_path, &[])?;
    if plain.train.ppo().is_some()
        && let Some(bad) = sets.iter().find(|s| s.starts_with("policy."))
    {
        return Err(LearnError::run(
            dir,
            format!(
                "--set {bad}: a PPO run has no [policy] (no lookahead to change): test it \
                 with env.* fields only"
            ),
        ));
    }
    if sets.is_empty() {
        return Ok(plain);
    }
    RunConfig::load(&config_path, sets)
}

/// The path of the folder's final `model.safetensors`, its digest checked.
fn finished_model(dir: &Path) -> Result<std::path::PathBuf, LearnError> {
    let model_path = dir.join("model.safetensors");
    if !model_path.exists() {
        return Err(LearnError::run(
            dir,
            "has no final model.safetensors yet: the run is not finished (continue it with \
             `herd train CONFIG --out DIR --resume`)",
        ));
    }
    crate::checkpoint::verify_model(dir)?;
    Ok(model_path)
}

/// The trained robot of a finished run folder (a value or a PPO run), with the run's
/// configuration (its `[env]` is the world it was trained for).
pub fn load_policy(dir: &Path) -> Result<(RunConfig, TrainedPolicy), LearnError> {
    load_policy_with(dir, &[])
}

/// [`load_policy`] with `--set` overrides of `[env]` and, for a value run, `[policy]`
/// ([`load_run_with`]). A PPO network observes its training world's human slots, so
/// `env.*` sets that change `max_humans` are refused for a PPO run.
pub fn load_policy_with(
    dir: &Path,
    sets: &[String],
) -> Result<(RunConfig, TrainedPolicy), LearnError> {
    let cfg = load_config(dir, sets)?;
    if let Learning::Ppo(ppo) = &cfg.train {
        let robot = load_ppo(dir, &cfg, ppo)?;
        let cfg_ppo = Box::new(ppo.clone());
        return Ok((
            cfg,
            TrainedPolicy::Ppo {
                robot: Box::new(robot),
                cfg: cfg_ppo,
            },
        ));
    }
    let (cfg, net) = load_run_with(dir, sets)?;
    let encoder = cfg.encoder().map_err(|m| LearnError::run(dir, m))?;
    let policy = LookaheadPolicy::new(net, encoder, cfg.effective_policy()).named(cfg.model.kind());
    Ok((cfg, TrainedPolicy::Value(Box::new(policy))))
}

/// A PPO run folder's final policy as a robot of `cfg.env` (the world with any `env.*`
/// sets), built as the learner builds it and loaded from `model.safetensors`.
fn load_ppo(
    dir: &Path,
    cfg: &RunConfig,
    ppo: &PpoConfig,
) -> Result<PpoRobot<PpoPolicy>, LearnError> {
    let trained = RunConfig::load(&dir.join("config.toml"), &[])?.env;
    if trained.max_humans() != cfg.env.max_humans() {
        return Err(LearnError::run(
            dir,
            format!(
                "a PPO network observes {} human slots (its training world's env.humans + \
                 env.static_humans), and the --set world has {}: keep env.humans and \
                 env.static_humans as trained",
                trained.max_humans(),
                cfg.env.max_humans()
            ),
        ));
    }
    let model_path = finished_model(dir)?;
    let mut ppo = ppo.clone();
    ppo.seed = cfg.seed;
    let head = PpoPolicy::head_for(&ppo, &cfg.env);
    let mut policy = PpoPolicy::new(&ppo, cfg.env.max_humans(), head);
    let meta = herd_nn::load_params(&mut policy.params_and_grads(), &model_path)?;
    let saved: Option<PpoConfig> = meta
        .get(crate::ppo::MODEL_KEY)
        .and_then(|j| serde_json::from_str(j).ok());
    match saved {
        Some(s) if s.net == ppo.net && s.action_space == ppo.action_space => {}
        _ => {
            return Err(LearnError::run(
                &model_path,
                format!(
                    "not the model of this run's config.toml (its metadata `{}` is missing,                      or names another [train.net] or train.action_space): restore the run                      folder's files together, or train it again",
                    crate::ppo::MODEL_KEY
                ),
            ));
        }
    }
    PpoRobot::new(policy, &ppo, &cfg.env)
}
