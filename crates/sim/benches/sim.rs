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
