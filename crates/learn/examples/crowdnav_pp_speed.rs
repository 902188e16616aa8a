//! Wall clock of CrowdNav++'s actor-critic (`ppo::CrowdnavPp`), one thread: one forward +
//! backward over one PPO minibatch of whole sequences, and one rollout step (a forward of
//! one observation per env, carrying the state).
//!
//! `cargo run --release -p herd-learn --example crowdnav_pp_speed -- [STEPS] [BATCH] [ENVS] [HUMANS] [REPS]`
//! (defaults 30 × 8 sequences and 16 envs, 20 humans — PROTOCOLS.md's CrowdNav++: 16 envs ×
//! 30 steps in 2 minibatches — and 5 repetitions after one warm-up), full CrowdNav++ sizes.

use herd_learn::ppo::{CrowdnavPp, CrowdnavPpConfig, PolicyNet};
use herd_nn::layers::Params;
use std::time::Instant;

fn arg(k: usize, default: usize) -> usize {
    std::env::args()
        .nth(k)
        .map_or(default, |a| a.parse().expect("a positive integer"))
}

/// Observations of `rows` rows: arbitrary values, each row's mask detecting `k % (N + 1)`
/// humans (none to all).
fn observations(net: &CrowdnavPp, rows: usize) -> Vec<f32> {
    let (od, n) = (net.obs_dim(), net.config().humans);
    let mut obs: Vec<f32> = (0..rows * od)
        .map(|k| ((k * 7919) % 200) as f32 / 100.0 - 1.0)
        .collect();
    for (r, row) in obs.chunks_mut(od).enumerate() {
        for (j, m) in row[od - n..].iter_mut().enumerate() {
            *m = if j < r % (n + 1) { 1.0 } else { 0.0 };
        }
    }
    obs
}

fn median(mut t: Vec<f64>) -> f64 {
    t.sort_by(f64::total_cmp);
    t[t.len() / 2]
}

fn main() {
    let (steps, batch, envs) = (arg(1, 30), arg(2, 8), arg(3, 16));
    let (humans, reps) = (arg(4, 20), arg(5, 5));
    let cfg = CrowdnavPpConfig {
        humans,
        ..CrowdnavPpConfig::default()
    };
    let mut net = CrowdnavPp::new(&cfg, 2, 0);
    let rows = steps * batch;
    let obs = observations(&net, rows);
    let starts: Vec<bool> = (0..rows).map(|r| r % 97 == 0).collect();
    let (d_head, d_value) = (vec![0.01f32; rows * 2], vec![0.01f32; rows]);
    let (mut fwd, mut bwd) = (Vec::new(), Vec::new());
    for rep in 0..=reps {
        let mut state = vec![0.0f32; batch * net.state_dim()];
        net.zero_grad();
        let t0 = Instant::now();
        let out = net.forward(&obs, steps, batch, &mut state, &starts);
        let t1 = Instant::now();
        net.backward(&d_head, &d_value);
        let t2 = Instant::now();
        assert!(out.value.iter().all(|v| v.is_finite()));
        if rep > 0 {
            fwd.push((t1 - t0).as_secs_f64());
            bwd.push((t2 - t1).as_secs_f64());
        }
    }
    let (f, b) = (median(fwd), median(bwd));
    println!(
        "CrowdnavPp {steps} steps × {batch} sequences, {humans} humans: forward {:.1} ms, \
         backward {:.1} ms, total {:.1} ms (medians of {reps})",
        f * 1e3,
        b * 1e3,
        (f + b) * 1e3
    );
    let step_obs = observations(&net, envs);
    let mut state = vec![0.0f32; envs * net.state_dim()];
    let mut times = Vec::new();
    for rep in 0..=reps * 4 {
        let t0 = Instant::now();
        let out = net.forward(&step_obs, 1, envs, &mut state, &[]);
        let t = t0.elapsed().as_secs_f64();
        assert!(out.value.iter().all(|v| v.is_finite()));
        if rep > 0 {
            times.push(t);
        }
    }
    println!(
        "CrowdnavPp rollout step of {envs} envs: forward {:.2} ms (median of {})",
        median(times) * 1e3,
        reps * 4
    );
}
