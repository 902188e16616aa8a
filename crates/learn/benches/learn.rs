//! One-core timings of the learning hot paths. Run: `cargo bench -p herd-learn`.
//! Anchors (`shared/anchors/crowdnav-speed.md`): CrowdNav takes 7.2 ms per greedy decision
//! (9 actions × 5 humans), 1.03–1.07 s per RL training episode (0.33 s acting, 0.7 s
//! training), and ~150 s for 500 SARL test episodes.

use herd_learn::trainer::rollout;
use herd_learn::{Encoder, EpsilonGreedy, LookaheadPolicy, PolicyConfig, ReplayMemory, Rotate};
use herd_nn::{Sarl, SarlConfig, Sgd, Workspace};
use herd_sim::{CrowdEnv, EnvConfig, Kinematics, Phase, RobotPolicy, run_episode};
use rand::{RngExt, SeedableRng};

fn main() {
    divan::main();
}

const ROTATE: Rotate = Rotate {
    kinematics: Kinematics::Holonomic,
};

fn policy() -> LookaheadPolicy {
    LookaheadPolicy::new(
        Box::new(Sarl::new(&SarlConfig::default(), 3)),
        Box::new(ROTATE),
        PolicyConfig::default(),
    )
}

/// One greedy decision: 9 candidate next states × 5 humans, one batched forward pass.
#[divan::bench]
fn decision_9_actions_5_humans(bencher: divan::Bencher) {
    let mut env = CrowdEnv::new(EnvConfig::default());
    env.reset(Phase::Test, 0).unwrap();
    let mut p = policy();
    bencher.bench_local(|| divan::black_box(p.act(&mut env)));
}

/// The acting half of an RL training episode (ε = 0.3, up to 97 steps).
#[divan::bench(sample_count = 30)]
fn training_episode_acting(bencher: divan::Bencher) {
    let mut env = CrowdEnv::new(EnvConfig::default());
    let mut p = policy();
    let mut explorer = EpsilonGreedy::new(&mut p, 0.3, 0);
    let mut case = 0;
    bencher.bench_local(|| {
        case += 1;
        divan::black_box(rollout(&mut env, &mut explorer, case).unwrap().0.steps())
    });
}

/// The learning half of an RL training episode: 100 batches of 100 × 5 humans, each a
/// target-network forward for the TD targets plus a train step. This is the cost without the
/// trainer's `TargetCache`, which evaluates each memory slot once per target copy instead of
/// once per draw; the trainer's `timing.csv` gives the cost with it.
#[divan::bench(sample_count = 10)]
fn training_episode_100_batches(bencher: divan::Bencher) {
    let mut env = CrowdEnv::new(EnvConfig::default());
    let mut orca = herd_sim::OrcaPolicy::new(0.15);
    let mut memory = ReplayMemory::new(100_000, 5, 13);
    for case in 0..100 {
        let (tr, _) = rollout(&mut env, &mut orca, case).unwrap();
        let mut rows = Vec::new();
        for t in 0..=tr.steps() {
            ROTATE.encode(&tr.robots[t], tr.goal, tr.humans_at(t), &mut rows);
        }
        let n = 5 * 13;
        for t in 0..tr.steps() {
            memory.push(
                &rows[t * n..(t + 1) * n],
                &rows[(t + 1) * n..(t + 2) * n],
                tr.rewards[t] as f32,
                t + 1 == tr.steps(),
                0.0,
            );
        }
    }
    let mut model = Sarl::new(&SarlConfig::default(), 1);
    let target = model.clone();
    let mut opt = Sgd::new(0.001, 0.9);
    let mut ws = Workspace::new();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let (mut x, mut next, mut y, mut v) = (Vec::new(), Vec::new(), vec![0.0; 100], vec![0.0; 100]);
    bencher.bench_local(|| {
        for _ in 0..100 {
            x.clear();
            next.clear();
            let idx: Vec<usize> = (0..100)
                .map(|_| rng.random_range(0..memory.len()))
                .collect();
            for &i in &idx {
                x.extend_from_slice(memory.state(i));
                next.extend_from_slice(memory.next_state(i));
            }
            target.forward(&next, 100, 5, &mut ws, &mut v);
            for (k, &i) in idx.iter().enumerate() {
                y[k] = memory.reward(i) + if memory.done(i) { 0.0 } else { 0.974 * v[k] };
            }
            divan::black_box(model.train_step(&x, 100, 5, &y, &mut opt, &mut ws));
        }
    });
}

/// The whole test set with a SARL robot (the final test of every run).
#[divan::bench(sample_count = 3)]
fn test_500_episodes_sarl(bencher: divan::Bencher) {
    let mut p = policy();
    bencher.bench_local(|| {
        let mut env = CrowdEnv::new(EnvConfig::default());
        (0..500)
            .map(|k| {
                run_episode(&mut env, &mut p, Phase::Test, k, false)
                    .unwrap()
                    .0
                    .steps
            })
            .sum::<u64>()
    });
    let _ = p.name();
}
