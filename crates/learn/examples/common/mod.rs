//! What the recurrent networks' speed examples (`dsrnn_speed`, `crowdnav_pp_speed`,
//! `height_speed`) share: their arguments, arbitrary observations and the timing of one
//! PPO minibatch (forward + backward) and of one rollout step, one thread.
#![allow(dead_code)] // each example uses its own subset

use herd_learn::ppo::PolicyNet;
use std::time::Instant;

/// Positional argument `k` (1-based), `default` when absent.
pub fn arg(k: usize, default: usize) -> usize {
    std::env::args()
        .nth(k)
        .map_or(default, |a| a.parse().expect("a positive integer"))
}

/// `n` arbitrary values in [−1, 1).
pub fn wave(n: usize) -> Vec<f32> {
    (0..n)
        .map(|k| ((k * 7919) % 200) as f32 / 100.0 - 1.0)
        .collect()
}

pub fn median(mut t: Vec<f64>) -> f64 {
    t.sort_by(f64::total_cmp);
    t[t.len() / 2]
}

/// Medians (s) over `reps` repetitions after one warm-up of one forward and one backward
/// over `obs` (`steps × batch` rows, an episode starting every 97th row, zero initial
/// state, `∂L/∂outputs` all 0.01), gradients zeroed before each: `(forward, backward)`.
pub fn time_minibatch(
    net: &mut dyn PolicyNet,
    obs: &[f32],
    (steps, batch): (usize, usize),
    reps: usize,
) -> (f64, f64) {
    let rows = steps * batch;
    let starts: Vec<bool> = (0..rows).map(|r| r % 97 == 0).collect();
    let d_head = vec![0.01f32; rows * net.head_dim()];
    let d_value = vec![0.01f32; rows];
    let (mut fwd, mut bwd) = (Vec::new(), Vec::new());
    for rep in 0..=reps {
        let mut state = vec![0.0f32; batch * net.state_dim()];
        net.zero_grad();
        let t0 = Instant::now();
        let out = net.forward(obs, steps, batch, &mut state, &starts);
        let t1 = Instant::now();
        net.backward(&d_head, &d_value);
        let t2 = Instant::now();
        assert!(out.value.iter().all(|v| v.is_finite()));
        if rep > 0 {
            fwd.push((t1 - t0).as_secs_f64());
            bwd.push((t2 - t1).as_secs_f64());
        }
    }
    (median(fwd), median(bwd))
}

/// Median (s) over `reps` repetitions after one warm-up of one rollout step: a forward of
/// `obs` (one row per env), carrying the state.
pub fn time_rollout_step(net: &mut dyn PolicyNet, obs: &[f32], reps: usize) -> f64 {
    let envs = obs.len() / net.obs_dim();
    let mut state = vec![0.0f32; envs * net.state_dim()];
    let mut times = Vec::new();
    for rep in 0..=reps {
        let t0 = Instant::now();
        let out = net.forward(obs, 1, envs, &mut state, &[]);
        let t = t0.elapsed().as_secs_f64();
        assert!(out.head.iter().chain(&out.value).all(|v| v.is_finite()));
        if rep > 0 {
            times.push(t);
        }
    }
    median(times)
}
