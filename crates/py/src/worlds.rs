//! `Worlds`: N crowd worlds for the Python envs (`herd_sim::Worlds` behind numpy arrays).
//!
//! Every call that steps or resets writes into freshly allocated numpy arrays with the GIL
//! released, and returns them: observations `(n, humans·13)` f32 (rows) or `(n, 9)` and
//! `(n, humans, 5)` f64 with the humans mask `(n, humans)` bool and the lidar `(n, rays)` f64
//! where the world has them, else None (dict), rewards, terminated, truncated, event codes
//! and dmin. `humans` is the most an episode can have (`EnvConfig::max_humans`).

use herd_sim::batch::{Bounds, JOINT_HUMAN, JOINT_ROBOT};
use herd_sim::observe::ROW;
use herd_sim::policy::mix;
use herd_sim::{
    ActionSpace, Autoreset, Command, Commands, EnvConfig, EpisodeSummary, ObsLayout, ObsOut, Phase,
    Worlds,
};
use numpy::{
    PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray1, PyReadwriteArray2,
    PyReadwriteArray3, PyUntypedArrayMethods,
};
use pyo3::types::PyNone;
use std::sync::{Mutex, MutexGuard};

use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use crate::{guard, try_lock, value_error};

/// N crowd worlds with one configuration (see `herd_sim::batch`).
///
/// The worlds sit behind a mutex taken with `crate::try_lock`: their steps release the GIL,
/// so another thread may call in meanwhile, and it gets `NOT_THREAD_SAFE` instead of
/// waiting. What never changes is kept outside it, so reading it never fails.
#[pyclass(module = "herd._herd", name = "Worlds", frozen)]
pub struct PyWorlds {
    /// The worlds themselves.
    inner: Mutex<Worlds>,
    /// Their fixed facts, read from them once: how many worlds, humans per world (the most
    /// an episode can have), whether dict observations carry a humans mask, the lidar
    /// (rays, range in m), actions (0 when continuous), the robot's kinematics, the resolved
    /// `[env]` as JSON, and the observation bounds `(lo, hi)` (m, m/s, rad as each value is).
    num_envs: usize,
    humans: usize,
    masked: bool,
    lidar: Option<(usize, f64)>,
    n_actions: usize,
    kinematics: &'static str,
    config_json: String,
    bounds: (Vec<f64>, Vec<f64>),
}

/// What a second thread calling into busy worlds is told.
const NOT_THREAD_SAFE: &str = "herd envs are not thread-safe: this env is in use by \
    another thread (its steps release the GIL). Use one env per thread, or one \
    herd.CrowdNavVectorEnv (gymnasium.make_vec) that steps all its worlds in one call";

/// Fresh observation arrays for `n` worlds of `w`'s layout.
struct ObsArrays<'py> {
    rows: Option<Bound<'py, PyArray2<f32>>>,
    robot: Option<Bound<'py, PyArray2<f64>>>,
    humans: Option<Bound<'py, PyArray3<f64>>>,
    mask: Option<Bound<'py, PyArray2<bool>>>,
    lidar: Option<Bound<'py, PyArray2<f64>>>,
}

impl<'py> ObsArrays<'py> {
    fn new(py: Python<'py>, w: &Worlds) -> Self {
        let n = w.len();
        let h = w.config().max_humans();
        let none = ObsArrays {
            rows: None,
            robot: None,
            humans: None,
            mask: None,
            lidar: None,
        };
        match w.layout() {
            ObsLayout::Rows => ObsArrays {
                rows: Some(PyArray2::zeros(py, [n, h * ROW], false)),
                ..none
            },
            ObsLayout::Joint => ObsArrays {
                robot: Some(PyArray2::zeros(py, [n, JOINT_ROBOT], false)),
                humans: Some(PyArray3::zeros(py, [n, h, JOINT_HUMAN], false)),
                mask: w.masked().then(|| PyArray2::zeros(py, [n, h], false)),
                lidar: w
                    .lidar()
                    .map(|(rays, _)| PyArray2::zeros(py, [n, rays], false)),
                ..none
            },
        }
    }

    /// The arrays borrowed for writing.
    fn borrow(&self) -> Borrowed<'py> {
        Borrowed {
            rows: self.rows.as_ref().map(|a| a.readwrite()),
            robot: self.robot.as_ref().map(|a| a.readwrite()),
            humans: self.humans.as_ref().map(|a| a.readwrite()),
            mask: self.mask.as_ref().map(|a| a.readwrite()),
            lidar: self.lidar.as_ref().map(|a| a.readwrite()),
        }
    }

    /// The rows, or `(robot, humans, mask or None, lidar or None)`.
    fn into_py(self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let opt = |a: Option<Bound<'py, PyAny>>| {
            a.unwrap_or_else(|| PyNone::get(py).to_owned().into_any())
        };
        match (self.rows, self.robot, self.humans) {
            (Some(rows), _, _) => Ok(rows.into_any()),
            (None, Some(r), Some(h)) => {
                let items = [
                    r.into_any(),
                    h.into_any(),
                    opt(self.mask.map(Bound::into_any)),
                    opt(self.lidar.map(Bound::into_any)),
                ];
                Ok(PyTuple::new(py, items)?.into_any())
            }
            _ => unreachable!("ObsArrays::new fills one layout"),
        }
    }
}

/// [`ObsArrays`] borrowed for writing.
struct Borrowed<'py> {
    rows: Option<PyReadwriteArray2<'py, f32>>,
    robot: Option<PyReadwriteArray2<'py, f64>>,
    humans: Option<PyReadwriteArray3<'py, f64>>,
    mask: Option<PyReadwriteArray2<'py, bool>>,
    lidar: Option<PyReadwriteArray2<'py, f64>>,
}

impl Borrowed<'_> {
    fn out(&mut self) -> PyResult<ObsOut<'_>> {
        match (&mut self.rows, &mut self.robot, &mut self.humans) {
            (Some(rows), _, _) => Ok(ObsOut::Rows(rows.as_slice_mut().map_err(value_error)?)),
            (None, Some(r), Some(h)) => Ok(ObsOut::JointSensed {
                robot: r.as_slice_mut().map_err(value_error)?,
                humans: h.as_slice_mut().map_err(value_error)?,
                mask: match &mut self.mask {
                    Some(m) => m.as_slice_mut().map_err(value_error)?,
                    None => &mut [],
                },
                lidar: match &mut self.lidar {
                    Some(l) => l.as_slice_mut().map_err(value_error)?,
                    None => &mut [],
                },
            }),
            _ => unreachable!("ObsArrays::new fills one layout"),
        }
    }
}

/// The summary of an episode as a dict.
pub(crate) fn summary_dict<'py>(
    py: Python<'py>,
    s: &EpisodeSummary,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("case", s.case)?;
    d.set_item("seed", s.seed)?;
    d.set_item("outcome", s.outcome.as_str())?;
    d.set_item("steps", s.steps)?;
    d.set_item("time", s.time)?;
    d.set_item("discounted_reward", s.discounted_reward)?;
    d.set_item("danger_steps", s.danger_steps)?;
    d.set_item("danger_dmin_sum", s.danger_dmin_sum)?;
    d.set_item("path_length", s.path_length)?;
    // Only in worlds with obstacles, as in the summary's JSON (so herd.metrics splits the
    // collision rate by what was hit there, and today's summaries keep their keys).
    if s.obstacle_world {
        d.set_item("obstacle_world", true)?;
        d.set_item("collider", s.collider.map(collider_name))?;
    }
    Ok(d)
}

/// What a collision was with, as the summaries' JSON names it.
fn collider_name(c: herd_sim::Collider) -> &'static str {
    use herd_sim::Collider;
    match c {
        Collider::Human => "human",
        Collider::Obstacle => "obstacle",
        Collider::Wall => "wall",
    }
}

pub(crate) fn parse_env(env_json: &str) -> PyResult<EnvConfig> {
    let de = &mut serde_json::Deserializer::from_str(env_json);
    let cfg: EnvConfig = serde_path_to_error::deserialize(de).map_err(|e| {
        let path = e.path().to_string();
        let inner = e.into_inner().to_string();
        let inner = inner
            .split(" at line ")
            .next()
            .unwrap_or_default()
            .to_string();
        value_error(format!("herd/CrowdNav-v0 option {path}: {inner}"))
    })?;
    cfg.validate().map_err(value_error)?;
    Ok(cfg)
}

fn parse_action_space(s: &str) -> PyResult<ActionSpace> {
    match s {
        "paper" => Ok(ActionSpace::Paper),
        "crowdnav" => Ok(ActionSpace::Crowdnav),
        "crowdnav_unicycle" => Ok(ActionSpace::CrowdnavUnicycle),
        "turtlebot" => Ok(ActionSpace::Turtlebot),
        _ => Err(value_error(format!(
            "action_space = {s:?}: unknown (allowed: \"paper\", \"crowdnav\", \"crowdnav_unicycle\", \"turtlebot\")"
        ))),
    }
}

#[pymethods]
impl PyWorlds {
    /// `env_json`: the `[env]` fields as JSON; `obs`: "rows" or "dict"; `action_space`: a
    /// discrete set, or None for continuous commands; `autoreset`: next_step, same_step,
    /// disabled; `record`: keep episode records (for `render`).
    #[new]
    #[pyo3(signature = (env_json, num_envs, obs, action_space, autoreset, record=false))]
    fn new(
        env_json: &str,
        num_envs: usize,
        obs: &str,
        action_space: Option<&str>,
        autoreset: &str,
        record: bool,
    ) -> PyResult<Self> {
        guard(|| {
            let cfg = parse_env(env_json)?;
            let layout = match obs {
                "rows" => ObsLayout::Rows,
                "dict" => ObsLayout::Joint,
                _ => {
                    return Err(value_error(format!(
                        "obs = {obs:?}: unknown (allowed: \"flat\", \"rows\", \"dict\")"
                    )));
                }
            };
            let command = match action_space {
                Some(s) => Command::Discrete(parse_action_space(s)?),
                None => Command::Continuous,
            };
            let autoreset: Autoreset = autoreset.parse().map_err(value_error)?;
            let mut inner =
                Worlds::new(&cfg, num_envs, layout, command, autoreset).map_err(value_error)?;
            inner.set_recording(record);
            Ok(PyWorlds::from(inner))
        })
    }

    #[getter]
    fn num_envs(&self) -> usize {
        self.num_envs
    }
    /// Humans per world's observation: the most an episode can have.
    #[getter]
    fn humans(&self) -> usize {
        self.humans
    }
    /// Whether dict observations carry a humans mask (worlds beyond CrowdNav's).
    #[getter]
    fn masked(&self) -> bool {
        self.masked
    }
    /// The robot's lidar `(rays, range in m)`, None without one.
    #[getter]
    fn lidar(&self) -> Option<(usize, f64)> {
        self.lidar
    }
    #[getter]
    fn n_actions(&self) -> usize {
        self.n_actions
    }
    #[getter]
    fn kinematics(&self) -> &'static str {
        self.kinematics
    }
    /// The resolved `[env]` configuration as JSON.
    #[getter]
    fn config_json(&self) -> String {
        self.config_json.clone()
    }
    /// `(lo, hi)`: finite bounds per value of a row (rows) or of the robot then a human (dict).
    #[getter]
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        self.bounds.clone()
    }

    /// Reseeds world `i`: its next reset without a case plays its first training case.
    fn seed(&self, i: usize, seed: u64) -> PyResult<()> {
        self.check_index(i)?;
        self.lock()?.seed(i, seed);
        Ok(())
    }

    /// Resets world `i` to `case` of `phase` ("train", "val", "test"), or, with neither, to
    /// its next training case.
    #[pyo3(signature = (i, phase=None, case=None))]
    fn reset(&self, i: usize, phase: Option<&str>, case: Option<u64>) -> PyResult<()> {
        guard(|| {
            self.check_index(i)?;
            let pc = match (phase, case) {
                (None, None) => None,
                (p, Some(case)) => {
                    let phase: Phase = p.unwrap_or("test").parse().map_err(value_error)?;
                    Some((phase, case))
                }
                (Some(p), None) => {
                    return Err(value_error(format!(
                        "options={{\"phase\": {p:?}}} needs a \"case\" too (an integer ≥ 0)"
                    )));
                }
            };
            self.lock()?.reset(i, pc).map_err(value_error)
        })
    }

    /// The observations of all worlds now.
    fn observe<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        guard(|| {
            let mut w = self.lock()?;
            let arrays = ObsArrays::new(py, &w);
            {
                let mut b = arrays.borrow();
                let mut out = b.out()?;
                let inner = &mut *w;
                py.detach(|| {
                    for i in 0..inner.len() {
                        inner.observe(i, &mut out);
                    }
                });
            }
            arrays.into_py(py)
        })
    }

    /// Steps every world: `actions` is an int64 array `(n,)` (discrete) or float32 `(n, 2)`
    /// (continuous). Returns `(obs, reward, terminated, truncated, event, dmin, final_obs)`,
    /// `final_obs` being the last observations of the episodes that ended (SAME_STEP only,
    /// else None).
    fn step<'py>(
        &self,
        py: Python<'py>,
        actions: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        guard(|| {
            let mut w = self.lock()?;
            let obs = ObsArrays::new(py, &w);
            let same_step = w.autoreset() == Autoreset::SameStep;
            let fin = same_step.then(|| ObsArrays::new(py, &w));
            step_into(py, &mut w, actions, &obs, fin.as_ref())?;
            let o = w.out();
            let items: Vec<Bound<'py, PyAny>> = vec![
                obs.into_py(py)?,
                PyArray1::from_slice(py, &o.reward).into_any(),
                PyArray1::from_slice(py, &o.terminated).into_any(),
                PyArray1::from_slice(py, &o.truncated).into_any(),
                PyArray1::from_slice(py, &o.event).into_any(),
                PyArray1::from_slice(py, &o.dmin).into_any(),
                match fin {
                    Some(f) => f.into_py(py)?,
                    None => py.None().into_bound(py),
                },
            ];
            PyTuple::new(py, items)
        })
    }

    /// One world's step (world 0), for the single env: `action` is an integer (discrete)
    /// or a float32 array `(2,)` (continuous). Returns `(obs, reward, terminated,
    /// truncated, event, dmin)` with scalars.
    fn step_single<'py>(
        &self,
        py: Python<'py>,
        action: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        guard(|| {
            let mut w = self.lock()?;
            let obs = ObsArrays::new(py, &w);
            match w.command() {
                Command::Discrete(space) => {
                    let k: i64 = action.extract().map_err(|_| {
                        PyTypeError::new_err(format!(
                            "action: expected an integer index into the {} action set, not {}",
                            space.as_str(),
                            type_name(action)
                        ))
                    })?;
                    write_step(py, &mut w, Commands::Discrete(&[k]), &obs, None)?;
                }
                Command::Continuous => {
                    let a = continuous_commands(action, 1)?;
                    let a = a.as_slice().map_err(value_error)?;
                    write_step(py, &mut w, Commands::Continuous(a), &obs, None)?;
                }
            }
            let o = w.out();
            let (r, t, u, e, d) = (
                o.reward[0],
                o.terminated[0],
                o.truncated[0],
                o.event[0],
                o.dmin[0],
            );
            let obs = obs.into_py(py)?;
            let first = |a: Bound<'py, PyAny>| {
                if a.is_none() { Ok(a) } else { a.get_item(0) }
            };
            let obs = match obs.cast::<PyTuple>() {
                Ok(parts) => {
                    PyTuple::new(py, parts.iter().map(first).collect::<PyResult<Vec<_>>>()?)?
                        .into_any()
                }
                Err(_) => first(obs)?,
            };
            PyTuple::new(
                py,
                [
                    obs,
                    r.into_pyobject(py)?.into_any(),
                    t.into_pyobject(py)?.to_owned().into_any(),
                    u.into_pyobject(py)?.to_owned().into_any(),
                    e.into_pyobject(py)?.into_any(),
                    d.into_pyobject(py)?.into_any(),
                ],
            )
        })
    }

    /// The summary of world `i`'s episode: the ended one if it ended in the last step, else
    /// the one in progress.
    fn summary<'py>(&self, py: Python<'py>, i: usize) -> PyResult<Bound<'py, PyDict>> {
        self.check_index(i)?;
        let w = self.lock()?;
        let s = w.ended_summary(i).unwrap_or_else(|| w.summary(i));
        summary_dict(py, s)
    }

    /// The summaries of the episodes that ended in the last step, as arrays over all worlds
    /// (zeros, and outcome code 0, where none ended): `{key: array}` with `outcome` as codes
    /// into `("", "ReachGoal", "Collision", "Timeout")`; in worlds with obstacles also
    /// `obstacle_world` and `collider`, codes into `("", "human", "obstacle", "wall")`.
    fn ended_summaries<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let w = self.lock()?;
        let n = w.len();
        let mut ints: [Vec<u64>; 4] = std::array::from_fn(|_| vec![0; n]); // case, seed, steps, danger_steps
        let mut floats: [Vec<f64>; 4] = std::array::from_fn(|_| vec![0.0; n]); // time, reward, dmin sum, path
        let mut outcome = vec![0u8; n];
        let mut collider = vec![0u8; n];
        let mut obstacle_world = vec![false; n];
        for i in 0..n {
            if let Some(s) = w.ended_summary(i) {
                obstacle_world[i] = s.obstacle_world;
                collider[i] = match s.collider {
                    None => 0,
                    Some(herd_sim::Collider::Human) => 1,
                    Some(herd_sim::Collider::Obstacle) => 2,
                    Some(herd_sim::Collider::Wall) => 3,
                };
                for (v, x) in ints
                    .iter_mut()
                    .zip([s.case, s.seed, s.steps, s.danger_steps])
                {
                    v[i] = x;
                }
                let xs = [
                    s.time,
                    s.discounted_reward,
                    s.danger_dmin_sum,
                    s.path_length,
                ];
                for (v, x) in floats.iter_mut().zip(xs) {
                    v[i] = x;
                }
                outcome[i] = match s.outcome {
                    herd_sim::Outcome::ReachGoal => 1,
                    herd_sim::Outcome::Collision => 2,
                    herd_sim::Outcome::Timeout => 3,
                };
            }
        }
        let d = PyDict::new(py);
        for (k, v) in ["case", "seed", "steps", "danger_steps"]
            .into_iter()
            .zip(ints)
        {
            d.set_item(k, PyArray1::from_vec(py, v))?;
        }
        let keys = [
            "time",
            "discounted_reward",
            "danger_dmin_sum",
            "path_length",
        ];
        for (k, v) in keys.into_iter().zip(floats) {
            d.set_item(k, PyArray1::from_vec(py, v))?;
        }
        d.set_item("outcome", PyArray1::from_vec(py, outcome))?;
        if w.config().obstacles.any() {
            d.set_item("obstacle_world", PyArray1::from_vec(py, obstacle_world))?;
            d.set_item("collider", PyArray1::from_vec(py, collider))?;
        }
        Ok(d)
    }

    /// `(phase, case)` of world `i`'s current episode.
    fn episode(&self, i: usize) -> PyResult<(String, u64)> {
        self.check_index(i)?;
        let w = self.lock()?;
        let env = w.env(i);
        Ok((env.phase().to_string(), env.case()))
    }

    /// Whether world `i`'s episode has ended and waits for a reset.
    fn is_ended(&self, i: usize) -> PyResult<bool> {
        self.check_index(i)?;
        Ok(self.lock()?.is_ended(i))
    }

    /// World `i` now, drawn by herd's renderer: `(height, width, 3)` uint8.
    fn render<'py>(
        &self,
        py: Python<'py>,
        i: usize,
        width: u32,
        height: u32,
    ) -> PyResult<Bound<'py, PyArray3<u8>>> {
        guard(|| {
            self.check_index(i)?;
            let w = self.lock()?;
            let rec = w.record(i).ok_or_else(|| {
                value_error(
                    "render: make the env with render_mode=\"rgb_array\" and reset it first",
                )
            })?;
            let opts = herd_viz::RenderOptions {
                width,
                height,
                extent: Some(w.config().view_extent()),
                ..Default::default()
            };
            let last = rec.frames.len() - 1;
            let pixels = py
                .detach(|| herd_viz::render_frame_rgb(rec, last, &opts))
                .map_err(value_error)?;
            let flat = PyArray1::from_vec(py, pixels);
            flat.reshape([height as usize, width as usize, 3])
        })
    }

    /// CrowdNav's ORCA robot's command for every world, as continuous commands `(n, 2)`
    /// float32 (velocity / v_pref; for a unicycle robot, the speed and turn it can follow).
    #[pyo3(signature = (safety_space=0.0))]
    fn orca_commands<'py>(
        &self,
        py: Python<'py>,
        safety_space: f64,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        guard(|| {
            if !(safety_space.is_finite() && safety_space >= 0.0) {
                return Err(value_error(format!(
                    "safety_space = {safety_space}: must be a finite number ≥ 0 (m)"
                )));
            }
            let mut w = self.lock()?;
            let n = w.len();
            let out = PyArray2::<f32>::zeros(py, [n, 2], false);
            {
                let mut rw = out.readwrite();
                let s = rw.as_slice_mut().map_err(value_error)?;
                let inner = &mut *w;
                py.detach(|| {
                    let mut orca = herd_sim::OrcaPolicy::new(safety_space);
                    for i in 0..n {
                        let (a0, a1) = orca_command(&mut orca, inner.env_mut(i));
                        s[2 * i] = a0;
                        s[2 * i + 1] = a1;
                    }
                });
            }
            Ok(out)
        })
    }
}

/// The ORCA robot's action for `env` as a continuous command (the inverse of
/// `herd_sim::batch::continuous_action`), fitted to the robot first (a robot of changes
/// gets the `Delta` its kinematics would make of ORCA's velocity).
fn orca_command(orca: &mut herd_sim::OrcaPolicy, env: &mut herd_sim::CrowdEnv) -> (f32, f32) {
    use herd_sim::{Action, RobotPolicy};
    let robot = *env.robot();
    let kinematics = env.config().kinematics;
    let action = orca.act(env);
    let v_pref = robot.v_pref;
    match kinematics.fit_state(&action, &robot, env.config().time_step) {
        Action::XY { vx, vy } => ((vx / v_pref) as f32, (vy / v_pref) as f32),
        Action::Rot { v, r } => (
            (2.0 * v / v_pref - 1.0) as f32,
            (r / herd_sim::MAX_TURN) as f32,
        ),
        Action::Delta { dv, dr } => {
            let l = kinematics
                .delta_limits()
                .unwrap_or(herd_sim::kinematics::DeltaLimits {
                    dv: (-1.0, 1.0),
                    dr: 1.0,
                });
            let a0 = if dv >= 0.0 { dv / l.dv.1 } else { -dv / l.dv.0 };
            (a0 as f32, (dr / l.dr) as f32)
        }
    }
}

impl PyWorlds {
    fn check_index(&self, i: usize) -> PyResult<()> {
        if i >= self.num_envs {
            return Err(value_error(format!(
                "world index {i}: the env has {} worlds",
                self.num_envs
            )));
        }
        Ok(())
    }

    /// The worlds, or [`NOT_THREAD_SAFE`] while another thread is inside a call on them.
    pub(crate) fn lock(&self) -> PyResult<MutexGuard<'_, Worlds>> {
        try_lock(&self.inner, NOT_THREAD_SAFE)
    }
}

impl From<Worlds> for PyWorlds {
    fn from(w: Worlds) -> Self {
        let Bounds { lo, hi, .. } = w.bounds().clone();
        PyWorlds {
            num_envs: w.len(),
            humans: w.config().max_humans(),
            masked: w.masked(),
            lidar: w.lidar(),
            n_actions: w.n_actions(),
            kinematics: w.config().kinematics.as_str(),
            config_json: serde_json::to_string(w.config()).expect("serialisable"),
            bounds: (lo, hi),
            inner: Mutex::new(w),
        }
    }
}

/// Steps `inner` with `actions` (int64 `(n,)` or float32 `(n, 2)`) into `obs` and `fin`.
fn step_into(
    py: Python<'_>,
    inner: &mut Worlds,
    actions: &Bound<'_, PyAny>,
    obs: &ObsArrays<'_>,
    fin: Option<&ObsArrays<'_>>,
) -> PyResult<()> {
    let n = inner.len();
    match inner.command() {
        Command::Discrete(_) => {
            let a: PyReadonlyArray1<i64> = actions.extract().map_err(|_| {
                PyTypeError::new_err(format!(
                    "actions: expected an int64 array of shape ({n},) (indices into the action set)"
                ))
            })?;
            let a = a.as_slice().map_err(value_error)?;
            check_len(a.len(), n, "actions")?;
            write_step(py, inner, Commands::Discrete(a), obs, fin)
        }
        Command::Continuous => {
            let a = continuous_commands(actions, n)?;
            let a = a.as_slice().map_err(value_error)?;
            write_step(py, inner, Commands::Continuous(a), obs, fin)
        }
    }
}

fn type_name(x: &Bound<'_, PyAny>) -> String {
    x.get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "?".into())
}

/// `n` continuous commands: a float32 array of `2n` values, `(2,)` or `(n, 2)`.
fn continuous_commands<'py>(
    actions: &Bound<'py, PyAny>,
    n: usize,
) -> PyResult<numpy::PyReadonlyArrayDyn<'py, f32>> {
    let wanted = if n == 1 {
        "(2,)".to_string()
    } else {
        format!("({n}, 2)")
    };
    let a: numpy::PyReadonlyArrayDyn<f32> = actions.extract().map_err(|_| {
        PyTypeError::new_err(format!(
            "action: expected a float32 array of shape {wanted} (commands in [-1, 1]; \
             values outside are clipped to it), not {}",
            type_name(actions)
        ))
    })?;
    check_len(a.len(), 2 * n, "action")?;
    Ok(a)
}

fn check_len(got: usize, want: usize, what: &str) -> PyResult<()> {
    if got != want {
        return Err(value_error(format!(
            "{what}: {got} values given, {want} expected"
        )));
    }
    Ok(())
}

fn write_step(
    py: Python<'_>,
    inner: &mut Worlds,
    commands: Commands<'_>,
    obs: &ObsArrays<'_>,
    fin: Option<&ObsArrays<'_>>,
) -> PyResult<()> {
    let mut b = obs.borrow();
    let mut o = b.out()?;
    let mut fb = fin.map(ObsArrays::borrow);
    let mut fo = match fb.as_mut() {
        Some(b) => Some(b.out()?),
        None => None,
    };
    py.detach(|| inner.step(commands, &mut o, fo.as_mut()))
        .map_err(value_error)
}

/// Rust-only steps per second of `num_envs` worlds of `env_json` under uniformly random
/// discrete actions for `steps` batch steps (the bench's reference rate: the same work as the
/// vector env without Python).
#[pyfunction]
#[pyo3(signature = (env_json, num_envs, steps, action_space="paper", seed=0))]
pub fn rust_step_rate(
    py: Python<'_>,
    env_json: &str,
    num_envs: usize,
    steps: usize,
    action_space: &str,
    seed: u64,
) -> PyResult<f64> {
    guard(|| {
        let cfg = parse_env(env_json)?;
        let space = parse_action_space(action_space)?;
        let mut w = Worlds::new(
            &cfg,
            num_envs,
            ObsLayout::Rows,
            Command::Discrete(space),
            Autoreset::NextStep,
        )
        .map_err(value_error)?;
        py.detach(|| {
            let n_actions = w.n_actions() as u64;
            let mut obs = vec![0f32; num_envs * cfg.max_humans() * ROW];
            let mut actions = vec![0i64; num_envs];
            for i in 0..num_envs {
                w.seed(i, seed + i as u64);
                w.reset(i, None)?;
            }
            let t = std::time::Instant::now();
            for s in 0..steps {
                for (i, a) in actions.iter_mut().enumerate() {
                    *a = (mix(seed, (s * num_envs + i) as u64) % n_actions) as i64;
                }
                w.step(
                    Commands::Discrete(&actions),
                    &mut ObsOut::Rows(&mut obs),
                    None,
                )?;
            }
            Ok::<f64, herd_sim::SimError>((steps * num_envs) as f64 / t.elapsed().as_secs_f64())
        })
        .map_err(value_error)
    })
}
