//! The worlds a PPO learner acts in ([`herd_sim::Worlds`], autoreset in the same step) and
//! the MLP's observation features built from their joint layout ([`features`]).

use herd_sim::policy::mix;
use herd_sim::{
    Autoreset, Command, Commands, EnvConfig, ObsLayout, ObsOut, Outcome, Phase, SimError, Worlds,
};

use serde::{Deserialize, Serialize};

use super::config::PpoConfig;
use super::loss::Actions;

/// Robot features: goal − position (m), velocity (m/s), radius (m), v_pref (m/s), cos θ, sin θ.
pub const ROBOT_FEATURES: usize = 8;
/// Features of each human slot: position − robot's (m), velocity (m/s), radius (m), present (0/1).
pub const HUMAN_FEATURES: usize = 6;

/// The stream of world `i`'s training cases: world `i` is seeded `mix(seed, WORLD_STREAM + i)`.
const WORLD_STREAM: u64 = 0x5050_4f00;

/// Features of a world with `humans` human slots.
pub fn feature_dim(humans: usize) -> usize {
    ROBOT_FEATURES + humans * HUMAN_FEATURES
}

/// One world's features from its joint observation: the robot's (`robot`, the 9 joint
/// values `px, py, vx, vy, r, gx, gy, v_pref, θ`), then each human slot's (`humans`, 5 per
/// slot: `px, py, vx, vy, r`) translated to the robot's position, zeros for slots that
/// `mask` marks absent. World-frame axes (no rotation): the MLP is the paper's "state and
/// rows flattened" for holonomic robots; `cos θ`, `sin θ` let a unicycle see its heading.
pub fn features(robot: &[f64], humans: &[f64], mask: Option<&[bool]>, out: &mut [f32]) {
    let (px, py) = (robot[0], robot[1]);
    let th = robot[8];
    let r = [
        robot[5] - px,
        robot[6] - py,
        robot[2],
        robot[3],
        robot[4],
        robot[7],
        th.cos(),
        th.sin(),
    ];
    for (o, v) in out.iter_mut().zip(r) {
        *o = v as f32;
    }
    let slots = humans.len() / 5;
    for k in 0..slots {
        let o = &mut out[ROBOT_FEATURES + k * HUMAN_FEATURES..][..HUMAN_FEATURES];
        if mask.is_some_and(|m| !m[k]) {
            o.fill(0.0);
            continue;
        }
        let h = &humans[k * 5..k * 5 + 5];
        let v = [h[0] - px, h[1] - py, h[2], h[3], h[4], 1.0];
        for (o, v) in o.iter_mut().zip(v) {
            *o = v as f32;
        }
    }
}

/// One world's observation in the joint layout, as [`Worlds`] writes it.
#[derive(Clone, Copy, Debug)]
pub struct Joint<'a> {
    /// `px, py, vx, vy, r, gx, gy, v_pref, θ` (m, m/s, rad).
    pub robot: &'a [f64],
    /// `px, py, vx, vy, r` per human slot.
    pub humans: &'a [f64],
    /// Which slots hold a human the robot observes (None: every slot, CrowdNav's worlds).
    pub mask: Option<&'a [bool]>,
    /// The lidar's ranges (m), empty without a lidar.
    pub lidar: &'a [f64],
}

/// A network's observation of one world from its joint layout, written into `out`.
pub type FeatureFn = fn(&Joint<'_>, &mut [f32]);

/// `n` worlds and their observation buffers.
pub struct Envs {
    worlds: Worlds,
    bufs: Bufs,
    /// Features of every world, `[n, feature_dim]`.
    pub obs: Vec<f32>,
    dim: usize,
    features: FeatureFn,
    /// Each world's commands in its episode so far (one value per step for a discrete
    /// action, two for a continuous one): what a resumed run replays.
    history: Vec<Vec<f32>>,
}

/// What determines the worlds of a run between two updates (a checkpoint's
/// `worlds.json`), with the learner's per-world state.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct WorldsSnapshot {
    /// Training cases each world has begun (its case counter).
    pub resets: Vec<u64>,
    /// Each world's commands in its present episode.
    pub commands: Vec<Vec<f32>>,
    /// Each world's return so far in its episode.
    pub returns: Vec<f64>,
    /// Whether each world's next row begins an episode.
    pub fresh: Vec<bool>,
    /// The network's recurrent state, `[n, state_dim]`.
    pub state: Vec<f32>,
}

/// What one step of every world gave.
#[derive(Clone, Debug, PartialEq)]
pub struct Stepped {
    /// The training reward per world (shaped when `reward.shaping` is on).
    pub rewards: Vec<f32>,
    /// Whether the world's episode ended at this step (by any event, a timeout included).
    pub ends: Vec<bool>,
    /// How an episode that ended at this step ended.
    pub outcomes: Vec<Option<Outcome>>,
}

impl Envs {
    /// `n` worlds of `cfg` commanded by `command`, ending episodes reset at once.
    /// The MLP's features ([`features`]).
    pub fn new(cfg: &EnvConfig, n: usize, command: Command) -> Result<Envs, SimError> {
        Envs::with_autoreset(cfg, n, command, Autoreset::SameStep, &PpoConfig::default())
    }

    /// The `n_envs` training worlds of `ppo` in `cfg`, observed as its network reads them.
    pub fn for_net(cfg: &EnvConfig, ppo: &PpoConfig) -> Result<Envs, SimError> {
        let command = ppo.command();
        Envs::with_autoreset(cfg, ppo.n_envs, command, Autoreset::SameStep, ppo)
    }

    fn with_autoreset(
        cfg: &EnvConfig,
        n: usize,
        command: Command,
        auto: Autoreset,
        ppo: &PpoConfig,
    ) -> Result<Envs, SimError> {
        let worlds = Worlds::new(cfg, n, ObsLayout::Joint, command, auto)?;
        let h = cfg.max_humans();
        let (dim, features) = ppo.net.features(h);
        let masked = worlds.masked();
        Ok(Envs {
            worlds,
            bufs: Bufs {
                robot: vec![0.0; n * 9],
                humans: vec![0.0; n * h * 5],
                mask: if masked {
                    vec![false; n * h]
                } else {
                    Vec::new()
                },
                lidar: vec![0.0; n * cfg.sensor.lidar.map_or(0, |l| l.rays as usize)],
            },
            obs: vec![0.0; n * dim],
            dim,
            features,
            history: vec![Vec::new(); n],
        })
    }

    /// Worlds for evaluation: world `i` plays `cases[i]` of `phase` once.
    pub fn for_cases(
        cfg: &EnvConfig,
        ppo: &PpoConfig,
        phase: Phase,
        cases: &[u64],
    ) -> Result<Envs, SimError> {
        let auto = Autoreset::NextStep;
        let mut e = Envs::with_autoreset(cfg, cases.len(), ppo.command(), auto, ppo)?;
        for (i, &c) in cases.iter().enumerate() {
            e.worlds.reset(i, Some((phase, c)))?;
        }
        e.refresh();
        Ok(e)
    }

    /// Seeds world `i` with `mix(seed, WORLD_STREAM + i)` and resets every world to its
    /// first training case.
    pub fn reset_all(&mut self, seed: u64) -> Result<(), SimError> {
        for i in 0..self.worlds.len() {
            self.worlds.seed(i, mix(seed, WORLD_STREAM + i as u64));
            self.worlds.reset(i, None)?;
        }
        self.refresh();
        Ok(())
    }

    /// Worlds.
    pub fn len(&self) -> usize {
        self.worlds.len()
    }
    /// Whether there are no worlds (never: `Worlds` refuses 0).
    pub fn is_empty(&self) -> bool {
        self.worlds.is_empty()
    }
    /// Features per world.
    pub fn dim(&self) -> usize {
        self.dim
    }
    /// The worlds.
    pub fn worlds(&self) -> &Worlds {
        &self.worlds
    }

    /// Observes every world and rebuilds the features.
    fn refresh(&mut self) {
        for i in 0..self.worlds.len() {
            self.worlds.observe(i, &mut self.bufs.as_out());
        }
        self.rebuild();
    }

    fn rebuild(&mut self) {
        let n = self.worlds.len();
        let b = &self.bufs;
        let h = b.humans.len() / (5 * n);
        let rays = b.lidar.len() / n;
        for i in 0..n {
            let joint = Joint {
                robot: &b.robot[i * 9..(i + 1) * 9],
                humans: &b.humans[i * h * 5..(i + 1) * h * 5],
                mask: (!b.mask.is_empty()).then(|| &b.mask[i * h..(i + 1) * h]),
                lidar: &b.lidar[i * rays..(i + 1) * rays],
            };
            (self.features)(&joint, &mut self.obs[i * self.dim..(i + 1) * self.dim]);
        }
    }

    /// Steps every world with `actions` (every command checked before any world moves).
    pub fn step(&mut self, actions: &Actions) -> Result<Stepped, SimError> {
        let s = self.step_actions(actions)?;
        for (i, h) in self.history.iter_mut().enumerate() {
            if s.ends[i] {
                h.clear();
            } else {
                match actions {
                    Actions::Discrete(a) => h.push(a[i] as f32),
                    Actions::Continuous(a) => h.extend_from_slice(&a[2 * i..2 * i + 2]),
                }
            }
        }
        Ok(s)
    }

    /// The worlds' snapshot with the learner's per-world state.
    pub(crate) fn snapshot(&self, core: &super::train::Core) -> WorldsSnapshot {
        WorldsSnapshot {
            resets: (0..self.len()).map(|i| self.worlds.resets(i)).collect(),
            commands: self.history.clone(),
            returns: core.returns.clone(),
            fresh: core.fresh.clone(),
            state: core.state.clone(),
        }
    }

    /// Puts the worlds (seeded as [`Envs::reset_all`] seeds them) where `snap` found them:
    /// each world reset to the case it was playing and its commands replayed. `Err` says
    /// why the snapshot does not fit.
    pub(crate) fn restore(&mut self, seed: u64, snap: &WorldsSnapshot) -> Result<(), String> {
        let n = self.len();
        let lens = [snap.resets.len(), snap.commands.len(), snap.returns.len()];
        if lens.iter().any(|&l| l != n) || snap.fresh.len() != n {
            return Err(format!(
                "holds {} worlds, the run has {n}; restart the run",
                snap.resets.len()
            ));
        }
        for i in 0..n {
            self.worlds.seed(i, mix(seed, WORLD_STREAM + i as u64));
            self.worlds.set_resets(i, snap.resets[i].saturating_sub(1));
            self.worlds.reset(i, None).map_err(|e| e.to_string())?;
            self.replay(i, &snap.commands[i])
                .map_err(|e| e.to_string())?;
        }
        self.history = snap.commands.clone();
        self.refresh();
        Ok(())
    }

    fn replay(&mut self, i: usize, commands: &[f32]) -> Result<(), SimError> {
        let continuous = self.worlds.command() == Command::Continuous;
        let per = if continuous { 2 } else { 1 };
        for c in commands.chunks(per) {
            let idx = [c[0] as i64];
            let cmd = if continuous {
                Commands::Continuous(c)
            } else {
                Commands::Discrete(&idx)
            };
            self.worlds.step_world(i, cmd, 0, &mut self.bufs.as_out())?;
            if self.worlds.ended_summary(i).is_some() {
                return Err(SimError::invalid(
                    &format!("world {i}"),
                    "an episode that ended while it was replayed",
                    "the same world as the one checkpointed (restart the run)",
                ));
            }
        }
        Ok(())
    }

    fn step_actions(&mut self, actions: &Actions) -> Result<Stepped, SimError> {
        match actions {
            Actions::Discrete(a) => {
                let idx: Vec<i64> = a.iter().map(|&k| k as i64).collect();
                self.step_cmds(Commands::Discrete(&idx))
            }
            Actions::Continuous(a) => self.step_cmds(Commands::Continuous(a)),
        }
    }

    fn step_cmds(&mut self, cmds: Commands<'_>) -> Result<Stepped, SimError> {
        self.worlds.step(cmds, &mut self.bufs.as_out(), None)?;
        self.rebuild();
        let o = self.worlds.out();
        let rewards = o.reward.iter().map(|&r| r as f32).collect();
        let ends: Vec<bool> = o
            .terminated
            .iter()
            .zip(&o.truncated)
            .map(|(&a, &b)| a || b)
            .collect();
        let outcomes = (0..self.worlds.len())
            .map(|i| self.worlds.ended_summary(i).map(|s| s.outcome))
            .collect();
        Ok(Stepped {
            rewards,
            ends,
            outcomes,
        })
    }
}

/// The observation buffers, the worlds write into.
struct Bufs {
    robot: Vec<f64>,
    humans: Vec<f64>,
    mask: Vec<bool>,
    lidar: Vec<f64>,
}

impl Bufs {
    fn as_out(&mut self) -> ObsOut<'_> {
        if self.mask.is_empty() && self.lidar.is_empty() {
            ObsOut::Joint {
                robot: &mut self.robot,
                humans: &mut self.humans,
            }
        } else {
            ObsOut::JointSensed {
                robot: &mut self.robot,
                humans: &mut self.humans,
                mask: &mut self.mask,
                lidar: &mut self.lidar,
            }
        }
    }
}
