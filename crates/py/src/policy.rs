//! `Policy`: a trained run's robot (`herd_learn::LookaheadPolicy`) for Python, acting on
//! every world of a `Worlds` in one call with the GIL released, exactly as `herd test` acts.

use herd_learn::{
    ConstantVelocity, Lookahead, LookaheadPolicy, LookaheadReward, RunConfig, TrueStep, load_policy,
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

/// A trained robot: its value network, encoder, action set and lookahead.
#[pyclass(module = "herd._herd", name = "Policy", frozen)]
pub struct PyPolicy {
    run: RunConfig,
    /// Behind a mutex taken with [`crate::try_lock`] because a Python object may be shared
    /// between threads (the network is `Send`, not `Sync`) and decisions release the GIL: a
    /// second thread gets [`NOT_THREAD_SAFE`] rather than waiting with the GIL held.
    policy: Mutex<LookaheadPolicy>,
    /// The run folder it reports as `run_dir`.
    dir: String,
    /// The policy's fixed facts, kept outside the mutex so that reading them never fails:
    /// its action set's name, its lookahead's name and its network's parameter count.
    action_space: &'static str,
    lookahead: &'static str,
    num_params: usize,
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
    /// The final policy of a finished run folder of `herd train` (any network kind);
    /// `origin` is the run folder to report as `run_dir` when `run_dir` is a copy of it (an
    /// unpickled policy is loaded from a temporary copy).
    #[staticmethod]
    #[pyo3(signature = (run_dir, origin=None))]
    fn load(run_dir: &str, origin: Option<&str>) -> PyResult<Self> {
        guard(|| {
            let (run, policy) = load_policy(std::path::Path::new(run_dir)).map_err(value_error)?;
            let lookahead = match policy.config().lookahead {
                Lookahead::Cvm => "cvm",
                Lookahead::QueryEnv => "query_env",
            };
            Ok(PyPolicy {
                action_space: policy.config().action_space.as_str(),
                lookahead,
                num_params: policy.net().num_params(),
                run,
                policy: Mutex::new(policy),
                dir: origin.unwrap_or(run_dir).to_string(),
            })
        })
    }

    #[getter]
    fn kind(&self) -> &'static str {
        self.run.model.kind()
    }
    #[getter]
    fn action_space(&self) -> &'static str {
        self.action_space
    }
    #[getter]
    fn lookahead(&self) -> &'static str {
        self.lookahead
    }
    #[getter]
    fn num_params(&self) -> usize {
        self.num_params
    }
    /// The network's checkpoint (`model.safetensors`) as bytes: with `config_toml`, all
    /// that `load` needs to rebuild this policy (how it pickles).
    fn model_bytes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        let bytes = self.lock()?.net().to_bytes();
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

    /// The network's tensors by name, in PyTorch layout.
    fn weights<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        let policy = self.lock()?;
        let net = policy.net();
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
    /// without attention).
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
            let space = locked.config().action_space;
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
            let policy = &mut *locked;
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

    /// The greedy action index for a world-frame joint state: `robot` = `[px, py, vx, vy,
    /// radius, gx, gy, v_pref, θ]`, `humans` = `(N, 5)` rows of `[px, py, vx, vy, radius]`
    /// (the env's dict observation), predicting humans at constant velocity.
    #[pyo3(signature = (robot, humans, time_step=0.25, kinematics=None))]
    fn act_joint(
        &self,
        robot: PyReadonlyArray1<'_, f64>,
        humans: PyReadonlyArray2<'_, f64>,
        time_step: f64,
        kinematics: Option<&str>,
    ) -> PyResult<i64> {
        guard(|| {
            let mut policy = self.lock()?;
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
        let mut p = policy.lock()?;
        let space = p.config().action_space;
        let mut w = Worlds::new(
            &policy.run.env,
            num_envs,
            ObsLayout::Rows,
            Command::Discrete(space),
            Autoreset::NextStep,
        )
        .map_err(value_error)?;
        let p = &mut *p;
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
    fn lock(&self) -> PyResult<MutexGuard<'_, LookaheadPolicy>> {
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
