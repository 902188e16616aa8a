//! Wall clock of one forward + backward of DS-RNN's actor-critic (`ppo::DsRnn`) over one
//! PPO minibatch of whole sequences, one thread.
//!
//! `cargo run --release -p herd-learn --example dsrnn_speed -- [STEPS] [BATCH] [HUMANS] [REPS]`
//! (defaults 30 × 6 sequences, 5 humans — PROTOCOLS.md's DS-RNN minibatch: 12 envs × 30
//! steps in 2 minibatches — and 5 repetitions after one warm-up), full DS-RNN sizes.

use herd_learn::ppo::{DsRnn, DsRnnConfig, PolicyNet};
use herd_nn::layers::Params;
use std::time::Instant;

fn arg(k: usize, default: usize) -> usize {
    std::env::args()
        .nth(k)
        .map_or(default, |a| a.parse().expect("a positive integer"))
}

fn main() {
    let (steps, batch, humans, reps) = (arg(1, 30), arg(2, 6), arg(3, 5), arg(4, 5));
    let cfg = DsRnnConfig {
        humans,
        ..DsRnnConfig::default()
    };
    let mut net = DsRnn::new(&cfg, 2, 0);
    let rows = steps * batch;
    let obs: Vec<f32> = (0..rows * net.obs_dim())
        .map(|k| ((k * 7919) % 200) as f32 / 100.0 - 1.0)
        .collect();
    let starts: Vec<bool> = (0..rows).map(|r| r % 97 == 0).collect();
    let (d_head, d_value) = (vec![0.01f32; rows * 2], vec![0.01f32; rows]);
    let mut times = Vec::new();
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
            times.push(((t1 - t0).as_secs_f64(), (t2 - t1).as_secs_f64()));
        }
    }
    times.sort_by(|a, b| (a.0 + a.1).total_cmp(&(b.0 + b.1)));
    let (f, b) = times[times.len() / 2];
    println!(
        "DsRnn {steps} steps × {batch} sequences, {humans} humans: forward {:.1} ms, \
         backward {:.1} ms, total {:.1} ms (median of {reps})",
        f * 1e3,
        b * 1e3,
        (f + b) * 1e3
    );
}
