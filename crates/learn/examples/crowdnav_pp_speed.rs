//! Wall clock of CrowdNav++'s actor-critic (`ppo::CrowdnavPp`), one thread: one forward +
//! backward over one PPO minibatch of whole sequences, and one rollout step (a forward of
//! one observation per env, carrying the state).
//!
//! `cargo run --release -p herd-learn --example crowdnav_pp_speed -- [STEPS] [BATCH] [ENVS] [HUMANS] [REPS]`
//! (defaults 30 × 8 sequences and 16 envs, 20 humans — PROTOCOLS.md's CrowdNav++: 16 envs ×
//! 30 steps in 2 minibatches — and 5 repetitions after one warm-up), full CrowdNav++ sizes.

mod common;

use common::{arg, time_minibatch, time_rollout_step, wave};
use herd_learn::ppo::{CrowdnavPp, CrowdnavPpConfig, PolicyNet};

/// Observations of `rows` rows: arbitrary values, each row's mask detecting `k % (N + 1)`
/// humans (none to all).
fn observations(net: &CrowdnavPp, rows: usize) -> Vec<f32> {
    let (od, n) = (net.obs_dim(), net.config().humans);
    let mut obs = wave(rows * od);
    for (r, row) in obs.chunks_mut(od).enumerate() {
        for (j, m) in row[od - n..].iter_mut().enumerate() {
            *m = if j < r % (n + 1) { 1.0 } else { 0.0 };
        }
    }
    obs
}

fn main() {
    let (steps, batch, envs) = (arg(1, 30), arg(2, 8), arg(3, 16));
    let (humans, reps) = (arg(4, 20), arg(5, 5));
    let cfg = CrowdnavPpConfig {
        humans,
        ..CrowdnavPpConfig::default()
    };
    let mut net = CrowdnavPp::new(&cfg, 2, 0);
    let obs = observations(&net, steps * batch);
    let (f, b) = time_minibatch(&mut net, &obs, (steps, batch), reps);
    println!(
        "CrowdnavPp {steps} steps × {batch} sequences, {humans} humans: forward {:.1} ms, \
         backward {:.1} ms, total {:.1} ms (medians of {reps})",
        f * 1e3,
        b * 1e3,
        (f + b) * 1e3
    );
    let step_obs = observations(&net, envs);
    let step = time_rollout_step(&mut net, &step_obs, reps * 4);
    println!(
        "CrowdnavPp rollout step of {envs} envs: forward {:.2} ms (median of {})",
        step * 1e3,
        reps * 4
    );
}
