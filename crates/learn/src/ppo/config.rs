//! `PpoConfig`: PPO's hyper-parameters (PROTOCOLS.md's shared PPO), the network and the
//! action head, with [`PpoConfig::validate`] naming the field and the fix.

use herd_sim::ActionSpace;
use serde::{Deserialize, Serialize};

/// How the learning rate moves over the run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LrSchedule {
    /// `lr` at every update (DS-RNN, CrowdNav++).
    #[default]
    Constant,
    /// `lr·(1 − u/U)` at update `u` of `U` (HEIGHT): `lr` at the first, `lr/U` at the last.
    Linear,
}

/// The actor-critic network, tagged by `kind`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum PpoNet {
    /// Separate actor and critic MLPs with tanh ([`super::MlpActorCritic`]).
    Mlp {
        /// Widths of the hidden layers of each tower (units).
        hidden: Vec<usize>,
    },
    /// DS-RNN's spatio-temporal graph network ([`super::DsRnn`]), recurrent.
    Dsrnn(super::DsRnnConfig),
    /// CrowdNav++'s self-attention network ([`super::CrowdnavPp`]), recurrent.
    CrowdnavPp(super::CrowdnavPpConfig),
    /// HEIGHT's self-attention and lidar network ([`super::HeightNet`]), recurrent.
    Height(super::HeightConfig),
}

impl PpoNet {
    /// Values per observation of a world with `humans` human slots, and the function that
    /// builds them from the joint layout.
    pub fn features(&self, humans: usize) -> (usize, super::envs::FeatureFn) {
        match self {
            PpoNet::Mlp { .. } => (super::feature_dim(humans), |j, out| {
                super::features(j.robot, j.humans, j.mask, out)
            }),
            PpoNet::Dsrnn(_) => (super::dsrnn_obs_dim(humans), |j, out| {
                super::dsrnn_features(j.robot, j.humans, j.mask, out)
            }),
            PpoNet::CrowdnavPp(_) => (
                super::crowdnav_pp_obs_dim(humans),
                super::crowdnav_pp_features,
            ),
            PpoNet::Height(c) => (
                super::height_obs_dim(humans, c.rays),
                super::height_features,
            ),
        }
    }

    /// `"mlp"`, `"dsrnn"`, `"crowdnav_pp"`, `"height"`: the `kind`.
    pub fn kind(&self) -> &'static str {
        match self {
            PpoNet::Mlp { .. } => "mlp",
            PpoNet::Dsrnn(_) => "dsrnn",
            PpoNet::CrowdnavPp(_) => "crowdnav_pp",
            PpoNet::Height(_) => "height",
        }
    }
}

impl Default for PpoNet {
    fn default() -> Self {
        PpoNet::Mlp {
            hidden: vec![64, 64],
        }
    }
}

/// PPO's settings. Defaults are PROTOCOLS.md's shared PPO with DS-RNN's numbers (12 envs ×
/// 30 steps, lr 4e-5, 5 epochs, 2 minibatches, entropy 0, value 0.5).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PpoConfig {
    /// Seeds the network's initialisation, the worlds' training cases, the actions'
    /// sampling and the minibatches (each a ChaCha8 stream derived from it). In a run
    /// folder it is the run's `seed` (not a `[train]` field).
    #[serde(skip)]
    pub seed: u64,
    /// Worlds stepped together (the network's batch when acting).
    pub n_envs: usize,
    /// Steps per world per rollout (one update's batch is `n_envs × n_steps` steps).
    pub n_steps: usize,
    /// Env steps of the run (all worlds together); the run makes
    /// `⌊total_steps / (n_envs·n_steps)⌋` updates.
    pub total_steps: u64,
    /// Passes over each rollout.
    pub epochs: usize,
    /// Minibatches per epoch (`n_envs·n_steps` must be a multiple of it).
    pub minibatches: usize,
    /// Adam's learning rate (per update, at its start for `linear`).
    pub lr: f32,
    pub lr_schedule: LrSchedule,
    /// Adam's ε (added after `√v̂`).
    pub adam_eps: f32,
    /// Discount per env step.
    pub gamma: f32,
    /// GAE's λ.
    pub gae_lambda: f32,
    /// The surrogate's ratio clip ε: the ratio is kept within `[1 − ε, 1 + ε]`.
    pub clip: f32,
    /// The value's clip: the new value is kept within this of the rollout's value (in the
    /// units of the return).
    pub value_clip: f32,
    /// Weight of the entropy bonus (nats⁻¹ in loss units).
    pub entropy_coef: f32,
    /// Weight of the value loss.
    pub value_coef: f32,
    /// The global gradient norm is clipped to this.
    pub max_grad_norm: f32,
    /// The discrete action set (a categorical head); absent: continuous `[−1, 1]²`
    /// commands (a diagonal-Gaussian head with a learned log-std).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub action_space: Option<ActionSpace>,
    /// The Gaussian head's starting log-std (nats; 0 = std 1 as in DS-RNN).
    pub log_std_init: f32,
    /// Validate the deterministic policy every this many updates (and after the last), on
    /// `val_episodes` validation cases.
    pub val_every: u64,
    /// Validation cases per validation (100 as the value runs).
    pub val_episodes: u64,
    /// Test cases of the final test (500, as every protocol).
    pub test_episodes: u64,
    /// Write a checkpoint every this many updates (each takes a few milliseconds for the
    /// protocols' networks, so 50 loses at most a minute or two of work to a kill).
    pub checkpoint_every: u64,
    /// The network.
    pub net: PpoNet,
}

impl Default for PpoConfig {
    fn default() -> Self {
        PpoConfig {
            seed: 0,
            n_envs: 12,
            n_steps: 30,
            total_steps: 10_000_000,
            epochs: 5,
            minibatches: 2,
            lr: 4e-5,
            lr_schedule: LrSchedule::Constant,
            adam_eps: 1e-5,
            gamma: 0.99,
            gae_lambda: 0.95,
            clip: 0.2,
            value_clip: 0.2,
            entropy_coef: 0.0,
            value_coef: 0.5,
            max_grad_norm: 0.5,
            action_space: None,
            log_std_init: 0.0,
            val_every: 500,
            val_episodes: 100,
            test_episodes: 500,
            checkpoint_every: 50,
            net: PpoNet::default(),
        }
    }
}

impl PpoConfig {
    /// What the worlds are commanded with: indices into `action_space`, or two values.
    pub fn command(&self) -> herd_sim::Command {
        match self.action_space {
            Some(space) => herd_sim::Command::Discrete(space),
            None => herd_sim::Command::Continuous,
        }
    }

    /// Steps per update (`n_envs·n_steps`).
    pub fn batch(&self) -> usize {
        self.n_envs * self.n_steps
    }

    /// Updates of the run.
    pub fn updates(&self) -> u64 {
        self.total_steps / self.batch().max(1) as u64
    }

    /// The learning rate of update `u` (0-based).
    pub fn lr_at(&self, u: u64) -> f32 {
        match self.lr_schedule {
            LrSchedule::Constant => self.lr,
            LrSchedule::Linear => {
                let frac = 1.0 - u as f64 / self.updates().max(1) as f64;
                (self.lr as f64 * frac) as f32
            }
        }
    }

    /// [`PpoConfig::validate`], then the fields that depend on the world: the action set
    /// must suit the robot's kinematics; validation and test cases fit their phases.
    pub fn validate_for(&self, env: &herd_sim::EnvConfig) -> Result<(), String> {
        self.validate()
            .map_err(|m| m.replacen("ppo.", "train.", 1))?;
        if let Some(space) = self.action_space {
            space.check(env.kinematics, "train.action_space")?;
        }
        if let PpoNet::Dsrnn(super::DsRnnConfig { humans, .. })
        | PpoNet::CrowdnavPp(super::CrowdnavPpConfig { humans, .. })
        | PpoNet::Height(super::HeightConfig { humans, .. }) = &self.net
            && *humans != env.max_humans()
        {
            return Err(format!(
                "train.net.humans = {}: the world has {} human slots (env.humans + \
                 env.static_humans); set train.net.humans = {}",
                humans,
                env.max_humans(),
                env.max_humans()
            ));
        }
        if let PpoNet::Height(c) = &self.net {
            check_rays(c.rays, env)?;
        }
        let cap = herd_sim::scenario::CASE_CAPACITY;
        for (f, v) in [
            ("val_episodes", self.val_episodes),
            ("test_episodes", self.test_episodes),
        ] {
            if v == 0 || v > cap {
                return Err(format!("train.{f} = {v}: must be 1 to {cap}"));
            }
        }
        for (f, v) in [
            ("val_every", self.val_every),
            ("checkpoint_every", self.checkpoint_every),
        ] {
            if v == 0 {
                return Err(format!("train.{f} = 0: must be at least 1 (updates)"));
            }
        }
        Ok(())
    }

    /// Checks every field; `Err` names the field, its value and what is allowed.
    pub fn validate(&self) -> Result<(), String> {
        let counts = [
            ("n_envs", self.n_envs),
            ("n_steps", self.n_steps),
            ("epochs", self.epochs),
            ("minibatches", self.minibatches),
        ];
        for (f, v) in counts {
            if v == 0 {
                return Err(format!("ppo.{f} = 0: must be at least 1"));
            }
        }
        if self.n_envs > 1 << 16 || self.n_steps > 1 << 16 {
            return Err(format!(
                "ppo.n_envs = {}, ppo.n_steps = {}: each must be at most 65536",
                self.n_envs, self.n_steps
            ));
        }
        if !self.batch().is_multiple_of(self.minibatches) {
            return Err(format!(
                "ppo.minibatches = {}: must divide n_envs·n_steps = {}",
                self.minibatches,
                self.batch()
            ));
        }
        if self.total_steps < self.batch() as u64 {
            return Err(format!(
                "ppo.total_steps = {}: must be at least n_envs·n_steps = {} (one update)",
                self.total_steps,
                self.batch()
            ));
        }
        self.check_reals()?;
        match &self.net {
            PpoNet::Mlp { hidden } => {
                if hidden.is_empty() || hidden.iter().any(|&h| h == 0 || h > 4096) {
                    return Err(format!(
                        "ppo.net.hidden = {hidden:?}: give one width or more, each 1 to 4096"
                    ));
                }
            }
            recurrent @ (PpoNet::Dsrnn(_) | PpoNet::CrowdnavPp(_) | PpoNet::Height(_)) => {
                if let PpoNet::Dsrnn(c) = recurrent {
                    c.validate("ppo.net.")?;
                }
                if let PpoNet::CrowdnavPp(c) = recurrent {
                    c.validate("ppo.net.")?;
                }
                if let PpoNet::Height(c) = recurrent {
                    c.validate("ppo.net.")?;
                }
                if !self.n_envs.is_multiple_of(self.minibatches) {
                    return Err(format!(
                        "ppo.minibatches = {}: a recurrent network's minibatches are whole \
                         sequences of n_envs / minibatches worlds, so it must divide \
                         n_envs = {}",
                        self.minibatches, self.n_envs
                    ));
                }
            }
        }
        Ok(())
    }

    fn check_reals(&self) -> Result<(), String> {
        let unit = [("gamma", self.gamma), ("gae_lambda", self.gae_lambda)];
        for (f, v) in unit {
            if !(0.0..=1.0).contains(&v) {
                return Err(format!("ppo.{f} = {v}: must be in [0, 1]"));
            }
        }
        let positive = [
            ("lr", self.lr),
            ("adam_eps", self.adam_eps),
            ("clip", self.clip),
            ("value_clip", self.value_clip),
            ("max_grad_norm", self.max_grad_norm),
        ];
        for (f, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("ppo.{f} = {v}: must be a positive finite number"));
            }
        }
        let non_negative = [
            ("entropy_coef", self.entropy_coef),
            ("value_coef", self.value_coef),
        ];
        for (f, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("ppo.{f} = {v}: must be a finite number ≥ 0"));
            }
        }
        if !(self.log_std_init.is_finite() && self.log_std_init.abs() <= 10.0) {
            return Err(format!(
                "ppo.log_std_init = {}: must be within [-10, 10]",
                self.log_std_init
            ));
        }
        Ok(())
    }
}

/// HEIGHT's network reads `rays` lidar ranges: the world's lidar must give as many.
fn check_rays(rays: usize, env: &herd_sim::EnvConfig) -> Result<(), String> {
    match env.sensor.lidar {
        Some(l) if l.rays as usize == rays => Ok(()),
        Some(l) => Err(format!(
            "train.net.rays = {rays}: the world's lidar has {} rays (env.sensor.lidar.rays); \
             set train.net.rays = {}",
            l.rays, l.rays
        )),
        None => Err(format!(
            "train.net.rays = {rays}: the world has no lidar; give it one \
             (env.sensor.lidar = {{ rays = {rays}, range = 25.0 }}, as scenario \"height\") \
             or pick another train.net.kind"
        )),
    }
}
