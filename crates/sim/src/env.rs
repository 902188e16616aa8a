//! `CrowdEnv`: CrowdNav's `CrowdSim` — reset to a case, step with a robot action.
//!
//! One step with robot action a at time t (SPEC §3):
//! 1. every human picks its action from the state at t by its model ([`crate::humans`]:
//!    ORCA by default; humans see each other, and the robot only when it is visible);
//! 2. for each human, the relative segment from `p_h − p_r` to that plus `(v_h − a)·dt`, with
//!    the human's *current* velocity; `d_i` = its distance to the origin − r_h − r_r;
//!    collision if some `d_i < 0` (the scan stops there, as CrowdNav's does), `dmin = min d_i`;
//! 3. goal reached if `‖p_r + a·dt − g‖ < r_r`;
//! 4. the event by priority (see [`crate::reward`]);
//! 5. everyone moves (`p += v·dt`, f64) and `t += dt`.

use crate::config::EnvConfig;
use crate::crowd_orca::{OrcaScratch, orca_velocity};
use crate::error::SimError;
use crate::extended_sfm::{self, Agent, Params as ExtendedSfmParams};
use crate::humans::{HumanModel, extended_sfm_agents};
use crate::reward::Event;
use crate::scenario::{Phase, Scene, generate};
use crate::sensing::Obstacle;
use crate::social_force::social_force_velocity;
use crate::state::{Action, FullState, ObservableState, Observation, norm};

/// The result of one step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepResult {
    pub event: Event,
    /// The sparse reward (what evaluation scores).
    pub reward: f64,
    /// The reward used for training (shaped when `reward.shaping` is on, else `reward`).
    pub train_reward: f64,
    /// Whether the episode ended.
    pub done: bool,
    /// The smallest boundary-to-boundary distance (m) to a human during the step, on the
    /// swept segments of step 2: negative at a Collision (the first human found inside),
    /// ∞ with no humans.
    pub dmin: f64,
}

/// What a step would do, without doing it (CrowdNav's `step(action, update=False)`).
#[derive(Clone, Debug, PartialEq)]
pub struct Peek {
    pub result: StepResult,
    /// The humans after the step.
    pub humans: Vec<ObservableState>,
    /// The robot after the step.
    pub robot: FullState,
}

/// The crowd world.
#[derive(Clone, Debug)]
pub struct CrowdEnv {
    cfg: EnvConfig,
    robot: FullState,
    humans: Vec<FullState>,
    observables: Vec<ObservableState>,
    human_actions: Vec<(f64, f64)>,
    /// Each human's model for this episode (drawn at reset from `env.human_model`'s mixture).
    models: Vec<HumanModel>,
    /// The extended social force's view of the crowd (humans, then a visible robot), rebuilt
    /// at every step that has extended-SFM humans.
    sfm_agents: Vec<Agent>,
    /// Whether `human_actions` are those of the current state (set by a peek of a world
    /// whose humans ignore the robot: every candidate action then meets the same humans'
    /// actions, so the lookahead's peeks compute them once per decision, not per action).
    human_actions_fresh: bool,
    global_time: f64,
    phase: Phase,
    case: u64,
    seed: u64,
    scratch: OrcaScratch,
    /// This episode's static obstacles and walls (the scenario's, and any drawn per episode).
    obstacles: Vec<Obstacle>,
    /// The lidar's ranges of the present state (m); empty without a lidar.
    lidar: Vec<f64>,
    /// Which humans the robot detects in the present state; empty with the default sensor
    /// (every human seen).
    detected: Vec<bool>,
}

impl CrowdEnv {
    /// A world with this configuration, with no humans until [`CrowdEnv::reset`].
    pub fn new(cfg: EnvConfig) -> Self {
        let empty = EnvConfig {
            humans: 0,
            ..cfg.clone()
        };
        let scene = generate(&empty, 0).expect("a scene with no humans always exists");
        let mut env = CrowdEnv {
            cfg,
            robot: scene.robot,
            humans: Vec::new(),
            observables: Vec::new(),
            human_actions: Vec::new(),
            models: Vec::new(),
            sfm_agents: Vec::new(),
            human_actions_fresh: false,
            global_time: 0.0,
            phase: Phase::Val,
            case: 0,
            seed: 0,
            scratch: OrcaScratch::default(),
            obstacles: Vec::new(),
            lidar: Vec::new(),
            detected: Vec::new(),
        };
        env.set_scene(scene);
        env
    }

    /// Starts case `case` of `phase` (its seed is `phase.seed(case)`). Fails only when the
    /// humans cannot all be placed (see [`crate::scenario::MAX_ATTEMPTS`]).
    pub fn reset(&mut self, phase: Phase, case: u64) -> Result<(), SimError> {
        let seed = phase.seed(case);
        self.phase = phase;
        self.case = case;
        self.seed = seed;
        let scene = generate(&self.cfg, seed)?;
        self.set_scene(scene);
        Ok(())
    }

    /// Starts from a given scene (for tests and custom scenarios); a mixture of human
    /// models is drawn for it from the seed of the last reset (0 before any).
    pub fn set_scene(&mut self, scene: Scene) {
        self.robot = scene.robot;
        self.humans = scene.humans;
        let n = self.humans.len();
        self.cfg.human_model.assign(self.seed, n, &mut self.models);
        self.global_time = 0.0;
        self.human_actions_fresh = false;
        self.refresh_observables();
    }

    fn refresh_observables(&mut self) {
        self.observables.clear();
        self.observables
            .extend(self.humans.iter().map(FullState::observable));
    }

    pub fn config(&self) -> &EnvConfig {
        &self.cfg
    }
    pub fn robot(&self) -> &FullState {
        &self.robot
    }
    /// The humans' full states (goals included): for records and metrics, not for policies.
    pub fn humans(&self) -> &[FullState] {
        &self.humans
    }
    /// What the robot sees now: its own full state, the humans' observable states, Δt and
    /// its kinematics (what a policy decides from).
    pub fn observation(&self) -> Observation {
        let mut obs = Observation::empty(self.cfg.time_step, self.cfg.kinematics);
        self.observe_into(&mut obs);
        obs
    }

    /// [`CrowdEnv::observation`] into an existing one, reusing its allocation.
    pub fn observe_into(&self, obs: &mut Observation) {
        obs.robot = self.robot;
        obs.humans.clear();
        obs.humans.extend_from_slice(&self.observables);
        obs.time_step = self.cfg.time_step;
        obs.kinematics = self.cfg.kinematics;
    }

    /// What the robot observes of the humans.
    pub fn human_observables(&self) -> &[ObservableState] {
        &self.observables
    }
    /// Time since the episode began (s).
    pub fn global_time(&self) -> f64 {
        self.global_time
    }
    pub fn phase(&self) -> Phase {
        self.phase
    }
    pub fn case(&self) -> u64 {
        self.case
    }
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// This episode's static obstacles and walls.
    pub fn obstacles(&self) -> &[Obstacle] {
        &self.obstacles
    }

    /// The lidar's ranges now (m), ray k at `θ + k·2π/n`; `None` for a robot without one.
    pub fn lidar(&self) -> Option<&[f64]> {
        (!self.lidar.is_empty()).then_some(&self.lidar[..])
    }

    /// Which humans the robot detects now; `None` when it sees every human.
    pub fn detected(&self) -> Option<&[bool]> {
        (!self.detected.is_empty()).then_some(&self.detected[..])
    }

    /// Each human's motion model in this episode, in human order.
    pub fn human_models(&self) -> &[HumanModel] {
        &self.models
    }

    /// Every human's action from the current state by its model, into `human_actions`.
    ///
    /// The contract of [`crate::humans`]: an action depends on the state at t (and the
    /// model assigned at reset) only. [`CrowdEnv::peek`] relies on it.
    fn compute_human_actions(&mut self) {
        let visible = self.cfg.robot_visible;
        let robot_obs = self.robot.observable();
        let dt = self.cfg.time_step;
        self.human_actions.clear();
        let sfm = self.models.contains(&HumanModel::ExtendedSfm).then(|| {
            let robot = visible.then_some(&self.robot);
            extended_sfm_agents(&self.humans, robot, &mut self.sfm_agents);
            ExtendedSfmParams::default()
        });
        for i in 0..self.humans.len() {
            let others = self
                .observables
                .iter()
                .enumerate()
                .filter(move |&(j, _)| j != i)
                .map(|(_, o)| o)
                .chain(visible.then_some(&robot_obs));
            let me = &self.humans[i];
            let a = match self.models[i] {
                HumanModel::Orca => orca_velocity(me, others, 0.0, dt, &mut self.scratch),
                HumanModel::SocialForce => social_force_velocity(me, others, dt),
                HumanModel::ExtendedSfm => {
                    let p = sfm.as_ref().expect("built above for extended-SFM humans");
                    let [vx, vy] = extended_sfm::velocity(i, &self.sfm_agents, &[], &[], p, dt);
                    (vx, vy)
                }
            };
            self.human_actions.push(a);
        }
    }

    /// Steps 2–4 of the step: the event and rewards of `action` (one the robot can follow,
    /// see [`crate::Kinematics::fit`]) leading the robot to `next`, from the current state.
    fn evaluate(&self, action: &Action, next: &FullState) -> StepResult {
        let dt = self.cfg.time_step;
        let (avx, avy) = action.velocity(self.robot.theta);
        let mut dmin = f64::INFINITY;
        let mut collision = false;
        for h in &self.humans {
            let px = h.px - self.robot.px;
            let py = h.py - self.robot.py;
            let vx = h.vx - avx;
            let vy = h.vy - avy;
            let ex = px + vx * dt;
            let ey = py + vy * dt;
            let closest =
                point_to_segment_dist(px, py, ex, ey, 0.0, 0.0) - h.radius - self.robot.radius;
            if closest < 0.0 {
                collision = true;
                dmin = closest;
                break;
            } else if closest < dmin {
                dmin = closest;
            }
        }
        let goal_distance = norm(next.px - self.robot.gx, next.py - self.robot.gy);
        let reaching_goal = goal_distance < self.robot.radius;
        let reward_cfg = &self.cfg.reward;
        let event = if self.global_time >= self.cfg.time_limit - 1.0 {
            Event::Timeout
        } else if collision {
            Event::Collision
        } else if reaching_goal {
            Event::ReachGoal
        } else if dmin < reward_cfg.discomfort_dist {
            Event::Danger { dmin }
        } else {
            Event::Nothing
        };
        StepResult {
            event,
            reward: reward_cfg.sparse(&event, dt),
            train_reward: reward_cfg.training(&event, dt, goal_distance),
            done: event.is_terminal(),
            dmin,
        }
    }

    /// One step of the world with the robot taking `action` (a command its kinematics
    /// cannot follow is fitted to them first: [`crate::Kinematics::fit`]).
    pub fn step(&mut self, action: &Action) -> StepResult {
        if !self.human_actions_fresh {
            self.compute_human_actions();
        }
        self.human_actions_fresh = false;
        let kinematics = self.cfg.kinematics;
        let action = kinematics.fit(action, self.robot.theta);
        let dt = self.cfg.time_step;
        let next = kinematics.propagate(&self.robot, &action, dt);
        let result = self.evaluate(&action, &next);
        self.robot = next;
        // Humans.
        for (h, &(hvx, hvy)) in self.humans.iter_mut().zip(&self.human_actions) {
            h.px += hvx * dt;
            h.py += hvy * dt;
            h.vx = hvx;
            h.vy = hvy;
        }
        self.refresh_observables();
        self.global_time += dt;
        result
    }

    /// What `step(action)` would return and lead to, without changing the world (for the
    /// `query_env` lookahead, `TrueStep`). It computes the humans' actions from the state
    /// at t, as the step does: exact because every human model's action depends on that
    /// state (and the models assigned at reset) only ([`crate::humans`]).
    pub fn peek(&mut self, action: &Action) -> Peek {
        let saved_robot = self.robot;
        let saved_humans = self.humans.clone();
        let saved_time = self.global_time;
        let result = self.step(action);
        let peek = Peek {
            result,
            humans: self.observables.clone(),
            robot: self.robot,
        };
        self.robot = saved_robot;
        self.humans = saved_humans;
        self.global_time = saved_time;
        self.refresh_observables();
        // The humans' actions of the restored state are those just computed, unless they
        // depend on where the robot is (a visible robot).
        self.human_actions_fresh = !self.cfg.robot_visible;
        peek
    }
}

/// CrowdNav's `point_to_segment_dist`: distance from (x3, y3) to the segment (x1, y1)–(x2, y2).
pub fn point_to_segment_dist(x1: f64, y1: f64, x2: f64, y2: f64, x3: f64, y3: f64) -> f64 {
    let px = x2 - x1;
    let py = y2 - y1;
    if px == 0.0 && py == 0.0 {
        return norm(x3 - x1, y3 - y1);
    }
    let u = (((x3 - x1) * px + (y3 - y1) * py) / (px * px + py * py)).clamp(0.0, 1.0);
    let x = x1 + u * px;
    let y = y1 + u * py;
    norm(x - x3, y - y3)
}
