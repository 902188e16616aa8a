//! `Policy`: a trained run's robot (`herd_learn::TrainedPolicy`: a value run's
//! `LookaheadPolicy` or a PPO run's `PpoRobot`) for Python, acting on every world of a
//! `Worlds` in one call with the GIL released, exactly as `herd test` acts.
//!
//! A PPO policy keeps one recurrent state per world index of the `Worlds` it acts on,
//! started afresh whenever that world's episode is at its first step (time 0): what
//! `RobotPolicy::begin_episode` does in `herd test`.

use herd_learn::ppo::Actions;
use herd_learn::{
    ConstantVelocity, Lookahead, LookaheadPolicy, LookaheadReward, RunConfig, TrainedPolicy,
    TrueStep, load_policy,
};
use herd_sim::{
    Autoreset, Command, Commands, FullState, Kinematics, ObsLayout, ObsOut, ObservableState,
    Observation, RobotPolicy, Worlds,
};
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2};
use std::sync::{Mutex, MutexGuard};

use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};

use crate::worlds::PyWorlds;
use crate::{guard, try_lock, value_error};

/// A trained robot: a value run's network, encoder, action set and lookahead, or a PPO
/// run's policy network and head.
#[pyclass(module = "herd._herd", name = "Policy", frozen)]
pub struct PyPolicy {
    run: RunConfig,
    /// Behind a mutex taken with [`crate::try_lock`] because a Python object may be shared
    /// between threads (the network is `Send`, not `Sync`) and decisions release the GIL: a
    /// second thread gets [`NOT_THREAD_SAFE`] rather than waiting with the GIL held.
    policy: Mutex<Held>,
    /// The run folder it reports as `run_dir`.
    dir: String,
    /// The policy's fixed facts, kept outside the mutex so that reading them never fails:
    /// its network kind, its action set's name (None: a PPO policy's continuous commands),
    /// its lookahead's name (None for PPO) and its network's parameter count.
    kind: &'static str,
    action_space: Option<&'static str>,
    lookahead: Option<&'static str>,
    num_params: usize,
    /// A PPO run's `model.safetensors` as loaded (what `model_bytes` returns).
    ppo_model: Option<Vec<u8>>,
}

/// The policy and, for a PPO policy, the recurrent state of each world it acts on.
struct Held {
    policy: TrainedPolicy,
    states: Vec<Vec<f32>>,
}

/// What a second thread calling a busy policy is told.
const NOT_THREAD_SAFE: &str = "herd.Policy is not thread-safe: it is deciding in another \
    thread (its decisions release the GIL). Use one policy per thread \
    (pickle.loads(pickle.dumps(policy)) makes a copy), or decide for every world of one \
    herd.CrowdNavVectorEnv in one call";

/// The indices chosen, and (when annotating) the action values and attention weights.
type Decisions<'py> = (
    Bound<'py, PyArray1<i64>>,
    Option<Bound<'py, PyArray2<f32>>>,
    Option<Bound<'py, PyArray2<f32>>>,
);

#[pymethods]
impl PyPolicy {
    /// The final policy of a finished run folder of `herd train` (any network kind, either
    /// learner); `origin` is the run folder to report as `run_dir` when `run_dir` is a copy
    /// of it (an unpickled policy is loaded from a temporary copy).
    #[staticmethod]
    #[pyo3(signature = (run_dir, origin=None))]
    fn load(run_dir: &str, origin: Option<&str>) -> PyResult<Self> {
        guard(|| {
            let dir = std::path::Path::new(run_dir);
            let (run, mut policy) = load_policy(dir).map_err(value_error)?;
            let (kind, action_space, lookahead, num_params, ppo_model) = match &mut policy {
                TrainedPolicy::Value(p) => (
                    run.model.kind(),
                    Some(p.config().action_space.as_str()),
                    Some(match p.config().lookahead {
                        Lookahead::Cvm => "cvm",
                        Lookahead::QueryEnv => "query_env",
                    }),
                    p.net().num_params(),
                    None,
                ),
                TrainedPolicy::Ppo { robot, cfg } => {
                    let path = dir.join("model.safetensors");
                    let bytes = std::fs::read(&path)
                        .map_err(|e| value_error(format!("{}: {e}", path.display())))?;
                    let params = robot.policy().params_and_grads();
                    let n = params.iter().map(|p| p.value.len()).sum();
                    (
                        cfg.net.kind(),
                        cfg.action_space.map(|a| a.as_str()),
                        None,
                        n,
                        Some(bytes),
                    )
                }
            };
            Ok(PyPolicy {
                kind,
                action_space,
                lookahead,
                num_params,
                ppo_model,
                run,
                policy: Mutex::new(Held {
                    policy,
                    states: Vec::new(),
                }),
                dir: origin.unwrap_or(run_dir).to_string(),
            })
        })
    }

    /// `"value"` or `"ppo"`: the run's learner.
    #[getter]
    fn algorithm(&self) -> &'static str {
        self.run.train.algorithm()
    }
    #[getter]
    fn kind(&self) -> &'static str {
        self.kind
    }
    #[getter]
    fn action_space(&self) -> Option<&'static str> {
        self.action_space
    }
    #[getter]
    fn lookahead(&self) -> Option<&'static str> {
        self.lookahead
    }
    #[getter]
    fn num_params(&self) -> usize {
        self.num_params
    }
    /// The network's checkpoint (`model.safetensors`) as bytes: with `config_toml`, all
    /// that `load` needs to rebuild this policy (how it pickles).
    fn model_bytes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        if let Some(b) = &self.ppo_model {
            return Ok(PyBytes::new(py, b));
        }
        let held = self.lock()?;
        let bytes = value_of(&held.policy)?.net().to_bytes();
        Ok(PyBytes::new(py, &bytes))
    }
    #[getter]
    fn run_dir(&self) -> &str {
        &self.dir
    }
    /// The run's resolved configuration (its `config.toml`).
    #[getter]
    fn config_toml(&self) -> String {
        self.run.to_toml()
    }
    /// The `[env]` the run was trained for, as JSON (for making a matching env).
    #[getter]
    fn env_json(&self) -> String {
        serde_json::to_string(&self.run.env).expect("serialisable")
    }

    /// The network's tensors by name, in PyTorch layout (a PPO policy's by their names in
    /// `model.safetensors`: `000.weight`, …, the head's log-std last).
    fn weights<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        let mut held = self.lock()?;
        if let Some((robot, _)) = held.policy.as_ppo_mut() {
            for (k, p) in robot.policy().params_and_grads().into_iter().enumerate() {
                let a = PyArray1::from_slice(py, p.value).reshape(p.shape.clone())?;
                d.set_item(format!("{k:03}.{}", p.name), a)?;
            }
            return Ok(d);
        }
        let net = value_of(&held.policy)?.net();
        for name in net.tensor_names() {
            if let Some((shape, data)) = net.tensor(&name) {
                let a = PyArray1::from_vec(py, data).reshape(shape)?;
                d.set_item(name, a)?;
            }
        }
        Ok(d)
    }

    /// The greedy action index for every world of `worlds` (one decision per world, as
    /// `herd test` decides), with the lookahead values `(n, actions)` and attention weights
    /// `(n, humans)` when `annotate` (NaN where a world had none: at the goal, or a network
    /// without attention; None for a PPO policy, which has neither).
    #[pyo3(signature = (worlds, annotate=false))]
    fn act_worlds<'py>(
        &self,
        py: Python<'py>,
        worlds: PyRef<'py, PyWorlds>,
        annotate: bool,
    ) -> PyResult<Decisions<'py>> {
        guard(|| {
            let mut locked = self.lock()?;
            let mut worlds = worlds.lock()?;
            if locked.policy.algorithm() == "ppo" {
                let idx = match ppo_decide(&mut locked, &mut worlds, py)? {
                    PpoDecisions::Indices(idx) => idx,
                    PpoDecisions::Commands(_) => {
                        return Err(value_error(
                            "this PPO policy commands continuous actions: use act_commands",
                        ));
                    }
                };
                return Ok((PyArray1::from_vec(py, idx), None, None));
            }
            let policy = value_of_mut(&mut locked.policy)?;
            let space = policy.config().action_space;
            if worlds.command() != Command::Discrete(space) {
                return Err(value_error(format!(
                    "the policy picks from the \"{}\" action set; make the env with \
                     action_space=\"{}\" (and discrete actions)",
                    space.as_str(),
                    space.as_str()
                )));
            }
            let n = worlds.len();
            let (n_actions, humans) = (worlds.n_actions(), worlds.config().max_humans());
            let mut idx = vec![0i64; n];
            let mut values = vec![f32::NAN; if annotate { n * n_actions } else { 0 }];
            let mut attention = vec![f32::NAN; if annotate { n * humans } else { 0 }];
            policy.annotate = annotate;
            let inner = &mut *worlds;
            py.detach(|| {
                let mut obs = Observation::empty(0.25, Kinematics::Holonomic);
                for i in 0..n {
                    idx[i] = decide(policy, inner, &mut obs, i) as i64;
                    if let Some(a) = annotate.then(|| policy.annotation()).flatten() {
                        values[i * n_actions..(i + 1) * n_actions]
                            .copy_from_slice(&a.action_values);
                        let k = a.attention.len().min(humans);
                        attention[i * humans..i * humans + k].copy_from_slice(&a.attention[..k]);
                    }
                }
            });
            let idx = PyArray1::from_vec(py, idx);
            if !annotate {
                return Ok((idx, None, None));
            }
            let values = PyArray1::from_vec(py, values).reshape([n, n_actions])?;
            let attention = PyArray1::from_vec(py, attention).reshape([n, humans])?;
            Ok((idx, Some(values), Some(attention)))
        })
    }

    /// A continuous PPO policy's command `(n, 2)` (the Gaussian's mean; the env clips it to
    /// `[−1, 1]²`) for every world of `worlds` (made with `continuous=True`).
    fn act_commands<'py>(
        &self,
        py: Python<'py>,
        worlds: PyRef<'py, PyWorlds>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        guard(|| {
            let mut locked = self.lock()?;
            let mut worlds = worlds.lock()?;
            if locked.policy.algorithm() != "ppo" {
                return Err(value_error(
                    "act_commands is a continuous PPO policy's; this policy picks action \
                     indices: use act_worlds",
                ));
            }
            let n = worlds.len();
            match ppo_decide(&mut locked, &mut worlds, py)? {
                PpoDecisions::Commands(c) => Ok(PyArray1::from_vec(py, c).reshape([n, 2])?),
                PpoDecisions::Indices(_) => Err(value_error(
                    "this PPO policy picks action indices: use act_worlds",
                )),
            }
        })
    }

    /// The greedy action index for a world-frame joint state: `robot` = `[px, py, vx, vy,
    /// radius, gx, gy, v_pref, θ]`, `humans` = `(N, 5)` rows of `[px, py, vx, vy, radius]`
    /// (the env's dict observation), predicting humans at constant velocity. Value
    /// policies only (a PPO policy acts on the env).
    #[pyo3(signature = (robot, humans, time_step=0.25, kinematics=None))]
    fn act_joint(
        &self,
        robot: PyReadonlyArray1<'_, f64>,
        humans: PyReadonlyArray2<'_, f64>,
        time_step: f64,
        kinematics: Option<&str>,
    ) -> PyResult<i64> {
        guard(|| {
            let mut held = self.lock()?;
            let policy = value_of_mut(&mut held.policy)?;
            if policy.config().lookahead == Lookahead::QueryEnv {
                return Err(value_error(format!(
                    "this {} policy looks ahead with the true simulator (lookahead = \
                     \"query_env\"): pass the env itself to act(), not an observation",
                    self.run.model.kind()
                )));
            }
            let obs = joint_observation(&robot, &humans, time_step, kinematics, &self.run)?;
            let reward = policy.config().lookahead_rewards(&self.run.env.reward);
            policy.annotate = false;
            let k = policy
                .choose_on(&obs, &mut ConstantVelocity { reward })
                .map_err(value_error)?;
            Ok(k as i64)
        })
    }
}

/// What a PPO policy decided for every world.
enum PpoDecisions {
    Indices(Vec<i64>),
    /// `(n, 2)` commands, row-major.
    Commands(Vec<f32>),
}

/// A PPO policy's decision for every world of `worlds`, each with its own recurrent state
/// (started afresh at a world's first step), as `PpoRobot::act` decides in `herd test`.
fn ppo_decide(held: &mut Held, worlds: &mut Worlds, py: Python<'_>) -> PyResult<PpoDecisions> {
    held.policy
        .check_world(worlds.config())
        .map_err(value_error)?;
    let Held { policy, states } = held;
    let (robot, cfg) = policy.as_ppo_mut().expect("a PPO policy");
    if worlds.command() != cfg.command() {
        return Err(value_error(match cfg.action_space {
            Some(space) => format!(
                "the policy picks from the \"{0}\" action set; make the env with \
                 action_space=\"{0}\" (and discrete actions)",
                space.as_str()
            ),
            None => "the policy commands continuous actions; make the env with \
                     continuous=True"
                .to_string(),
        }));
    }
    let n = worlds.len();
    states.resize_with(n, Vec::new);
    let sd = robot.state_dim();
    let discrete = cfg.action_space.is_some();
    let mut idx = vec![0i64; if discrete { n } else { 0 }];
    let mut cmds = vec![0f32; if discrete { 0 } else { 2 * n }];
    py.detach(|| {
        for (i, state) in states.iter_mut().enumerate() {
            state.resize(sd, 0.0);
            let env = worlds.env_mut(i);
            let start = env.global_time() == 0.0;
            match robot.decide(env, state, start) {
                Actions::Discrete(k) => idx[i] = k[0] as i64,
                Actions::Continuous(a) => cmds[2 * i..2 * i + 2].copy_from_slice(&a[..2]),
            }
        }
    });
    Ok(match discrete {
        true => PpoDecisions::Indices(idx),
        false => PpoDecisions::Commands(cmds),
    })
}

/// The value policy, or an error saying that a PPO policy cannot do this.
fn value_of(p: &TrainedPolicy) -> PyResult<&LookaheadPolicy> {
    p.as_value().ok_or_else(|| {
        value_error("a PPO policy has no value network or lookahead: this is a value policy's")
    })
}

/// [`value_of`], mutable.
fn value_of_mut(p: &mut TrainedPolicy) -> PyResult<&mut LookaheadPolicy> {
    p.as_value_mut().ok_or_else(|| {
        value_error("a PPO policy has no value network or lookahead: this is a value policy's")
    })
}

/// The policy's choice for world `i` of `worlds`, as `RobotPolicy::act` makes it in `herd test`.
fn decide(
    policy: &mut LookaheadPolicy,
    worlds: &mut Worlds,
    obs: &mut Observation,
    i: usize,
) -> usize {
    let env = worlds.env_mut(i);
    env.observe_into(obs);
    match policy.config().lookahead {
        Lookahead::Cvm => {
            let reward = policy.config().lookahead_rewards(&env.config().reward);
            policy.choose(obs, &mut ConstantVelocity { reward })
        }
        Lookahead::QueryEnv => {
            let sparse = policy.config().lookahead_reward == LookaheadReward::Sparse;
            policy.choose(obs, &mut TrueStep { env, sparse })
        }
    }
}

/// Rust-only decisions-and-steps per second of `policy` on `num_envs` worlds of its run's
/// `[env]` for `steps` batch steps (the bench's reference for `Policy.act`).
#[pyfunction]
pub fn rust_policy_rate(
    py: Python<'_>,
    policy: &PyPolicy,
    num_envs: usize,
    steps: usize,
) -> PyResult<f64> {
    guard(|| {
        let mut held = policy.lock()?;
        let p = value_of_mut(&mut held.policy)?;
        let space = p.config().action_space;
        let mut w = Worlds::new(
            &policy.run.env,
            num_envs,
            ObsLayout::Rows,
            Command::Discrete(space),
            Autoreset::NextStep,
        )
        .map_err(value_error)?;
        p.annotate = false;
        py.detach(|| {
            let mut rows = vec![0f32; num_envs * w.config().max_humans() * herd_sim::observe::ROW];
            let mut idx = vec![0i64; num_envs];
            let mut obs = Observation::empty(0.25, Kinematics::Holonomic);
            for i in 0..num_envs {
                w.seed(i, i as u64);
                w.reset(i, None)?;
            }
            let t = std::time::Instant::now();
            for _ in 0..steps {
                for (i, a) in idx.iter_mut().enumerate() {
                    *a = decide(p, &mut w, &mut obs, i) as i64;
                }
                w.step(Commands::Discrete(&idx), &mut ObsOut::Rows(&mut rows), None)?;
            }
            Ok::<f64, herd_sim::SimError>((steps * num_envs) as f64 / t.elapsed().as_secs_f64())
        })
        .map_err(value_error)
    })
}

impl PyPolicy {
    /// The policy, or [`NOT_THREAD_SAFE`] while another thread is deciding with it.
    fn lock(&self) -> PyResult<MutexGuard<'_, Held>> {
        try_lock(&self.policy, NOT_THREAD_SAFE)
    }
}

fn joint_observation(
    robot: &PyReadonlyArray1<'_, f64>,
    humans: &PyReadonlyArray2<'_, f64>,
    time_step: f64,
    kinematics: Option<&str>,
    run: &RunConfig,
) -> PyResult<Observation> {
    let r = robot.as_slice().map_err(value_error)?;
    let h = humans.as_array();
    if r.len() != 9 || h.ncols() != 5 {
        return Err(value_error(format!(
            "robot must have 9 values (px, py, vx, vy, radius, gx, gy, v_pref, theta), got {}; \
             humans must be (N, 5) (px, py, vx, vy, radius), got {:?}",
            r.len(),
            h.shape()
        )));
    }
    let kinematics = match kinematics {
        None => run.env.kinematics,
        Some("holonomic") => Kinematics::Holonomic,
        Some("unicycle") => Kinematics::Unicycle,
        Some("dsrnn_unicycle") => Kinematics::DsrnnUnicycle,
        Some("crowdnav_pp_unicycle") => Kinematics::CrowdnavPpUnicycle,
        Some("turtlebot") => Kinematics::Turtlebot,
        Some(k) => {
            return Err(value_error(format!(
                "kinematics = {k:?}: unknown (allowed: \"holonomic\", \"unicycle\", \
                 \"dsrnn_unicycle\", \"crowdnav_pp_unicycle\", \"turtlebot\")"
            )));
        }
    };
    let robot = FullState {
        px: r[0],
        py: r[1],
        vx: r[2],
        vy: r[3],
        radius: r[4],
        gx: r[5],
        gy: r[6],
        v_pref: r[7],
        theta: r[8],
        omega: 0.0,
    };
    let humans = h
        .rows()
        .into_iter()
        .map(|x| ObservableState {
            px: x[0],
            py: x[1],
            vx: x[2],
            vy: x[3],
            radius: x[4],
        })
        .collect();
    Ok(Observation {
        robot,
        humans,
        time_step,
        kinematics,
        obstacles: Default::default(),
    })
}
