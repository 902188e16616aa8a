//! Wall clock of one forward + backward of DS-RNN's actor-critic (`ppo::DsRnn`) over one
//! PPO minibatch of whole sequences, one thread.
//!
//! `cargo run --release -p herd-learn --example dsrnn_speed -- [STEPS] [BATCH] [HUMANS] [REPS]`
//! (defaults 30 × 6 sequences, 5 humans — PROTOCOLS.md's DS-RNN minibatch: 12 envs × 30
//! steps in 2 minibatches — and 5 repetitions after one warm-up), full DS-RNN sizes.

mod common;

use common::{arg, time_minibatch, wave};
use herd_learn::ppo::{DsRnn, DsRnnConfig, PolicyNet};

fn main() {
    let (steps, batch, humans, reps) = (arg(1, 30), arg(2, 6), arg(3, 5), arg(4, 5));
    let cfg = DsRnnConfig {
        humans,
        ..DsRnnConfig::default()
    };
    let mut net = DsRnn::new(&cfg, 2, 0);
    let obs = wave(steps * batch * net.obs_dim());
    let (f, b) = time_minibatch(&mut net, &obs, (steps, batch), reps);
    println!(
        "DsRnn {steps} steps × {batch} sequences, {humans} humans: forward {:.1} ms, \
         backward {:.1} ms, total {:.1} ms (medians of {reps})",
        f * 1e3,
        b * 1e3,
        (f + b) * 1e3
    );
}
