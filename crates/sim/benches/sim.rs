//! Simulator speed, one thread. Run: `cargo bench -p herd-sim`.
//! Anchors (`shared/anchors/crowdnav-speed.md`): CrowdNav does 5,200–9,300 env steps/s with 5
//! ORCA humans and an ORCA robot, and 2.5–2.9 s for the ORCA robot on the 500 test cases.

use herd_sim::{CrowdEnv, EnvConfig, OrcaPolicy, Phase, RobotPolicy, run_episode};

fn main() {
    divan::main();
}

/// One env step with 5 humans and the ORCA robot's decision (6 ORCA solves).
#[divan::bench]
fn env_step_5_humans_orca_robot(bencher: divan::Bencher) {
    let mut env = CrowdEnv::new(EnvConfig::default());
    let mut policy = OrcaPolicy::new(0.0);
    env.reset(Phase::Test, 0).unwrap();
    for _ in 0..10 {
        let a = policy.act(&mut env);
        env.step(&a);
    }
    bencher.bench_local(|| {
        let mut e = env.clone();
        let a = policy.act(&mut e);
        divan::black_box(e.step(&a))
    });
}

/// The whole test set with the ORCA robot (15,190 steps).
#[divan::bench(sample_count = 20)]
fn test_500_episodes_orca_robot() -> u64 {
    let mut env = CrowdEnv::new(EnvConfig::default());
    let mut policy = OrcaPolicy::new(0.0);
    (0..500)
        .map(|k| {
            run_episode(&mut env, &mut policy, Phase::Test, k, false)
                .unwrap()
                .0
                .steps
        })
        .sum()
}

/// 256 worlds stepped as one with random actions of the paper's set and SARL's rows written
/// (the Python vector env's work without Python).
#[divan::bench(sample_count = 20)]
fn worlds_256_random_steps(bencher: divan::Bencher) {
    use herd_sim::observe::ROW;
    use herd_sim::policy::mix;
    use herd_sim::{ActionSpace, Autoreset, Command, Commands, ObsLayout, ObsOut, Worlds};
    let n = 256;
    let cfg = EnvConfig::default();
    let mut w = Worlds::new(
        &cfg,
        n,
        ObsLayout::Rows,
        Command::Discrete(ActionSpace::Paper),
        Autoreset::NextStep,
    )
    .unwrap();
    for i in 0..n {
        w.seed(i, i as u64);
        w.reset(i, None).unwrap();
    }
    let mut obs = vec![0f32; n * 5 * ROW];
    let mut t = 0u64;
    bencher
        .counter(divan::counter::ItemsCount::new(n))
        .bench_local(|| {
            let actions: Vec<i64> = (0..n as u64).map(|i| (mix(t, i) % 9) as i64).collect();
            t += 1;
            w.step(
                Commands::Discrete(&actions),
                &mut ObsOut::Rows(&mut obs),
                None,
            )
            .unwrap();
        });
}

/// The built-in scenarios (`crates/sim/scenarios`), as the episode benches step them.
const SCENARIOS: [&str; 8] = [
    "circle_crossing",
    "square_crossing",
    "dsrnn",
    "crowdnav_pp",
    "height",
    "hallway",
    "doorway",
    "lounge",
];

/// Steps per iteration of [`scenario_1000_steps_fixed_command`].
const EPISODE_STEPS: usize = 1000;

/// A built-in scenario's world, as `herd` loads it (no overrides).
fn scenario_config(name: &str) -> EnvConfig {
    herd_sim::scenarios::env_config(name, &toml::Table::new()).expect("built-in scenario")
}

/// The fixed robot command of the scenario benches: the continuous command (0, 0) of the
/// vector env (`batch::continuous_action`), which leaves a holonomic robot or a robot of
/// changes (DS-RNN's, CrowdNav++'s, the TurtleBot) at rest and drives a unicycle straight at
/// v_pref / 2. Episodes end by a human's collision with the robot or the time limit.
fn fixed_command(cfg: &EnvConfig) -> herd_sim::Action {
    herd_sim::batch::continuous_action(cfg.kinematics, cfg.robot_v_pref, 0.0, 0.0)
}

/// Whole episodes of each built-in scenario under the fixed command, 1,000 steps per
/// iteration, resetting to the next test case when an episode ends (resets included in
/// the time); the counter gives world steps/s on one thread.
#[divan::bench(args = SCENARIOS, sample_count = 20)]
fn scenario_1000_steps_fixed_command(bencher: divan::Bencher, name: &str) {
    let mut env = CrowdEnv::new(scenario_config(name));
    let action = fixed_command(env.config());
    let mut case = 0;
    env.reset(Phase::Test, case).unwrap();
    bencher
        .counter(divan::counter::ItemsCount::new(EPISODE_STEPS))
        .bench_local(|| {
            for _ in 0..EPISODE_STEPS {
                if env.step(&action).done {
                    case = (case + 1) % Phase::Test.capacity();
                    env.reset(Phase::Test, case).unwrap();
                }
            }
        });
}

/// The vector env's loop (`herd_sim::Worlds::step`, what `herd.vector`'s step calls with
/// the GIL released) over 16 worlds of a scenario: the fixed continuous command (0, 0),
/// the world-frame joint observation written, next-step autoreset to each world's next
/// training case. The target for `height`: ≥ 100,000 world steps/s on one core.
#[divan::bench(args = ["circle_crossing", "height"], sample_count = 20, sample_size = 50)]
fn worlds_16_scenario_steps(bencher: divan::Bencher, name: &str) {
    use herd_sim::batch::{JOINT_HUMAN, JOINT_ROBOT};
    use herd_sim::{Autoreset, Command, Commands, ObsLayout, ObsOut, Worlds};
    let n = 16;
    let cfg = scenario_config(name);
    let mut w = Worlds::new(
        &cfg,
        n,
        ObsLayout::Joint,
        Command::Continuous,
        Autoreset::NextStep,
    )
    .unwrap();
    for i in 0..n {
        w.seed(i, i as u64);
        w.reset(i, None).unwrap();
    }
    // Room for every world's largest crowd (moving and static humans).
    let humans = cfg.max_humans();
    let (mut robot, mut obs) = (
        vec![0f64; n * JOINT_ROBOT],
        vec![0f64; n * humans * JOINT_HUMAN],
    );
    let commands = vec![0f32; 2 * n];
    bencher
        .counter(divan::counter::ItemsCount::new(n))
        .bench_local(|| {
            let mut out = ObsOut::Joint {
                robot: &mut robot,
                humans: &mut obs,
            };
            w.step(Commands::Continuous(&commands), &mut out, None)
                .unwrap();
        });
}

/// PySocialForce's extended social force model: 100 steps of 20 agents crossing a circle in a
/// 12 m box of four walls, two groups (`python -m herd.bench`'s scene, `sfm_scene`; its
/// table sets herd's rollout beside pysocialforce's `Simulator.step`).
#[divan::bench(sample_count = 50)]
fn extended_sfm_20_agents_100_steps(bencher: divan::Bencher) {
    use herd_sim::extended_sfm::{Crowd, PYSOCIALFORCE_DT, Params, step};
    let p = Params::default();
    let n = 20;
    let rows: Vec<[f64; 7]> = (0..n)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / n as f64;
            let (pos, goal) = (
                [4.5 * a.cos(), 4.5 * a.sin()],
                [4.5 * (a + 3.44).cos(), 4.5 * (a + 3.44).sin()],
            );
            let (dx, dy) = (goal[0] - pos[0], goal[1] - pos[1]);
            let s = (0.8 + 0.02 * i as f64) / dx.hypot(dy);
            [pos[0], pos[1], dx * s, dy * s, goal[0], goal[1], 0.5]
        })
        .collect();
    let crowd = Crowd::from_rows(&rows, &p).unwrap();
    let walls = [
        [-6.0, 6.0, -6.0, -6.0],
        [-6.0, 6.0, 6.0, 6.0],
        [-6.0, -6.0, -6.0, 6.0],
        [6.0, 6.0, -6.0, 6.0],
    ];
    let groups = [vec![0, 1, 2], vec![3, 4]];
    bencher
        .counter(divan::counter::ItemsCount::new(100usize))
        .bench_local(|| {
            let mut c = crowd.clone();
            for _ in 0..100 {
                step(&mut c, &walls, &groups, &p, PYSOCIALFORCE_DT).unwrap();
            }
            divan::black_box(c)
        });
}

/// HEIGHT's sensing load (WORLDS.md §4), one call: a 180-ray lidar (25 m) and detection of 8
/// humans with occlusion by 180 rays, among 10 random boxes (sides U(0.5, 1.5) m, lower-left
/// corner U(−5.5, 3.5)², 1 m apart) and the square wall at ±6 m; fixed seed, the robot's pose
/// cycling over 64 free spots. The target, ≥ 100,000 world steps/s on one core,
/// leaves 10 µs per step for everything.
#[divan::bench(sample_count = 100, sample_size = 100)]
fn height_sensing_lidar_and_occlusion_8_humans(bencher: divan::Bencher) {
    use herd_sim::sensing::{detect, lidar};
    let mut w = height_sensing_world(19);
    bencher.bench_local(|| {
        let pose = w.next_pose();
        lidar(&pose, &w.edges, 180, 25.0, &mut w.scratch, &mut w.scan);
        let seen = detect(
            &pose,
            &w.humans,
            &w.cfg,
            &w.edges,
            &mut w.scratch,
            &mut w.mask,
        );
        divan::black_box((seen, w.scan[0]))
    });
}

/// The same load through `sensing::sense`, which casts the obstacles once for the lidar and
/// the occlusion fan (HEIGHT's are the same 180 rays).
#[divan::bench(sample_count = 100, sample_size = 100)]
fn height_sensing_shared_fan_8_humans(bencher: divan::Bencher) {
    use herd_sim::sensing::sense;
    let mut w = height_sensing_world(19);
    bencher.bench_local(|| {
        let pose = w.next_pose();
        let seen = sense(
            &pose,
            &w.humans,
            &w.cfg,
            &w.edges,
            &mut w.scratch,
            &mut w.mask,
            &mut w.scan,
        );
        divan::black_box((seen, w.scan[0]))
    });
}

/// The HEIGHT sensing benches' world and buffers.
struct HeightSensing {
    edges: herd_sim::sensing::Edges,
    humans: Vec<herd_sim::state::ObservableState>,
    /// The robot poses the benches cycle over.
    poses: Vec<herd_sim::sensing::Pose>,
    cfg: herd_sim::sensing::SensorConfig,
    scratch: herd_sim::sensing::Scratch,
    mask: Vec<bool>,
    scan: Vec<f64>,
    /// Calls of [`HeightSensing::next_pose`] so far.
    calls: usize,
}

impl HeightSensing {
    /// The next robot pose, cycling over `poses`.
    fn next_pose(&mut self) -> herd_sim::sensing::Pose {
        let pose = self.poses[self.calls % self.poses.len()];
        self.calls += 1;
        pose
    }
}

/// The world of [`height_sensing_lidar_and_occlusion_8_humans`]: obstacles, 8 humans
/// (r 0.25) and 64 robot poses (r 0.2), all outside the boxes; HEIGHT's sensor config and
/// empty buffers.
fn height_sensing_world(seed: u64) -> HeightSensing {
    use herd_sim::policy::mix;
    use herd_sim::sensing::{Edges, Obstacle, Pose, SensorConfig};
    use herd_sim::state::ObservableState;
    let mut s = seed;
    let mut u = move |lo: f64, hi: f64| {
        s = mix(s, 0x5e45);
        lo + (hi - lo) * ((s >> 11) as f64 / (1u64 << 53) as f64)
    };
    let mut boxes: Vec<[f64; 4]> = Vec::new();
    while boxes.len() < 10 {
        let (x, y) = (u(-5.5, 3.5), u(-5.5, 3.5));
        let b = [x, y, x + u(0.5, 1.5), y + u(0.5, 1.5)];
        let apart = |c: &[f64; 4]| {
            b[0] > c[2] + 1.0 || c[0] > b[2] + 1.0 || b[1] > c[3] + 1.0 || c[1] > b[3] + 1.0
        };
        if boxes.iter().all(apart) {
            boxes.push(b);
        }
    }
    let free = |x: f64, y: f64, r: f64| {
        boxes
            .iter()
            .all(|b| x < b[0] - r || x > b[2] + r || y < b[1] - r || y > b[3] + r)
    };
    let mut spots = Vec::new();
    while spots.len() < 72 {
        let (x, y) = (u(-5.5, 5.5), u(-5.5, 5.5));
        if free(x, y, 0.3) {
            spots.push((x, y, u(0.0, std::f64::consts::TAU)));
        }
    }
    let humans = spots[..8]
        .iter()
        .map(|&(px, py, _)| ObservableState {
            px,
            py,
            vx: 0.0,
            vy: 0.0,
            radius: 0.25,
        })
        .collect();
    let poses = spots[8..]
        .iter()
        .map(|&(px, py, theta)| Pose {
            px,
            py,
            theta,
            radius: 0.2,
        })
        .collect();
    let mut obstacles = vec![
        Obstacle::polygon(
            "wall",
            &[[-6.0, -6.0], [-6.0, 6.0], [6.0, 6.0], [6.0, -6.0]],
        )
        .unwrap(),
    ];
    for (k, b) in boxes.iter().enumerate() {
        obstacles.push(Obstacle::aabb(&format!("box{k}"), [b[0], b[1]], [b[2], b[3]]).unwrap());
    }
    HeightSensing {
        edges: Edges::new(&obstacles),
        humans,
        poses,
        cfg: SensorConfig::height(),
        scratch: Default::default(),
        mask: Vec::new(),
        scan: Vec::new(),
        calls: 0,
    }
}
