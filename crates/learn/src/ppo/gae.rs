//! GAE(λ) over a rollout of `n_envs` worlds × `n_steps` steps, without time-limit
//! bootstrapping: an episode that ends, by any event (a timeout included), ends the sum.

/// Advantages and returns of a rollout. Slices are step-major: row `t·n_envs + i` is world
/// `i` at step `t`. `done[t·n + i]` says world `i`'s episode ended at step `t` (the next row
/// of world `i` is a new episode's first); `last_value[i]` is `V` of world `i`'s observation
/// after the last step. Returns `(A, R = A + V)`.
///
/// ```text
/// δ_t = r_t + γ (1 − d_t) V_{t+1} − V_t
/// A_t = δ_t + γ λ (1 − d_t) A_{t+1}      (A_T = 0, V_T = last_value)
/// ```
pub fn gae(
    rewards: &[f32],
    values: &[f32],
    done: &[bool],
    last_value: &[f32],
    gamma: f32,
    lambda: f32,
) -> (Vec<f32>, Vec<f32>) {
    let n = last_value.len();
    assert!(n > 0, "gae: no worlds");
    assert_eq!(rewards.len(), values.len(), "gae: values length");
    assert_eq!(rewards.len(), done.len(), "gae: done length");
    assert_eq!(
        rewards.len() % n,
        0,
        "gae: rows not a multiple of the worlds"
    );
    let steps = rewards.len() / n;
    let mut adv = vec![0.0f32; rewards.len()];
    for (i, &last) in last_value.iter().enumerate() {
        let mut next_value = last;
        let mut next_adv = 0.0f32;
        for t in (0..steps).rev() {
            let k = t * n + i;
            let keep = if done[k] { 0.0 } else { 1.0 };
            let delta = rewards[k] + gamma * keep * next_value - values[k];
            next_adv = delta + gamma * lambda * keep * next_adv;
            adv[k] = next_adv;
            next_value = values[k];
        }
    }
    let ret = adv.iter().zip(values).map(|(a, v)| a + v).collect();
    (adv, ret)
}

/// `(A − mean A) / (std A + 1e-5)` over the whole update (std with n − 1, as
/// `torch.std`); a single row is only centred.
pub fn normalise(adv: &[f32]) -> Vec<f32> {
    let n = adv.len();
    if n == 0 {
        return Vec::new();
    }
    let mean = adv.iter().map(|&a| a as f64).sum::<f64>() / n as f64;
    let var = if n > 1 {
        adv.iter().map(|&a| (a as f64 - mean).powi(2)).sum::<f64>() / (n - 1) as f64
    } else {
        0.0
    };
    let scale = 1.0 / (var.sqrt() + 1e-5);
    adv.iter()
        .map(|&a| ((a as f64 - mean) * scale) as f32)
        .collect()
}
