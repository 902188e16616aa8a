//! Wall clock of HEIGHT's actor-critic (`ppo::HeightNet`), full sizes, one thread: one
//! forward + backward over one PPO minibatch of whole sequences, and one rollout step
//! (forward only, one step of every world).
//!
//! `cargo run --release -p herd-learn --example height_speed -- [STEPS] [BATCH] [ENVS] [REPS]`
//! (defaults 30 × 14 sequences — PROTOCOLS.md's HEIGHT minibatch: 28 envs × 30 steps in 2
//! minibatches — a rollout step of 28 worlds, and 5 repetitions after one warm-up).

use herd_learn::ppo::{HeightConfig, HeightNet, PolicyNet};
use herd_nn::layers::Params;
use std::time::Instant;

fn arg(k: usize, default: usize) -> usize {
    std::env::args()
        .nth(k)
        .map_or(default, |a| a.parse().expect("a positive integer"))
}

/// Observations with about half the humans detected and lidar ranges of 0–5 m.
fn observations(net: &HeightNet, rows: usize) -> Vec<f32> {
    let (od, n) = (net.obs_dim(), net.config().humans);
    let mut obs: Vec<f32> = (0..rows * od)
        .map(|k| ((k * 7919) % 200) as f32 / 100.0 - 1.0)
        .collect();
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

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let (steps, batch, envs, reps) = (arg(1, 30), arg(2, 14), arg(3, 28), arg(4, 5));
    let mut net = HeightNet::new(&HeightConfig::default(), 9, 0);
    let rows = steps * batch;
    let obs = observations(&net, rows);
    let starts: Vec<bool> = (0..rows).map(|r| r % 97 == 0).collect();
    let (d_head, d_value) = (vec![0.01f32; rows * 9], vec![0.01f32; rows]);
    let (mut fw, mut bw) = (Vec::new(), Vec::new());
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
            fw.push((t1 - t0).as_secs_f64());
            bw.push((t2 - t1).as_secs_f64());
        }
    }
    let step_obs = observations(&net, envs);
    let mut state = vec![0.0f32; envs * net.state_dim()];
    let mut act = Vec::new();
    for rep in 0..=reps * 4 {
        let t0 = Instant::now();
        let out = net.forward(&step_obs, 1, envs, &mut state, &[]);
        if rep > 0 {
            act.push(t0.elapsed().as_secs_f64());
        }
        assert!(out.head.iter().all(|v| v.is_finite()));
    }
    let (f, b) = (median(fw), median(bw));
    println!(
        "HeightNet {steps} steps × {batch} sequences: forward {:.1} ms, backward {:.1} ms, \
         total {:.1} ms (median of {reps}); rollout step of {envs} worlds: forward {:.2} ms \
         (median of {})",
        f * 1e3,
        b * 1e3,
        (f + b) * 1e3,
        median(act) * 1e3,
        reps * 4
    );
}
