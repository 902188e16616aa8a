//! The PPO learner: rollouts over the worlds, GAE, epochs × minibatches of the clipped
//! loss, Adam; per-update statistics; the deterministic policy's evaluation.

use std::time::Instant;

use herd_nn::adam::{Adam, clip_grad_norm};
use herd_nn::layers::{DiagGaussian, ParamGrad, Params};
use herd_runlog::UpdateRow;
use herd_sim::policy::mix;
use herd_sim::{EnvConfig, Outcome, Phase};
use rand::{RngExt as _, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::config::{PpoConfig, PpoNet};
use super::crowdnav_pp::CrowdnavPp;
use super::dsrnn::DsRnn;
use super::envs::Envs;
use super::gae::{gae, normalise};
use super::height::HeightNet;
use super::loss::{Actions, Head, LossCoefs, LossParts, Targets, ppo_loss};
use super::net::{MlpActorCritic, PolicyNet};
use crate::error::LearnError;

/// Stream of the network's initialisation: `mix(seed, NET_STREAM)`.
const NET_STREAM: u64 = 0x50_504f_4e45;
/// Stream of update `u`'s action sampling: `mix(mix(seed, ACT_STREAM), u)`.
const ACT_STREAM: u64 = 0x50_504f_4143;
/// Stream of update `u`'s minibatch shuffles: `mix(mix(seed, SHUFFLE_STREAM), u)`.
const SHUFFLE_STREAM: u64 = 0x50_504f_5348;

/// A trained (or training) PPO policy: the network and its action head.
pub struct PpoPolicy {
    /// The actor-critic.
    pub net: Box<dyn PolicyNet>,
    /// The action distribution (with the Gaussian's learned log-std).
    pub head: Head,
}

impl PpoPolicy {
    /// The network `cfg.net` for a world of `humans` human slots and `head`, initialised
    /// from `mix(cfg.seed, NET_STREAM)`.
    pub fn new(cfg: &PpoConfig, humans: usize, head: Head) -> PpoPolicy {
        let seed = mix(cfg.seed, NET_STREAM);
        let (obs_dim, _) = cfg.net.features(humans);
        let net: Box<dyn PolicyNet> = match &cfg.net {
            PpoNet::Mlp { hidden } => {
                Box::new(MlpActorCritic::new(obs_dim, head.dim(), hidden, seed))
            }
            PpoNet::Dsrnn(c) => Box::new(DsRnn::new(c, head.dim(), seed)),
            PpoNet::CrowdnavPp(c) => Box::new(CrowdnavPp::new(c, head.dim(), seed)),
            PpoNet::Height(c) => Box::new(HeightNet::new(c, head.dim(), seed)),
        };
        PpoPolicy { net, head }
    }

    /// The head of `cfg`'s action setting for `env`'s action set.
    pub fn head_for(cfg: &PpoConfig, env: &EnvConfig) -> Head {
        match cfg.action_space {
            Some(space) => Head::Categorical {
                n: space.build(env.robot_v_pref).len(),
            },
            None => Head::Gaussian(DiagGaussian::new(2, cfg.log_std_init)),
        }
    }

    /// Every parameter with its gradient: the network's, then the head's log-std.
    pub fn params_and_grads(&mut self) -> Vec<ParamGrad<'_>> {
        let mut ps = self.net.params_and_grads();
        ps.extend(self.head.params_and_grads());
        ps
    }

    /// Every parameter value in [`PpoPolicy::params_and_grads`]' order, concatenated.
    pub fn weights(&mut self) -> Vec<f32> {
        let mut w = Vec::new();
        for p in self.params_and_grads() {
            w.extend_from_slice(p.value);
        }
        w
    }

    /// The deterministic policy's actions (argmax / mean) for `batch` observations.
    pub fn act_deterministic(&mut self, obs: &[f32], batch: usize) -> Actions {
        let out = self.net.forward(obs, 1, batch, &mut [], &[]);
        self.head.mode(&out.head, batch)
    }
}

/// What one update did: its row of `updates.csv` (the schema's [`UpdateRow`]: losses are
/// means over every minibatch of every epoch, `grad_norm` the mean global norm before
/// clipping) and its speed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct UpdateStats {
    /// The update's row of `updates.csv`.
    #[serde(flatten)]
    pub row: UpdateRow,
    /// Env steps per second of wall clock over the rollout and the update (the one field
    /// that is not a function of the seed).
    pub steps_per_s: f64,
}

/// A finished run: its statistics and its policy.
pub struct PpoRun {
    pub stats: Vec<UpdateStats>,
    pub policy: PpoPolicy,
}

fn config_error(message: String) -> LearnError {
    LearnError::Config {
        source_name: "ppo".into(),
        message,
    }
}

/// Trains `cfg.updates()` updates in `env`'s worlds; see [`train_with`].
pub fn train(cfg: &PpoConfig, env: &EnvConfig) -> Result<PpoRun, LearnError> {
    train_with(cfg, env, &mut |_| {})
}

/// Trains, calling `on_update` after each update. Errors: an invalid config (naming the
/// field), a world that cannot be built, or a diverging run (a non-finite loss, gradient,
/// output or weight: the error names `train.lr`).
pub fn train_with(
    cfg: &PpoConfig,
    env: &EnvConfig,
    on_update: &mut dyn FnMut(&UpdateStats),
) -> Result<PpoRun, LearnError> {
    cfg.validate().map_err(config_error)?;
    let mut envs = Envs::new(env, cfg.n_envs, cfg.command())?;
    envs.reset_all(cfg.seed)?;
    let mut core = Core::new(cfg, &envs);
    let mut stats = Vec::new();
    for u in 0..cfg.updates() {
        let s = core.update(&mut envs, u)?;
        on_update(&s);
        stats.push(s);
    }
    Ok(PpoRun {
        stats,
        policy: core.policy,
    })
}

/// One rollout: rows step-major (`t·n_envs + i`).
struct Rollout {
    /// The recurrent state before the first step, `[n_envs, state_dim]`.
    state0: Vec<f32>,
    /// Whether each row begins an episode.
    starts: Vec<bool>,
    obs: Vec<f32>,
    actions: Actions,
    logp: Vec<f32>,
    values: Vec<f32>,
    rewards: Vec<f32>,
    done: Vec<bool>,
    /// Ended episodes' `(return, reached the goal)`.
    episodes: Vec<(f64, bool)>,
}

impl Actions {
    fn extend(&mut self, other: &Actions) {
        match (self, other) {
            (Actions::Discrete(a), Actions::Discrete(b)) => a.extend_from_slice(b),
            (Actions::Continuous(a), Actions::Continuous(b)) => a.extend_from_slice(b),
            _ => unreachable!("actions of one kind per rollout"),
        }
    }

    /// Rows `idx` (`dim` values per row when continuous).
    fn gather(&self, idx: &[usize], dim: usize) -> Actions {
        match self {
            Actions::Discrete(a) => Actions::Discrete(idx.iter().map(|&i| a[i]).collect()),
            Actions::Continuous(a) => Actions::Continuous(gather(a, idx, dim)),
        }
    }
}

fn gather<T: Copy>(x: &[T], idx: &[usize], dim: usize) -> Vec<T> {
    let mut out = Vec::with_capacity(idx.len() * dim);
    for &i in idx {
        out.extend_from_slice(&x[i * dim..(i + 1) * dim]);
    }
    out
}

fn all_finite(x: &[f32]) -> bool {
    x.iter().all(|v| v.is_finite())
}

/// The learner's state between updates: the policy, Adam, and what each world carries
/// into the next rollout (its episode's return so far, the network's recurrent state, and
/// whether its next row begins an episode).
pub(crate) struct Core {
    pub(crate) cfg: PpoConfig,
    pub(crate) policy: PpoPolicy,
    pub(crate) adam: Adam,
    /// Each world's return so far in its episode.
    pub(crate) returns: Vec<f64>,
    /// Env steps of the run so far (all worlds).
    pub(crate) steps: u64,
    /// The network's recurrent state per world, `[n_envs, state_dim]` (empty when
    /// feed-forward).
    pub(crate) state: Vec<f32>,
    /// Whether world `i`'s next observation begins an episode.
    pub(crate) fresh: Vec<bool>,
}

/// A minibatch's network input: `steps × batch` rows (step-major), the state before the
/// first step and the rows that begin an episode.
struct Seq {
    obs: Vec<f32>,
    steps: usize,
    state: Vec<f32>,
    starts: Vec<bool>,
}

/// Sums of one update's minibatch losses.
#[derive(Default)]
struct Sums {
    parts: [f64; 5],
    grad_norm: f64,
    n: usize,
}

impl Sums {
    fn add(&mut self, p: &LossParts, norm: f32) {
        let v = [p.policy, p.value, p.entropy, p.approx_kl, p.clip_fraction];
        for (s, x) in self.parts.iter_mut().zip(v) {
            *s += x as f64;
        }
        self.grad_norm += norm as f64;
        self.n += 1;
    }

    fn mean(&self, k: usize) -> f32 {
        (self.parts[k] / self.n.max(1) as f64) as f32
    }
}

impl Core {
    /// A fresh learner of `cfg` for `envs`.
    pub(crate) fn new(cfg: &PpoConfig, envs: &Envs) -> Core {
        let head = PpoPolicy::head_for(cfg, envs.worlds().config());
        let policy = PpoPolicy::new(cfg, envs.worlds().config().max_humans(), head);
        let n = cfg.n_envs;
        let mut adam = Adam::new(cfg.lr);
        adam.eps = cfg.adam_eps;
        Core {
            state: vec![0.0; n * policy.net.state_dim()],
            cfg: cfg.clone(),
            policy,
            adam,
            returns: vec![0.0; n],
            steps: 0,
            fresh: vec![true; n],
        }
    }

    fn diverged(&self, u: u64, what: &str) -> LearnError {
        config_error(format!(
            "training diverged at update {u}: {what}; the likely cause is train.lr = {}, too \
             large. In a run folder the last good checkpoint is kept: lower it and continue \
             with --resume (--set train.lr=…), or start again",
            self.cfg.lr
        ))
    }

    /// Update `u`: a rollout, GAE, and the epochs of minibatches.
    pub(crate) fn update(&mut self, envs: &mut Envs, u: u64) -> Result<UpdateStats, LearnError> {
        let start = Instant::now();
        let lr = self.cfg.lr_at(u);
        self.adam.lr = lr;
        let ro = self.rollout(envs, u)?;
        // V(s_T) from a copy of the state: the next rollout's first step reads s_T again.
        let mut state = self.state.clone();
        let last = self
            .policy
            .net
            .forward(&envs.obs, 1, envs.len(), &mut state, &self.fresh);
        if !all_finite(&last.value) {
            return Err(self.diverged(u, "a value of the rollout is not finite"));
        }
        let c = &self.cfg.clone();
        let (adv, ret) = gae(
            &ro.rewards,
            &ro.values,
            &ro.done,
            &last.value,
            c.gamma,
            c.gae_lambda,
        );
        let adv = normalise(&adv);
        let sums = self.optimise(&ro, &adv, &ret, envs.dim(), u)?;
        self.steps += c.batch() as u64;
        let n_ep = ro.episodes.len();
        let (ret_sum, succ) = ro.episodes.iter().fold((0.0, 0usize), |(r, s), &(x, ok)| {
            (r + x, s + usize::from(ok))
        });
        let per = |x: f64| if n_ep == 0 { f64::NAN } else { x / n_ep as f64 };
        let row = UpdateRow {
            update: u,
            steps: self.steps,
            lr,
            episodes: n_ep as u64,
            mean_return: per(ret_sum),
            success_rate: per(succ as f64),
            policy_loss: sums.mean(0),
            value_loss: sums.mean(1),
            entropy: sums.mean(2),
            approx_kl: sums.mean(3),
            clip_fraction: sums.mean(4),
            grad_norm: (sums.grad_norm / sums.n.max(1) as f64) as f32,
        };
        Ok(UpdateStats {
            row,
            steps_per_s: c.batch() as f64 / start.elapsed().as_secs_f64().max(1e-9),
        })
    }

    /// `n_steps` steps of every world, sampling from the policy (one batched forward per
    /// step) with update `u`'s stream.
    fn rollout(&mut self, envs: &mut Envs, u: u64) -> Result<Rollout, LearnError> {
        let c = &self.cfg;
        let n = envs.len();
        let mut rng = ChaCha8Rng::seed_from_u64(mix(mix(c.seed, ACT_STREAM), u));
        let rows = c.batch();
        let mut ro = Rollout {
            state0: self.state.clone(),
            starts: Vec::with_capacity(rows),
            obs: Vec::with_capacity(rows * envs.dim()),
            actions: match self.policy.head {
                Head::Categorical { .. } => Actions::Discrete(Vec::with_capacity(rows)),
                Head::Gaussian(_) => Actions::Continuous(Vec::with_capacity(rows * 2)),
            },
            logp: Vec::with_capacity(rows),
            values: Vec::with_capacity(rows),
            rewards: Vec::with_capacity(rows),
            done: Vec::with_capacity(rows),
            episodes: Vec::new(),
        };
        for _ in 0..c.n_steps {
            let out = self
                .policy
                .net
                .forward(&envs.obs, 1, n, &mut self.state, &self.fresh);
            if !(all_finite(&out.head) && all_finite(&out.value)) {
                return Err(self.diverged(u, "an output of the network is not finite"));
            }
            let (a, lp) = self.policy.head.sample(&out.head, n, &mut rng);
            ro.obs.extend_from_slice(&envs.obs);
            ro.starts.extend_from_slice(&self.fresh);
            let s = envs.step(&a)?;
            self.fresh.copy_from_slice(&s.ends);
            ro.actions.extend(&a);
            ro.logp.extend_from_slice(&lp);
            ro.values.extend_from_slice(&out.value);
            ro.rewards.extend_from_slice(&s.rewards);
            ro.done.extend_from_slice(&s.ends);
            for i in 0..n {
                self.returns[i] += s.rewards[i] as f64;
                if s.ends[i] {
                    let ok = s.outcomes[i] == Some(Outcome::ReachGoal);
                    ro.episodes.push((self.returns[i], ok));
                    self.returns[i] = 0.0;
                }
            }
        }
        Ok(ro)
    }

    /// `epochs` passes of `minibatches` minibatches over the rollout: random rows for a
    /// feed-forward network; for a recurrent one, whole `n_steps` sequences of
    /// `n_envs / minibatches` worlds, from the state each had at the rollout's start.
    fn optimise(
        &mut self,
        ro: &Rollout,
        adv: &[f32],
        ret: &[f32],
        dim: usize,
        u: u64,
    ) -> Result<Sums, LearnError> {
        let c = self.cfg.clone();
        let coefs = LossCoefs {
            clip: c.clip,
            value_clip: c.value_clip,
            value_coef: c.value_coef,
            entropy_coef: c.entropy_coef,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(mix(mix(c.seed, SHUFFLE_STREAM), u));
        let sd = self.policy.net.state_dim();
        let (n, t) = (c.n_envs, c.n_steps);
        // Feed-forward: rows; recurrent: worlds.
        let units = if sd == 0 { n * t } else { n };
        let mb = units / c.minibatches;
        let act_dim = self.policy.head.dim();
        let mut perm: Vec<usize> = (0..units).collect();
        let mut sums = Sums::default();
        for _ in 0..c.epochs {
            for i in (1..units).rev() {
                perm.swap(i, rng.random_range(0..=i));
            }
            for chunk in perm.chunks(mb) {
                // Rows of the minibatch, step-major over its worlds when recurrent.
                let (idx, steps, state): (Vec<usize>, usize, Vec<f32>) = if sd == 0 {
                    (chunk.to_vec(), 1, Vec::new())
                } else {
                    let idx = (0..t)
                        .flat_map(|s| chunk.iter().map(move |&w| s * n + w))
                        .collect();
                    (idx, t, gather(&ro.state0, chunk, sd))
                };
                let actions = ro.actions.gather(&idx, act_dim);
                let (old_logp, old_value) =
                    (gather(&ro.logp, &idx, 1), gather(&ro.values, &idx, 1));
                let (a, r) = (gather(adv, &idx, 1), gather(ret, &idx, 1));
                let tg = Targets {
                    actions: &actions,
                    old_logp: &old_logp,
                    old_value: &old_value,
                    adv: &a,
                    ret: &r,
                };
                let seq = Seq {
                    obs: gather(&ro.obs, &idx, dim),
                    steps,
                    state,
                    starts: if sd == 0 {
                        Vec::new()
                    } else {
                        gather(&ro.starts, &idx, 1)
                    },
                };
                self.step(&coefs, seq, &tg, u, &mut sums)?;
            }
        }
        Ok(sums)
    }

    /// One gradient step on one minibatch.
    fn step(
        &mut self,
        coefs: &LossCoefs,
        mut seq: Seq,
        t: &Targets<'_>,
        u: u64,
        sums: &mut Sums,
    ) -> Result<(), LearnError> {
        let b = t.adv.len() / seq.steps;
        self.policy.net.zero_grad();
        self.policy.head.zero_grad();
        let out = self
            .policy
            .net
            .forward(&seq.obs, seq.steps, b, &mut seq.state, &seq.starts);
        let (parts, grad) = ppo_loss(coefs, &mut self.policy.head, &out.head, &out.value, t);
        if !parts.total.is_finite() {
            return Err(self.diverged(u, &format!("the loss is {}", parts.total)));
        }
        self.policy.net.backward(&grad.head, &grad.value);
        let max_norm = self.cfg.max_grad_norm;
        let mut ps = self.policy.params_and_grads();
        let norm = clip_grad_norm(&mut ps, max_norm);
        if !norm.is_finite() {
            drop(ps);
            return Err(self.diverged(u, &format!("the gradient's norm is {norm}")));
        }
        self.adam.step(&mut ps);
        let finite = ps.iter().all(|p| all_finite(p.value));
        drop(ps);
        if !finite {
            return Err(self.diverged(u, "a weight is no longer finite"));
        }
        sums.add(&parts, norm);
        Ok(())
    }
}

/// How the deterministic policy did over some cases.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EvalStats {
    pub episodes: u64,
    pub success_rate: f64,
    pub collision_rate: f64,
    pub timeout_rate: f64,
    /// Mean undiscounted training return.
    pub mean_return: f64,
}

/// Plays each of `cases` of `phase` once in `env` with `policy`'s deterministic actions
/// (all cases as one batch of worlds).
pub fn evaluate(
    policy: &mut PpoPolicy,
    cfg: &PpoConfig,
    env: &EnvConfig,
    phase: Phase,
    cases: &[u64],
) -> Result<EvalStats, LearnError> {
    if cases.is_empty() {
        return Err(config_error(
            "evaluate: no cases given (give at least one)".into(),
        ));
    }
    let mut envs = Envs::for_cases(env, cfg, phase, cases)?;
    let n = cases.len();
    let mut ended: Vec<Option<Outcome>> = vec![None; n];
    let mut returns = vec![0.0f64; n];
    while ended.iter().any(Option::is_none) {
        let a = policy.act_deterministic(&envs.obs, n);
        let s = envs.step(&a)?;
        for i in 0..n {
            if ended[i].is_none() {
                returns[i] += s.rewards[i] as f64;
                if s.ends[i] {
                    ended[i] = s.outcomes[i].or(Some(Outcome::Timeout));
                }
            }
        }
    }
    let share = |o: Outcome| ended.iter().filter(|&&e| e == Some(o)).count() as f64 / n as f64;
    Ok(EvalStats {
        episodes: n as u64,
        success_rate: share(Outcome::ReachGoal),
        collision_rate: share(Outcome::Collision),
        timeout_rate: share(Outcome::Timeout),
        mean_return: returns.iter().sum::<f64>() / n as f64,
    })
}
