//! `Trainer`: the paper's training recipes end to end, resumable from checkpoints.
//!
//! For each stage (the curriculum's earlier stages, then `env.humans`):
//! 1. a fresh replay memory is filled from `init_episodes` episodes of the ORCA demonstrator
//!    or of random actions, stored by the usual rules (ReachGoal and Collision as they are,
//!    Timeout dropped unless HER relabels it);
//! 2. optionally, imitation learning: `il_epochs` epochs of SGD on the Monte-Carlo returns;
//! 3. RL: for each episode, ε from the linear schedule; validation every `val_every`
//!    episodes; one ε-greedy episode into memory; `batches_per_episode` SGD steps on
//!    `y = r + γ̄·V̂(J')` (`y = r` at episode end) with the target network V̂, copied from the
//!    model every `target_update_every` episodes.
//!
//! Then the final model is tested on the test cases. Every run folder holds `config.toml`
//! (resolved), `train.csv`, `val.csv`, `il.csv`, `timing.csv` ([`crate::logs`]), TensorBoard's
//! `events.out.tfevents.herd` of them (`herd_runlog::tensorboard`),
//! `checkpoint/` ([`crate::checkpoint`]), `model.safetensors` (with its SHA-256 in
//! `model.safetensors.sha256`) and `test.json`. Checkpoints are written atomically (new folder,
//! then the pointer file is replaced) with a digest of every file, and every random stream is
//! derived from `(seed, stage, episode)`, so a resumed run gives the same bytes as one that
//! never stopped. On resume the digests are checked and the logs are checked against the
//! checkpoint and cut back to it ([`crate::logs`]).

use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::time::Instant;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use herd_nn::{Sgd, ValueNet, Workspace};
use herd_sim::policy::mix;
use herd_sim::{
    CrowdEnv, EnvConfig, EpisodeSummary, GAMMA, Metrics, OrcaPolicy, Outcome, Phase, RandomPolicy,
    RobotPolicy, SummaryObserver, play_episode,
};

use crate::checkpoint::{CheckpointState, VALUE_FILES};
use crate::config::{HerStrategy, MemoryInit, RunConfig, TdTarget, TrainConfig};
use crate::error::LearnError;
use crate::experience::Trace;
use crate::folder::RunFolder;
use crate::learner::{Advance, Learner};
use crate::logs::Logs;
pub use crate::logs::{IL_HEADER, TIMING_HEADER, TRAIN_HEADER, VAL_HEADER};
use crate::memory::ReplayMemory;
use crate::policy::{EpsilonGreedy, LookaheadPolicy};
use herd_runlog::{IlRow, TimingRow, TrainRow, ValRow};

/// What the trainer reports as it goes (for progress bars).
#[derive(Clone, Debug)]
pub enum Progress {
    /// Filling the memory: `done` of `total` initial episodes of stage `stage`.
    Init { stage: usize, done: u64, total: u64 },
    /// Imitation learning epoch finished.
    Imitation { stage: usize, epoch: u64, loss: f64 },
    /// An RL episode finished.
    Episode {
        stage: usize,
        stage_episode: u64,
        /// RL episodes of a stage.
        episodes: u64,
        /// RL episodes done in all stages, this one included (also over earlier sittings of
        /// a resumed run).
        done: u64,
        epsilon: f64,
        outcome: Outcome,
        recent_success: f64,
    },
    /// A validation finished.
    Validation {
        stage: usize,
        stage_episode: u64,
        metrics: Metrics,
    },
    /// A PPO run's validation before update `update` (or after the last).
    UpdateValidation { update: u64, metrics: Metrics },
    /// A PPO update finished.
    Update {
        /// Update index (0-based).
        update: u64,
        /// Updates of the run.
        updates: u64,
        /// Env steps done (all worlds).
        steps: u64,
        /// Episodes that ended in the update's rollout.
        episodes: u64,
        /// Their share that reached the goal (NaN when none ended).
        success_rate: f64,
        /// Their mean training return (NaN when none ended).
        mean_return: f64,
    },
    /// The final test is running.
    Testing,
}

/// Options of one `train` call.
pub struct TrainOptions<'a> {
    /// Continue the run in the folder from its last checkpoint.
    pub resume: bool,
    /// Called with every [`Progress`] event (it may set `stop`).
    pub progress: Option<&'a mut dyn FnMut(&Progress)>,
    /// Set from elsewhere (a Ctrl-C handler, the progress callback) to stop cleanly: the run
    /// writes a checkpoint at the end of the RL episode in progress and returns
    /// [`TrainEnd::Stopped`]; `resume` continues it with the same bytes as a run that never
    /// stopped. Before RL (memory, IL) it is seen at the stage's first RL episode.
    pub stop: Option<&'a std::sync::atomic::AtomicBool>,
}

/// How a `train` call ended.
#[derive(Debug)]
pub enum TrainEnd {
    /// Trained and tested; `test.json` holds the metrics.
    Finished { test: Metrics, wall_seconds: f64 },
    /// Stopped by `stop`, with a checkpoint after `episodes` RL episodes in all stages.
    Stopped { episodes: u64 },
}

/// The `test.json` of a run.
#[derive(Debug, Serialize, Deserialize)]
pub struct TestReport {
    #[serde(flatten)]
    pub metrics: Metrics,
    /// Wall time of the final test (s).
    pub wall_seconds: f64,
    /// Wall time of the whole run (s), summed over sittings (work redone after a kill is
    /// counted again, as it was spent again).
    #[serde(default)]
    pub run_wall_seconds: f64,
}

/// The value learner (SPEC §7): memory, IL, ε-greedy RL with a target network, over the
/// curriculum's stages; a `Learner` whose unit of work is one RL episode.
pub(crate) struct Trainer {
    cfg: RunConfig,
    /// `cfg.train`'s value fields.
    train: TrainConfig,
    dir: PathBuf,
    policy: LookaheadPolicy,
    /// Seed of the exploration draws (mixed with each episode's seed).
    explore_seed: u64,
    target: Box<dyn ValueNet>,
    opt: Sgd,
    memory: ReplayMemory,
    /// `V̂(J')` per memory slot under the current target network (see [`TargetCache`]).
    cache: TargetCache,
    /// The checkpoint folder this sitting resumed from, until its first SGD step (a
    /// non-finite loss there is the checkpoint's, not the learning rate's).
    resumed_from: Option<PathBuf>,
    state: CheckpointState,
    /// Whether `memory`/`opt` are live for `state.stage` (false: the stage must be initialised).
    stage_ready: bool,
    ws: Workspace,
    logs: Logs,
    /// The present stage's world (built when the stage is entered in this sitting).
    env: Option<CrowdEnv>,
    /// Whether the present stage ended at a validation that opened its success gate.
    gated: bool,
    /// Outcomes of the stage's last 100 episodes (for progress).
    recent: VecDeque<bool>,
}

/// `V̂(J')` of memory slots under the current target network.
///
/// The sampled TD target `y = r + γ̄·V̂(J')` only changes when the target network is copied
/// (every 50 episodes) or the slot is overwritten, yet 50 episodes draw 500,000 samples from at
/// most 100,000 slots. Evaluating each slot once per copy instead of once per draw removes
/// about four fifths of the target-network work. The values are bit-identical to evaluating
/// them in the sampled batch, because the network's forward pass computes each sample
/// independently of the others in its batch (tested). The cache is not checkpointed: after a
/// resume it is refilled with the same numbers.
#[derive(Default)]
struct TargetCache {
    values: Vec<f32>,
    fresh: Vec<bool>,
    /// Tests only: forget everything before each batch (every batch evaluated afresh).
    #[cfg(test)]
    per_batch: bool,
}

impl TargetCache {
    /// Tests only: a cache that keeps values for one batch, the reference the cache is
    /// checked against.
    #[cfg(test)]
    fn per_batch() -> TargetCache {
        TargetCache {
            per_batch: true,
            ..TargetCache::default()
        }
    }
    /// Called before each batch (does nothing outside tests).
    fn start_batch(&mut self) {
        #[cfg(test)]
        if self.per_batch {
            self.forget_all();
        }
    }
    fn get(&self, slot: usize) -> Option<f32> {
        (self.fresh.get(slot) == Some(&true)).then(|| self.values[slot])
    }
    fn set(&mut self, slot: usize, value: f32) {
        if slot >= self.fresh.len() {
            self.fresh.resize(slot + 1, false);
            self.values.resize(slot + 1, 0.0);
        }
        self.values[slot] = value;
        self.fresh[slot] = true;
    }
    fn forget(&mut self, slot: usize) {
        if let Some(f) = self.fresh.get_mut(slot) {
            *f = false;
        }
    }
    fn forget_all(&mut self) {
        self.fresh.fill(false);
    }
}

impl Trainer {
    /// The value learner of `cfg` in `folder`: restored from `pointer` (a resumed run's
    /// checkpoint), or fresh (its logs cleared and `config.toml` written).
    pub(crate) fn open(
        cfg: &RunConfig,
        folder: &mut RunFolder,
        pointer: Option<&Path>,
    ) -> Result<Trainer, LearnError> {
        let dir = folder.dir();
        let train = cfg.train.value().expect("a value run").clone();
        let model = cfg.model.build(mix(cfg.seed, 0x5eed));
        let target = model.clone_box();
        let encoder = cfg.encoder().map_err(|m| LearnError::run(dir, m))?;
        let humans = encoder.rows(cfg.stages()[0]);
        let row_dim = encoder.row_dim();
        let mut trainer = Trainer {
            policy: LookaheadPolicy::new(model, encoder, cfg.effective_policy())
                .named(cfg.model.kind()),
            explore_seed: mix(cfg.seed, 1),
            target,
            opt: Sgd::new(train.rl_learning_rate as f32, train.momentum as f32),
            memory: ReplayMemory::new(train.memory_capacity, humans, row_dim),
            cache: TargetCache::default(),
            resumed_from: None,
            state: CheckpointState {
                stage: 0,
                stage_episode: 0,
                global_episode: 0,
                train_case: 0,
                train_seconds: 0.0,
            },
            stage_ready: false,
            ws: Workspace::new(),
            logs: Logs::open(dir)?,
            env: None,
            gated: false,
            recent: VecDeque::new(),
            train,
            cfg: cfg.clone(),
            dir: dir.to_path_buf(),
        };
        match pointer {
            Some(p) => trainer.load_checkpoint(folder, p)?,
            None => {
                // A fresh start (or a resume before the first checkpoint): no rows survive.
                trainer.truncate_logs(None)?;
                folder.write_config(cfg)?;
            }
        }
        Ok(trainer)
    }

    /// Checks the logs against the checkpoint position and cuts them back to it (all rows
    /// for `None`), then opens them for appending ([`crate::logs::repair`]).
    fn truncate_logs(&mut self, at: Option<&CheckpointState>) -> Result<(), LearnError> {
        self.logs.flush(&self.dir)?;
        crate::logs::repair(&self.dir, at, &self.train)?;
        self.logs = Logs::repaired(&self.dir)?;
        Ok(())
    }

    fn save_checkpoint(&mut self, folder: &RunFolder) -> Result<(), LearnError> {
        self.logs.sync(&self.dir)?;
        let mut state = self.state.clone();
        state.train_seconds = folder.run_seconds();
        let name = format!(
            "ckpt-{}-{:06}",
            self.state.stage + 1,
            self.state.stage_episode
        );
        let d = folder.checkpoint_dir(&name)?;
        let net = self.policy.net();
        net.save(&d.join("model.safetensors"))?;
        self.target.save(&d.join("target.safetensors"))?;
        net.save_optimizer(&self.opt, &d.join("optimizer.safetensors"))?;
        self.memory.save(&d.join("memory.safetensors"))?;
        folder.commit_checkpoint(&name, &VALUE_FILES, state)
    }

    fn load_checkpoint(
        &mut self,
        folder: &mut RunFolder,
        pointer: &Path,
    ) -> Result<(), LearnError> {
        let (d, state): (PathBuf, CheckpointState) =
            folder.read_checkpoint(pointer, &VALUE_FILES, |s: &CheckpointState| s.train_seconds)?;
        if state.stage >= self.cfg.stages().len() {
            return Err(LearnError::run(
                pointer,
                "checkpoint stage beyond the configuration",
            ));
        }
        let model = self.cfg.model.load(&d.join("model.safetensors"))?;
        let target = self.cfg.model.load(&d.join("target.safetensors"))?;
        let mut opt = model.load_optimizer(&d.join("optimizer.safetensors"))?;
        // The configuration's rate, which a resume after a divergence may have lowered (the
        // same number otherwise).
        opt.lr = self.train.rl_learning_rate as f32;
        let memory = ReplayMemory::load(&d.join("memory.safetensors"))?;
        if memory.row_dim() != self.policy.encoder().row_dim() {
            return Err(LearnError::run(
                &d,
                "checkpoint memory rows differ from the network's; restart the run",
            ));
        }
        self.policy.set_net(model);
        self.target = target;
        self.cache.forget_all();
        self.opt = opt;
        self.memory = memory;
        self.state = state;
        self.stage_ready = true;
        self.resumed_from = Some(d);
        let state = self.state.clone();
        self.truncate_logs(Some(&state))
    }

    /// The world of a stage meant to have `humans` moving humans (a crowd drawn from
    /// `min_humans..=humans` keeps its range within the stage's count).
    fn stage_env(&self, humans: usize) -> EnvConfig {
        EnvConfig {
            humans,
            min_humans: self.cfg.env.min_humans.map(|m| m.min(humans)),
            ..self.cfg.env.clone()
        }
    }

    fn gamma_bar(&self) -> f64 {
        self.policy
            .gamma_bar(self.cfg.env.time_step, self.cfg.env.robot_v_pref)
    }

    /// The next unit of the schedule: a stage's memory and IL, one RL episode (after the
    /// validation due before it), or the end of a stage (its last validation).
    fn step(&mut self, report: &mut dyn FnMut(Progress)) -> Result<Advance, LearnError> {
        let stages = self.cfg.stages();
        let Some(&humans) = stages.get(self.state.stage) else {
            return Ok(Advance::Finished);
        };
        let stage = self.state.stage;
        let mut env = match self.env.take() {
            Some(env) => env,
            None => CrowdEnv::new(self.stage_env(humans)),
        };
        let r = if !self.stage_ready {
            self.init_stage(&mut env, report).map(|()| {
                self.stage_ready = true;
                Advance::Continue { checkpoint: true }
            })
        } else if self.state.stage_episode < self.train.episodes && !self.gated {
            self.rl_episode(&mut env, stage, humans, report)
        } else {
            self.end_stage(stage, humans, report)
                .map(|()| Advance::Continue { checkpoint: false })
        };
        if self.state.stage == stage {
            self.env = Some(env);
        }
        r
    }

    /// The validation due at this episode (which may end the stage at its gate), then one
    /// RL episode, its SGD steps and its log rows.
    fn rl_episode(
        &mut self,
        env: &mut CrowdEnv,
        stage: usize,
        humans: usize,
        report: &mut dyn FnMut(Progress),
    ) -> Result<Advance, LearnError> {
        let e = self.state.stage_episode;
        if e.is_multiple_of(self.train.val_every) {
            let m = self.validate(humans)?;
            self.gated = self.passes_gate(stage, e, &m);
            report(Progress::Validation {
                stage,
                stage_episode: e,
                metrics: m,
            });
            if self.gated {
                return Ok(Advance::Continue { checkpoint: false });
            }
        }
        let epsilon = self.epsilon(e);
        let t0 = Instant::now();
        let summary = self.train_episode(env, epsilon)?;
        let t1 = Instant::now();
        let loss = self.optimize(e)?;
        if let Some(l) = loss {
            self.check_loss(l, "RL", e)?;
        }
        let t2 = Instant::now();
        if (e + 1).is_multiple_of(self.train.target_update_every) {
            self.sync_target();
        }
        let outcome = summary.outcome;
        self.log_episode(stage, humans, epsilon, &summary, loss, t2 - t1, t1 - t0)?;
        self.recent.push_back(outcome == Outcome::ReachGoal);
        if self.recent.len() > 100 {
            self.recent.pop_front();
        }
        self.state.stage_episode += 1;
        self.state.global_episode += 1;
        let recent_success =
            self.recent.iter().filter(|&&s| s).count() as f64 / self.recent.len() as f64;
        report(Progress::Episode {
            stage,
            stage_episode: e,
            episodes: self.train.episodes,
            done: self.state.global_episode,
            epsilon,
            outcome,
            recent_success,
        });
        Ok(Advance::Continue {
            checkpoint: self
                .state
                .stage_episode
                .is_multiple_of(self.train.checkpoint_every),
        })
    }

    /// The rows of one RL episode in `train.csv` and `timing.csv`.
    #[allow(clippy::too_many_arguments)]
    fn log_episode(
        &mut self,
        stage: usize,
        humans: usize,
        epsilon: f64,
        summary: &EpisodeSummary,
        loss: Option<f64>,
        train_time: std::time::Duration,
        act_time: std::time::Duration,
    ) -> Result<(), LearnError> {
        let row = TrainRow {
            episode: self.state.global_episode,
            stage: stage as u32 + 1,
            stage_episode: self.state.stage_episode,
            humans,
            epsilon,
            outcome: summary.outcome,
            steps: summary.steps,
            time: summary.time,
            discounted_reward: summary.discounted_reward,
            loss,
        };
        let timing = TimingRow {
            episode: self.state.global_episode,
            act_seconds: act_time.as_secs_f64(),
            train_seconds: train_time.as_secs_f64(),
        };
        self.logs.episode(&row, &timing)
    }

    /// The stage's last validation (unless it ended at its gate's), and on to the next.
    fn end_stage(
        &mut self,
        stage: usize,
        humans: usize,
        report: &mut dyn FnMut(Progress),
    ) -> Result<(), LearnError> {
        if !self.gated {
            let m = self.validate(humans)?;
            report(Progress::Validation {
                stage,
                stage_episode: self.train.episodes,
                metrics: m,
            });
        }
        self.state.stage += 1;
        self.state.stage_episode = 0;
        self.stage_ready = false;
        self.gated = false;
        self.recent.clear();
        Ok(())
    }

    /// Whether a stage before the last ends at this validation (its success gate opened;
    /// not at the stage's first validation, before it trained).
    fn passes_gate(&self, stage: usize, e: u64, m: &Metrics) -> bool {
        let last = stage + 1 == self.cfg.stages().len();
        match self.train.stage_success_gate {
            Some(g) => !last && e > 0 && m.success_rate >= g,
            None => false,
        }
    }

    /// Stops a run whose loss is no longer a number, before it is logged or checkpointed:
    /// the last checkpoint (taken while every loss was finite) stays, for `--resume` with a
    /// smaller learning rate.
    fn check_loss(&self, loss: f64, phase: &str, at: u64) -> Result<(), LearnError> {
        if loss.is_finite() {
            return Ok(());
        }
        let t = &self.train;
        let (field, lr, unit) = if phase == "RL" {
            ("train.rl_learning_rate", t.rl_learning_rate, "episode")
        } else {
            ("train.il_learning_rate", t.il_learning_rate, "epoch")
        };
        Err(LearnError::run(
            &self.dir,
            format!(
                "training diverged: the {phase} loss is {loss} in stage {}, {unit} {at}; the \
                 likely cause is {field} = {lr}, too large. The last good checkpoint is kept: \
                 lower it and continue with --resume (--set {field}=…), or start again",
                self.state.stage + 1
            ),
        ))
    }

    /// The error of a non-finite loss at the first SGD step after resuming from checkpoint
    /// folder `d`: the loss of that step is computed before any update, so the learning rate
    /// cannot have caused it; the checkpoint's network or memory did.
    fn bad_checkpoint(&self, d: &Path, loss: f64, at: u64) -> LearnError {
        LearnError::run(
            d,
            format!(
                "the first RL loss after resuming from this checkpoint is {loss} (stage {}, \
                 episode {at}), before any step with the learning rate: the checkpoint's \
                 network or memory holds unusable values (saved as the run diverged, or \
                 changed since), and a smaller learning rate will not help. Restore the \
                 checkpoint from a backup, or delete {} and resume to start the run over, or \
                 train into a new --out folder",
                self.state.stage + 1,
                self.dir.join("checkpoint").display()
            ),
        )
    }

    /// ε for RL episode `e` of a stage: linear from start to end over the decay episodes.
    fn epsilon(&self, e: u64) -> f64 {
        epsilon_schedule(&self.train, e)
    }

    /// Fresh memory for the stage, filled by demonstrations or random episodes, then IL.
    fn init_stage(
        &mut self,
        env: &mut CrowdEnv,
        report: &mut dyn FnMut(Progress),
    ) -> Result<(), LearnError> {
        let stage = self.state.stage;
        let t = self.train.clone();
        // Rows for the stage's fullest crowd (padded to the run's world where it varies).
        let encoder = self.policy.encoder();
        let rows = encoder.rows(env.config().max_humans());
        self.memory = ReplayMemory::new(t.memory_capacity, rows, encoder.row_dim());
        self.sync_target();
        let mut demo = OrcaPolicy::new(t.demo_safety_space);
        let mut random = RandomPolicy::new(
            self.cfg.policy.action_space,
            mix(self.cfg.seed, 100 + stage as u64),
        );
        let init: Option<&mut dyn RobotPolicy> = match t.memory_init {
            MemoryInit::Demo => Some(&mut demo),
            MemoryInit::Random => Some(&mut random),
            MemoryInit::None => None,
        };
        if let Some(policy) = init {
            let imitation = t.il_epochs > 0;
            for k in 0..t.init_episodes {
                let case = self.state.train_case;
                let (trace, _) = rollout(env, policy, case)?;
                self.state.train_case += 1;
                self.store(&trace, imitation, case)?;
                if (k + 1) % 100 == 0 || k + 1 == t.init_episodes {
                    report(Progress::Init {
                        stage,
                        done: k + 1,
                        total: t.init_episodes,
                    });
                }
            }
        }
        if t.il_epochs > 0 && !self.memory.is_empty() {
            let mut il_opt = Sgd::new(t.il_learning_rate as f32, t.momentum as f32);
            for epoch in 0..t.il_epochs {
                let loss = self.imitation_epoch(&mut il_opt, epoch)?;
                self.check_loss(loss, "imitation", epoch)?;
                let row = IlRow {
                    stage: stage as u32 + 1,
                    epoch,
                    loss,
                };
                self.logs.imitation(&row)?;
                report(Progress::Imitation { stage, epoch, loss });
            }
            self.sync_target();
        }
        // RL starts with a fresh optimiser, as CrowdNav's `set_learning_rate` does.
        self.opt = Sgd::new(t.rl_learning_rate as f32, t.momentum as f32);
        Ok(())
    }

    /// One epoch over the whole memory in a shuffled order, on the stored MC returns.
    fn imitation_epoch(&mut self, opt: &mut Sgd, epoch: u64) -> Result<f64, LearnError> {
        let n = self.memory.len();
        let mut order: Vec<usize> = (0..n).collect();
        let mut rng = ChaCha8Rng::seed_from_u64(mix(
            self.cfg.seed,
            mix(200 + self.state.stage as u64, epoch),
        ));
        for i in (1..n).rev() {
            let j = rng.random_range(0..=i);
            order.swap(i, j);
        }
        let b = self.train.batch_size;
        let humans = self.memory.humans();
        let mut x = Vec::new();
        let mut y = Vec::new();
        let mut total = 0.0;
        let mut batches = 0;
        for chunk in order.chunks(b) {
            x.clear();
            y.clear();
            for &i in chunk {
                x.extend_from_slice(self.memory.state(i));
                y.push(self.memory.target(i));
            }
            total +=
                self.policy
                    .net_mut()
                    .train_step(&x, chunk.len(), humans, &y, opt, &mut self.ws)
                    as f64;
            batches += 1;
        }
        Ok(total / batches.max(1) as f64)
    }

    /// One ε-greedy training episode into memory; returns its summary.
    fn train_episode(
        &mut self,
        env: &mut CrowdEnv,
        epsilon: f64,
    ) -> Result<EpisodeSummary, LearnError> {
        let mut explorer = EpsilonGreedy::new(&mut self.policy, epsilon, self.explore_seed);
        let case = self.state.train_case;
        let (trace, summary) = rollout(env, &mut explorer, case)?;
        self.state.train_case += 1;
        self.store(&trace, false, case)?;
        Ok(summary)
    }

    /// Puts an episode into memory by SPEC §7's rules. `imitation`: store MC returns as
    /// targets (for IL); otherwise TD targets at push time in CrowdNav's `stored` mode.
    /// `case` (the training case played) seeds the 'future' strategy's draws.
    fn store(&mut self, trace: &Trace, imitation: bool, case: u64) -> Result<(), LearnError> {
        match trace.outcome() {
            Some(Outcome::ReachGoal) | Some(Outcome::Collision) => self.push(trace, imitation),
            Some(Outcome::Timeout) if self.train.her => {
                let t = &self.train;
                let skip = t
                    .her_skip_danger
                    .then_some(self.cfg.env.reward.discomfort_dist);
                let success = if self.cfg.env.reward.shaping {
                    self.cfg.env.reward.shaped_success_reward
                } else {
                    self.cfg.env.reward.success_reward
                };
                let relabelled: Vec<Trace> = match t.her_strategy {
                    HerStrategy::Final => trace.relabel(skip, success).into_iter().collect(),
                    HerStrategy::Future => {
                        let mut rng =
                            ChaCha8Rng::seed_from_u64(mix(mix(self.cfg.seed, 0x4e5), case));
                        (0..t.her_k)
                            .filter_map(|_| {
                                let j = rng.random_range(1..=trace.steps());
                                trace.relabel_at(j, skip, success)
                            })
                            .collect()
                    }
                };
                for r in &relabelled {
                    self.push(r, imitation)?;
                }
                Ok(())
            }
            _ => Ok(()),
        }
    }

    fn push(&mut self, trace: &Trace, imitation: bool) -> Result<(), LearnError> {
        let steps = trace.steps();
        let mut rows = Vec::new();
        let encoder = self.policy.encoder();
        let n = self.memory.humans();
        for t in 0..=steps {
            let humans = trace.humans_at(t);
            let encoded = encoder.encode(&trace.robots[t], trace.goal, humans, &mut rows);
            if encoded != n {
                return Err(self.rows_differ(humans.len(), encoded, n));
            }
        }
        let row_len = n * self.memory.row_dim();
        let gamma_bar = self.gamma_bar();
        let targets: Vec<f64> = if imitation {
            trace.mc_returns(gamma_bar)
        } else if self.train.td_target == TdTarget::Stored {
            let mut v = vec![0.0f32; steps];
            self.target
                .forward(&rows[row_len..], steps, n, &mut self.ws, &mut v);
            (0..steps)
                .map(|t| {
                    if t + 1 == steps {
                        trace.rewards[t]
                    } else {
                        trace.rewards[t] + gamma_bar * v[t] as f64
                    }
                })
                .collect()
        } else {
            trace.mc_returns(gamma_bar)
        };
        for t in 0..steps {
            self.cache.forget(self.memory.next_slot());
            self.memory.push(
                &rows[t * row_len..(t + 1) * row_len],
                &rows[(t + 1) * row_len..(t + 2) * row_len],
                trace.rewards[t] as f32,
                t + 1 == steps,
                targets[t] as f32,
            );
        }
        Ok(())
    }

    /// The error of a joint state whose rows do not fit the memory's (a world observing more
    /// humans than its `max_humans()`).
    fn rows_differ(&self, observed: usize, encoded: usize, rows: usize) -> LearnError {
        LearnError::run(
            &self.dir,
            format!(
                "a training state with {observed} observed humans has {encoded} rows, but \
                 this stage's replay memory holds {rows} per state (env.humans + \
                 env.static_humans, at least 1); the world observed more humans than it can \
                 hold: raise env.humans to its most"
            ),
        )
    }

    /// Copies the online network into the target network; every cached `V̂(J')` goes stale.
    fn sync_target(&mut self) {
        self.target.copy_from(self.policy.net());
        self.cache.forget_all();
    }

    /// `batches_per_episode` SGD steps; returns the mean loss (None with an empty memory).
    fn optimize(&mut self, e: u64) -> Result<Option<f64>, LearnError> {
        if self.memory.is_empty() {
            return Ok(None);
        }
        let t = &self.train;
        let (b, batches) = (t.batch_size, t.batches_per_episode);
        let sampled = t.td_target == TdTarget::Sampled;
        let gamma_bar = self.gamma_bar() as f32;
        let mut rng =
            ChaCha8Rng::seed_from_u64(mix(self.cfg.seed, mix(300 + self.state.stage as u64, e)));
        let n = self.memory.humans();
        let len = self.memory.len();
        let row_len = n * self.memory.row_dim();
        let mut x = Vec::with_capacity(b * row_len);
        let mut next = Vec::with_capacity(b * row_len);
        let mut y = vec![0.0f32; b];
        let mut v = Vec::with_capacity(b);
        let mut idx = vec![0usize; b];
        let mut stale = Vec::with_capacity(b);
        let mut total = 0.0;
        for _ in 0..batches {
            x.clear();
            for i in idx.iter_mut() {
                *i = rng.random_range(0..len);
                x.extend_from_slice(self.memory.state(*i));
            }
            self.cache.start_batch();
            if sampled {
                // V̂(J') only for the slots not evaluated since the last target copy.
                next.clear();
                stale.clear();
                for &i in &idx {
                    if !self.memory.done(i) && self.cache.get(i).is_none() && !stale.contains(&i) {
                        stale.push(i);
                        next.extend_from_slice(self.memory.next_state(i));
                    }
                }
                if !stale.is_empty() {
                    v.resize(stale.len(), 0.0);
                    self.target
                        .forward(&next, stale.len(), n, &mut self.ws, &mut v);
                    for (&i, &value) in stale.iter().zip(&v) {
                        self.cache.set(i, value);
                    }
                }
                for (k, &i) in idx.iter().enumerate() {
                    y[k] = match self.cache.get(i) {
                        Some(value) => self.memory.reward(i) + gamma_bar * value,
                        None => self.memory.reward(i),
                    };
                }
            } else {
                for (k, &i) in idx.iter().enumerate() {
                    y[k] = self.memory.target(i);
                }
            }
            let opt = &mut self.opt;
            let loss = self
                .policy
                .net_mut()
                .train_step(&x, b, n, &y, opt, &mut self.ws) as f64;
            if let Some(d) = self.resumed_from.take()
                && !loss.is_finite()
            {
                return Err(self.bad_checkpoint(&d, loss, e));
            }
            total += loss;
        }
        Ok(Some(total / batches.max(1) as f64))
    }

    fn validate(&mut self, humans: usize) -> Result<Metrics, LearnError> {
        let env = self.stage_env(humans);
        let m = evaluate(
            &mut self.policy,
            &env,
            Phase::Val,
            0..self.train.val_episodes,
        )?;
        let s = &self.state;
        let row = ValRow::new(s.global_episode, s.stage as u32 + 1, s.stage_episode, &m);
        self.logs.validation(&row)?;
        Ok(m)
    }
}

impl Learner for Trainer {
    fn can_stop(&self) -> bool {
        // Not before a stage's memory is filled (the stop is seen at its first RL episode),
        // nor between a gate's validation and the stage's end.
        self.stage_ready && !self.gated
    }
    fn done(&self) -> u64 {
        self.state.global_episode
    }
    fn advance(
        &mut self,
        _folder: &RunFolder,
        report: &mut dyn FnMut(Progress),
    ) -> Result<Advance, LearnError> {
        self.step(report)
    }
    fn save(&mut self, folder: &RunFolder) -> Result<(), LearnError> {
        self.save_checkpoint(folder)
    }
    fn save_model(&mut self, path: &Path) -> Result<(), LearnError> {
        self.logs.flush(&self.dir)?;
        Ok(self.policy.net().save(path)?)
    }
    fn test(&mut self) -> Result<Metrics, LearnError> {
        evaluate(
            &mut self.policy,
            &self.cfg.env,
            Phase::Test,
            0..self.train.test_episodes,
        )
    }
}

/// ε for RL episode `e` of a stage (SPEC §7): `start − (start − end)·e/decay` for
/// `e < decay`, then `end`.
pub fn epsilon_schedule(t: &crate::config::TrainConfig, e: u64) -> f64 {
    if e < t.epsilon_decay_episodes {
        t.epsilon_start
            - (t.epsilon_start - t.epsilon_end) / t.epsilon_decay_episodes as f64 * e as f64
    } else {
        t.epsilon_end
    }
}

/// Plays training case `case` with `policy`: its trace and its summary (SPEC's γ).
pub fn rollout(
    env: &mut CrowdEnv,
    policy: &mut dyn RobotPolicy,
    case: u64,
) -> Result<(Trace, EpisodeSummary), LearnError> {
    let mut trace = Trace::default();
    let mut summary = SummaryObserver::new(GAMMA);
    play_episode(
        env,
        policy,
        Phase::Train,
        case,
        &mut [&mut trace, &mut summary],
    )?;
    Ok((trace, summary.summary().clone()))
}

/// The SPEC §8 metrics of a greedy policy on `cases` of `phase`.
pub fn evaluate(
    policy: &mut LookaheadPolicy,
    env_cfg: &EnvConfig,
    phase: Phase,
    cases: std::ops::Range<u64>,
) -> Result<Metrics, LearnError> {
    Ok(herd_sim::evaluate(env_cfg, policy, phase, cases, &mut [])?)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small run whose memory wraps (capacity 300 < the 10 demonstrations' transitions, and
    /// HER keeps every RL episode) and whose target network is copied every 5 episodes, so
    /// that a cached target that outlived its slot or its target network changes the model.
    fn tiny() -> RunConfig {
        let sets: Vec<String> = [
            "train.episodes=10",
            "train.init_episodes=10",
            "train.batches_per_episode=8",
            "train.val_every=5",
            "train.val_episodes=3",
            "train.test_episodes=3",
            "train.checkpoint_every=5",
            "train.target_update_every=5",
            "train.memory_capacity=300",
            "train.memory_init=\"demo\"",
            "train.her=true",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        RunConfig::from_toml("", "tiny", &sets).unwrap()
    }

    fn model_after(reuse_targets: bool, tag: &str) -> Vec<u8> {
        let dir = std::env::temp_dir().join(format!("herd-cache-{}-{tag}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let cfg = tiny();
        let (mut folder, _) = RunFolder::open(&cfg, &dir, false).unwrap();
        let mut t = Trainer::open(&cfg, &mut folder, None).unwrap();
        if !reuse_targets {
            t.cache = TargetCache::per_batch();
        }
        crate::learner::drive(&mut t, &folder, None, None).unwrap();
        let bytes = std::fs::read(dir.join("model.safetensors")).unwrap();
        let _ = std::fs::remove_dir_all(&dir);
        bytes
    }

    #[test]
    fn cached_td_targets_train_the_same_model_as_targets_evaluated_per_batch() {
        assert_eq!(tiny().train.value().unwrap().td_target, TdTarget::Sampled);
        assert!(model_after(true, "reuse") == model_after(false, "fresh"));
    }
}
