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
