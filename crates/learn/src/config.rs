//! `RunConfig`: one TOML file per run, every field defaulting to SPEC's value.
//!
//! ```toml
//! seed = 0
//! [env]      # herd_sim::EnvConfig: humans, scenario, rewards, …
//! [policy]   # action set, lookahead model, γ
//! [model]    # kind = "sarl" (default) and the kind's layer widths (crate::model)
//! [train]    # algorithm = "value" (default): episodes, memory, ε schedule, IL, HER, …
//! ```
//! `[train] algorithm` picks the learner ([`Learning`]), each with its own fields:
//! `"value"` (the paper's TD learning, [`TrainConfig`]; the default, so every run folder
//! written before the field existed still loads) or `"ppo"` ([`crate::ppo::PpoConfig`]: a
//! PPO run has no `[policy]` or `[model]`, its network is `[train.net]`).
//! Unknown fields are errors (a typo must not silently fall back to a default), and
//! `--set key=value` overrides any field by its dotted path (`train.episodes=200`).

use serde::{Deserialize, Serialize};

use herd_sim::{ActionSpace, EnvConfig};

use crate::error::LearnError;
use crate::model::ModelConfig;
use crate::ppo::PpoConfig;

/// How the lookahead predicts the humans' next states (SPEC §5).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Lookahead {
    /// Constant-velocity model: `p + v·dt` (the paper's).
    Cvm,
    /// CrowdNav's `query_env`: the true simulator step, without advancing it.
    QueryEnv,
}

/// Which reward the lookahead's `R(J_t, a)` is (SPEC §5).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LookaheadReward {
    /// The world's training reward: shaped when `env.reward.shaping` is on, so the
    /// immediate reward and the value it is added to come from the same reward function
    /// (default).
    Training,
    /// Always the sparse reward, as CrowdNav's value-based policies compute it whatever the
    /// environment's reward (`compute_reward` in `multi_human_rl.py`): what a shaped-reward
    /// agent built on CrowdNav would do had only the environment's reward been changed.
    Sparse,
}

/// The value-based policy (SPEC §5).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PolicyConfig {
    pub action_space: ActionSpace,
    pub lookahead: Lookahead,
    /// The reward the lookahead scores each action with (training or sparse).
    pub lookahead_reward: LookaheadReward,
    /// Discount γ per second at 1 m/s (the exponent is `dt·v_pref`).
    pub gamma: f64,
    /// Drop the value term when the predicted step ends the episode (CrowdNav and the paper's
    /// eq. 5 keep it).
    pub mask_terminal: bool,
    /// Give the network the world's fixed obstacles as rows, one per edge: its point nearest
    /// to the robot, at rest, radius 0 ([`crate::encoder::ObstacleRows`]). Not written while
    /// false, so resolved configs keep their bytes.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub obstacle_rows: bool,
}

impl Default for PolicyConfig {
    fn default() -> Self {
        PolicyConfig {
            action_space: ActionSpace::Paper,
            lookahead: Lookahead::Cvm,
            lookahead_reward: LookaheadReward::Training,
            gamma: herd_sim::GAMMA,
            mask_terminal: false,
            obstacle_rows: false,
        }
    }
}

impl PolicyConfig {
    /// The reward configuration the lookahead scores with, given the world's.
    pub fn lookahead_rewards(&self, world: &herd_sim::RewardConfig) -> herd_sim::RewardConfig {
        herd_sim::RewardConfig {
            shaping: world.shaping && self.lookahead_reward == LookaheadReward::Training,
            ..world.clone()
        }
    }
}

/// What fills the replay memory before RL (SPEC §7).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MemoryInit {
    /// Episodes of the ORCA robot ("with demo" rows).
    Demo,
    /// Episodes of uniformly random actions ("without demo" rows).
    Random,
    /// Nothing.
    None,
}

/// When TD targets are computed (SPEC §7).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TdTarget {
    /// At sampling time with the current target network (paper Algorithm 1).
    Sampled,
    /// Once, when pushed, with the target network of that time (CrowdNav).
    Stored,
}

/// HER's choice of relabelled goals.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HerStrategy {
    /// The final position (the paper's).
    Final,
    /// `her_k` positions reached at uniformly drawn steps.
    Future,
}

/// Training (SPEC §7).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    /// RL episodes per stage.
    pub episodes: u64,
    /// Human counts of the curriculum's earlier stages, e.g. `[1]`: stage 1 trains with 1
    /// human, then the last stage with `env.humans`, starting from stage 1's weights.
    pub curriculum: Vec<usize>,
    pub memory_init: MemoryInit,
    /// Episodes run to fill the memory before RL (3000, as CrowdNav's IL episodes).
    pub init_episodes: u64,
    /// Safety space of the ORCA demonstrator (m); CrowdNav uses 0.15 with an invisible robot
    /// so that it keeps clear of humans who will not yield.
    pub demo_safety_space: f64,
    /// Imitation-learning epochs over the initial memory before RL (0: none; 50 for RL+IL).
    pub il_epochs: u64,
    pub il_learning_rate: f64,
    pub rl_learning_rate: f64,
    pub momentum: f64,
    pub batch_size: usize,
    /// Gradient steps after each training episode.
    pub batches_per_episode: u64,
    /// Copy the model into the target network every this many episodes.
    pub target_update_every: u64,
    pub epsilon_start: f64,
    pub epsilon_end: f64,
    /// ε decays linearly over this many episodes (the paper's 5000; CrowdNav's 4000).
    pub epsilon_decay_episodes: u64,
    pub memory_capacity: usize,
    pub td_target: TdTarget,
    /// Hindsight experience replay: relabel Timeout episodes with the final position as goal.
    pub her: bool,
    /// Skip relabelling a Timeout that ends with a human within the danger zone (the paper's
    /// "Timeout without causing discomfort to humans"); Algorithm 1 itself has no such
    /// condition.
    pub her_skip_danger: bool,
    /// Which goals HER relabels a Timeout with: the final position (the paper's), or `her_k`
    /// positions reached along the episode (see `experience`).
    pub her_strategy: HerStrategy,
    /// Relabelled goals per Timeout episode with the 'future' strategy.
    pub her_k: usize,
    /// End a curriculum stage early once a validation's success reaches this (e.g. 0.9);
    /// `episodes` stays its budget. The last stage always runs its budget. None: off.
    pub stage_success_gate: Option<f64>,
    /// Validate every this many episodes (and at the start and end of each stage).
    pub val_every: u64,
    pub val_episodes: u64,
    pub test_episodes: u64,
    /// Write a checkpoint every this many episodes.
    pub checkpoint_every: u64,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            episodes: 10_000,
            curriculum: Vec::new(),
            memory_init: MemoryInit::Demo,
            init_episodes: 3000,
            demo_safety_space: 0.15,
            il_epochs: 0,
            il_learning_rate: 0.01,
            rl_learning_rate: 0.001,
            momentum: 0.9,
            batch_size: 100,
            batches_per_episode: 100,
            target_update_every: 50,
            epsilon_start: 0.5,
            epsilon_end: 0.1,
            epsilon_decay_episodes: 5000,
            memory_capacity: 100_000,
            td_target: TdTarget::Sampled,
            her: false,
            her_skip_danger: true,
            her_strategy: HerStrategy::Final,
            her_k: 4,
            stage_success_gate: None,
            val_every: 1000,
            val_episodes: 100,
            test_episodes: 500,
            checkpoint_every: 500,
        }
    }
}

/// The learner of a run and its fields: `[train]`, tagged by `algorithm`.
#[derive(Clone, Debug, PartialEq)]
pub enum Learning {
    /// `algorithm = "value"` (the default): the paper's value learning (SPEC §7).
    Value(TrainConfig),
    /// `algorithm = "ppo"`: proximal policy optimisation ([`crate::ppo`]).
    Ppo(PpoConfig),
}

impl Default for Learning {
    fn default() -> Self {
        Learning::Value(TrainConfig::default())
    }
}

impl Learning {
    /// The value learner's fields, if this is a value run.
    pub fn value(&self) -> Option<&TrainConfig> {
        match self {
            Learning::Value(t) => Some(t),
            Learning::Ppo(_) => None,
        }
    }
    /// PPO's fields, if this is a PPO run.
    pub fn ppo(&self) -> Option<&PpoConfig> {
        match self {
            Learning::Ppo(p) => Some(p),
            Learning::Value(_) => None,
        }
    }
    /// `"value"` or `"ppo"`.
    pub fn algorithm(&self) -> &'static str {
        match self {
            Learning::Value(_) => "value",
            Learning::Ppo(_) => "ppo",
        }
    }
}

/// A value run's `[train]` is written without `algorithm` (so its folder keeps its bytes);
/// a PPO run's starts with `algorithm = "ppo"`.
impl Serialize for Learning {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        #[derive(Serialize)]
        struct Tagged<'a> {
            algorithm: &'static str,
            #[serde(flatten)]
            cfg: &'a PpoConfig,
        }
        match self {
            Learning::Value(t) => t.serialize(s),
            Learning::Ppo(p) => Tagged {
                algorithm: "ppo",
                cfg: p,
            }
            .serialize(s),
        }
    }
}

impl<'de> Deserialize<'de> for Learning {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        let mut t = toml::Table::deserialize(d)?;
        let algorithm = match t.remove("algorithm") {
            None => "value".to_string(),
            Some(toml::Value::String(a)) => a,
            Some(v) => {
                return Err(D::Error::custom(format!(
                    "algorithm = {v}: give a string, \"value\" or \"ppo\""
                )));
            }
        };
        fn fields<T: serde::de::DeserializeOwned, E: Error>(t: toml::Table) -> Result<T, E> {
            serde_path_to_error::deserialize(toml::Value::Table(t)).map_err(|e| {
                let path = e.path().to_string();
                let m = e.into_inner().message().to_string();
                E::custom(if path == "." {
                    m
                } else {
                    format!("`{path}`: {m}")
                })
            })
        }
        match algorithm.as_str() {
            "value" => fields(t).map(Learning::Value),
            "ppo" => fields(t).map(Learning::Ppo),
            other => Err(D::Error::custom(format!(
                "algorithm = \"{other}\": unknown learner; give \"value\" (the default) or \"ppo\""
            ))),
        }
    }
}

/// One run.
#[derive(Clone, Debug, PartialEq, Default, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RunConfig {
    /// Seeds network initialisation, exploration and batch sampling (scenarios are seeded by
    /// case, as in CrowdNav).
    pub seed: u64,
    pub env: EnvConfig,
    /// The value learner's policy (a PPO run has none: it is not written).
    pub policy: PolicyConfig,
    /// The value learner's network (a PPO run's is `train.net`: it is not written).
    pub model: ModelConfig,
    pub train: Learning,
}

/// Value runs are written as they always were; PPO runs without `[policy]` and `[model]`.
impl Serialize for RunConfig {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        #[derive(Serialize)]
        struct Value<'a> {
            seed: u64,
            env: &'a EnvConfig,
            policy: &'a PolicyConfig,
            model: &'a ModelConfig,
            train: &'a Learning,
        }
        #[derive(Serialize)]
        struct Ppo<'a> {
            seed: u64,
            env: &'a EnvConfig,
            train: &'a Learning,
        }
        let (seed, env, train) = (self.seed, &self.env, &self.train);
        match train {
            Learning::Value(_) => Value {
                seed,
                env,
                policy: &self.policy,
                model: &self.model,
                train,
            }
            .serialize(s),
            Learning::Ppo(_) => Ppo { seed, env, train }.serialize(s),
        }
    }
}

impl RunConfig {
    /// Parses TOML text (`source_name` names it in errors), applies `--set` overrides, and
    /// validates.
    pub fn from_toml(text: &str, source_name: &str, sets: &[String]) -> Result<Self, LearnError> {
        let err = |message: String| LearnError::Config {
            source_name: source_name.to_string(),
            message,
        };
        let mut value: toml::Table = toml::from_str(text).map_err(|e| {
            let at = e
                .span()
                .map(|s| format!(" at line {}", text[..s.start].lines().count().max(1)))
                .unwrap_or_default();
            err(format!("not valid TOML{at}: {}", e.message()))
        })?;
        for s in sets {
            apply_set(&mut value, s).map_err(|m| LearnError::Config {
                source_name: format!("--set {s}"),
                message: m,
            })?;
        }
        // `[env] scenario = "height"` (or a file): the scenario's world under the run's fields.
        if let Some(toml::Value::Table(env)) = value.get_mut("env") {
            herd_sim::scenarios::resolve_env_table(env).map_err(|e| err(e.to_string()))?;
        }
        refuse_value_tables(&value).map_err(err)?;
        // Runs from before the network family have a [model] table without a kind: SARL's.
        if let Some(toml::Value::Table(model)) = value.get_mut("model") {
            model
                .entry("kind")
                .or_insert_with(|| toml::Value::String("sarl".into()));
        }
        let cfg: RunConfig =
            serde_path_to_error::deserialize(toml::Value::Table(value)).map_err(|e| {
                let path = e.path().to_string();
                let message = e.into_inner().message().to_string();
                // `Learning` names a field inside [train] as "`her`: …": one dotted path.
                let inner = message
                    .strip_prefix('`')
                    .and_then(|m| m.split_once("`: "))
                    .filter(|_| path == "train");
                match inner {
                    Some((field, rest)) => err(format!("field `train.{field}`: {rest}")),
                    None => err(format!("field `{path}`: {message}")),
                }
            })?;
        cfg.validate().map_err(err)?;
        Ok(cfg)
    }

    /// Reads a config file.
    pub fn load(path: &std::path::Path, sets: &[String]) -> Result<Self, LearnError> {
        let text = std::fs::read_to_string(path).map_err(|e| LearnError::io(path, e))?;
        Self::from_toml(&text, &path.display().to_string(), sets)
    }

    /// The resolved configuration as TOML (every field written out).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a RunConfig always serialises")
    }

    /// The `--quick` variant of a recipe: the same code path with fewer episodes and
    /// demonstrations, so that it finishes in a few minutes.
    pub fn quick(mut self) -> Self {
        match &mut self.train {
            Learning::Value(t) => {
                t.episodes = t.episodes.min(300);
                t.init_episodes = t.init_episodes.min(300);
                t.il_epochs = t.il_epochs.min(10);
                t.epsilon_decay_episodes = t.epsilon_decay_episodes.min(150);
                t.val_every = t.val_every.min(100);
                t.checkpoint_every = t.checkpoint_every.min(100);
            }
            Learning::Ppo(p) => {
                // Five updates: CrowdNav++'s network takes about a minute each on one core.
                p.total_steps = p.total_steps.min(5 * p.batch() as u64);
                p.val_every = p.val_every.min(3);
                p.val_episodes = p.val_episodes.min(10);
                p.test_episodes = p.test_episodes.min(20);
                p.checkpoint_every = p.checkpoint_every.min(2);
            }
        }
        self
    }

    /// Range checks; the message names the field and what is allowed.
    pub fn validate(&self) -> Result<(), String> {
        self.env.validate().map_err(|e| e.to_string())?;
        let t = match &self.train {
            Learning::Value(t) => t,
            Learning::Ppo(p) => return p.validate_for(&self.env),
        };
        self.model.validate()?;
        let p = &self.policy;
        if !(p.gamma > 0.0 && p.gamma <= 1.0) {
            return Err(format!("policy.gamma = {}: must be in (0, 1]", p.gamma));
        }
        p.action_space
            .check(self.env.kinematics, "policy.action_space")?;
        self.encoder()?;
        let pos = [
            ("train.batch_size", t.batch_size as f64),
            ("train.memory_capacity", t.memory_capacity as f64),
            ("train.target_update_every", t.target_update_every as f64),
            ("train.val_every", t.val_every as f64),
            ("train.checkpoint_every", t.checkpoint_every as f64),
        ];
        for (f, v) in pos {
            if v < 1.0 {
                return Err(format!("{f} = {v}: must be at least 1"));
            }
        }
        let lrs = [
            ("train.il_learning_rate", t.il_learning_rate),
            ("train.rl_learning_rate", t.rl_learning_rate),
        ];
        for (f, v) in lrs {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("{f} = {v}: must be a finite number > 0"));
            }
        }
        if !(0.0..1.0).contains(&t.momentum) {
            return Err(format!(
                "train.momentum = {}: must be in [0, 1)",
                t.momentum
            ));
        }
        for (f, v) in [
            ("train.epsilon_start", t.epsilon_start),
            ("train.epsilon_end", t.epsilon_end),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return Err(format!("{f} = {v}: must be in [0, 1]"));
            }
        }
        if !(t.demo_safety_space.is_finite() && t.demo_safety_space >= 0.0) {
            return Err(format!(
                "train.demo_safety_space = {}: must be a finite number ≥ 0",
                t.demo_safety_space
            ));
        }
        if t.val_episodes > herd_sim::scenario::CASE_CAPACITY {
            return Err(format!(
                "train.val_episodes = {}: at most 1000 (the val phase's case capacity)",
                t.val_episodes
            ));
        }
        if t.test_episodes > herd_sim::scenario::CASE_CAPACITY {
            return Err(format!(
                "train.test_episodes = {}: at most 1000 (the test phase's case capacity)",
                t.test_episodes
            ));
        }
        if !(1..=64).contains(&t.her_k) {
            return Err(format!("train.her_k = {}: must be 1 to 64", t.her_k));
        }
        if let Some(g) = t.stage_success_gate
            && !(g > 0.0 && g <= 1.0)
        {
            return Err(format!(
                "train.stage_success_gate = {g}: must be a success rate in (0, 1], or left out"
            ));
        }
        if t.curriculum.iter().any(|&h| h > 1000) {
            return Err("train.curriculum: human counts must be at most 1000".to_string());
        }
        Ok(())
    }

    /// Whether `other` continues this run: the same configuration but, perhaps, for the
    /// learning rates (what a run that diverged resumes with).
    pub fn same_run_as(&self, other: &RunConfig) -> bool {
        let mut a = other.clone();
        match (&mut a.train, &self.train) {
            (Learning::Value(a), Learning::Value(s)) => {
                a.rl_learning_rate = s.rl_learning_rate;
                a.il_learning_rate = s.il_learning_rate;
            }
            (Learning::Ppo(a), Learning::Ppo(s)) => a.lr = s.lr,
            _ => return false,
        }
        &a == self
    }

    /// Human counts of every stage's training and validation world, in order (the last is
    /// `env.humans`, unless the network kind trains in a world of its own, as CADRL's 1
    /// human). The test world always has `env.humans`.
    pub fn stages(&self) -> Vec<usize> {
        let Learning::Value(t) = &self.train else {
            return vec![self.env.humans];
        };
        let mut s = t.curriculum.clone();
        s.push(self.env.humans);
        s.into_iter().map(|h| self.model.stage_humans(h)).collect()
    }

    /// The run's joint-state encoder: the kind's ([`ModelConfig::encoder`]), with the
    /// obstacles' rows when `policy.obstacle_rows`, padded where the world's observed crowd
    /// varies ([`crate::encoder::for_world`]); what the trainer and a loaded policy use.
    pub fn encoder(&self) -> Result<Box<dyn crate::encoder::Encoder>, String> {
        let mut e = self.model.encoder(self.env.kinematics);
        if self.policy.obstacle_rows {
            e = Box::new(crate::encoder::ObstacleRows::of_world(e, &self.env)?);
        }
        Ok(crate::encoder::for_world(e, &self.env))
    }

    /// The lookahead policy's configuration as the network kind uses it.
    pub fn effective_policy(&self) -> PolicyConfig {
        PolicyConfig {
            lookahead: self.model.lookahead(self.policy.lookahead),
            ..self.policy.clone()
        }
    }
}

/// A PPO run has no `[policy]` or `[model]`: they are the value learner's.
fn refuse_value_tables(value: &toml::Table) -> Result<(), String> {
    let ppo = value
        .get("train")
        .and_then(|t| t.get("algorithm"))
        .and_then(|a| a.as_str())
        == Some("ppo");
    match ["policy", "model"]
        .into_iter()
        .find(|k| value.contains_key(*k))
    {
        Some(k) if ppo => Err(format!(
            "[{k}]: a PPO run (train.algorithm = \"ppo\") has no [{k}]; its network is \
             [train.net] and its actions train.action_space: move the fields there, or drop them"
        )),
        _ => Ok(()),
    }
}

/// Applies one `key=value` override to a TOML table. The value is parsed as TOML (a number,
/// boolean, array, or quoted string); anything else is taken as a bare string.
fn apply_set(table: &mut toml::Table, set: &str) -> Result<(), String> {
    let (key, raw) = set
        .split_once('=')
        .ok_or_else(|| "expected key=value, e.g. train.episodes=200".to_string())?;
    let key = key.trim();
    let raw = raw.trim();
    let value: toml::Value = match toml::from_str::<toml::Table>(&format!("v = {raw}")) {
        Ok(mut t) => t.remove("v").expect("just parsed"),
        Err(_) => toml::Value::String(raw.to_string()),
    };
    let parts: Vec<&str> = key.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err(format!("bad key `{key}`"));
    }
    let mut t = table;
    for p in &parts[..parts.len() - 1] {
        let entry = t
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        t = entry
            .as_table_mut()
            .ok_or_else(|| format!("`{p}` in `{key}` is not a table"))?;
    }
    t.insert(parts[parts.len() - 1].to_string(), value);
    Ok(())
}
