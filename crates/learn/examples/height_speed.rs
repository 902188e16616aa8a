//! Wall clock of HEIGHT's actor-critic (`ppo::HeightNet`), full sizes, one thread: one
//! forward + backward over one PPO minibatch of whole sequences, and one rollout step
//! (forward only, one step of every world).
//!
//! `cargo run --release -p herd-learn --example height_speed -- [STEPS] [BATCH] [ENVS] [REPS]`
//! (defaults 30 × 14 sequences — PROTOCOLS.md's HEIGHT minibatch: 28 envs × 30 steps in 2
//! minibatches — a rollout step of 28 worlds, and 5 repetitions after one warm-up).

mod common;

use common::{arg, time_minibatch, time_rollout_step, wave};
use herd_learn::ppo::{HeightConfig, HeightNet, PolicyNet};

/// Observations with about half the humans detected and lidar ranges of 0–5 m.
fn observations(net: &HeightNet, rows: usize) -> Vec<f32> {
    let (od, n) = (net.obs_dim(), net.config().humans);
    let mut obs = wave(rows * od);
    for (r, row) in obs.chunks_mut(od).enumerate() {
        for (j, m) in row[5 + 4 * n..5 + 5 * n].iter_mut().enumerate() {
            *m = if j < (r % n) + 1 { 1.0 } else { 0.0 };
        }
        for l in &mut row[5 + 5 * n..] {
            *l = (*l + 1.0) * 2.5;
        }
    }
    obs
}

fn main() {
    let (steps, batch, envs, reps) = (arg(1, 30), arg(2, 14), arg(3, 28), arg(4, 5));
    let mut net = HeightNet::new(&HeightConfig::default(), 9, 0);
    let obs = observations(&net, steps * batch);
    let (f, b) = time_minibatch(&mut net, &obs, (steps, batch), reps);
    let step_obs = observations(&net, envs);
    let step = time_rollout_step(&mut net, &step_obs, reps * 4);
    println!(
        "HeightNet {steps} steps × {batch} sequences: forward {:.1} ms, backward {:.1} ms, \
         total {:.1} ms (median of {reps}); rollout step of {envs} worlds: forward {:.2} ms \
         (median of {})",
        f * 1e3,
        b * 1e3,
        (f + b) * 1e3,
        step * 1e3,
        reps * 4
    );
}
