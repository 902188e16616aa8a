//! Single-threaded timings of every network of the family, side by side: SARL, OM-SARL
//! (SARL on 61-feature rows), CADRL, LSTM-RL. For each, one policy decision (forward over
//! CrowdNav's 81 candidate actions × 5 humans) and one train step (forward + backward +
//! SGD-momentum update, batch 100 × 5 humans).
//!
//! Run: `cargo bench -p herd-nn --bench family`. The throughput column counts FLOPs:
//! divan's `item/s` reads as FLOP/s (`Gitem/s` = GFLOP/s).
//!
//! # FLOP count
//!
//! Multiply-adds of the GEMMs the code runs, ×2, over the layers' true (unpadded) sizes;
//! element-wise work (biases, ReLU, softmax, gates, the mean and weighted sum) is not
//! counted. With `B` samples of `N` humans, `R = B·N` rows, `din` features per row, and a
//! layer `in→out` costing `in·out` multiply-adds per row it sees:
//!
//! * SARL / OM-SARL forward: per row mlp1, mlp2, attention (`attention.0` only its
//!   `e_i` half, `100·100`), per sample `attention.0`'s `e_m` half and mlp3. Backward:
//!   the weight gradients cost the forward again, the input gradients the forward
//!   less `mlp1.0` (`R·din·150`). Train step = 3 × forward − `R·din·150`.
//! * CADRL (`m = 27,050` per row): forward `R·m`. Train step: the forward, the `B` argmin
//!   rows again, their weight gradients and input gradients (less layer 0, `13·150`):
//!   `R·m + B·(3m − 1950)`.
//! * LSTM-RL (`G = 4H = 200`, mlp `m = 33,500` per sample): forward `R·(din + H)·G + B·m`
//!   (the `h_{t−1}` product runs at every step, `t = 0` included). Backward: mlp weight and
//!   input gradients `2·B·m`, `∂W_ih` `R·din·G`, `∂W_hh` `R·H·G`, and `∂h_{t−1}`
//!   `B·(N − 1)·G·H`.

use divan::Bencher;
use divan::counter::ItemsCount;
use herd_nn::{
    Cadrl, CadrlConfig, LstmRl, LstmRlConfig, Sarl, SarlConfig, Sgd, ValueNet, Workspace,
};

fn main() {
    divan::main();
}

const DECISION: (usize, usize) = (81, 5);
const TRAIN: (usize, usize) = (100, 5);

fn input(b: usize, n: usize, d: usize) -> Vec<f32> {
    let mut s = 12345u64;
    (0..b * n * d)
        .map(|_| {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 40) as f32 / (1u64 << 24) as f32) * 4.0 - 2.0
        })
        .collect()
}

fn macs(shapes: &[(usize, usize)]) -> u64 {
    shapes.iter().map(|&(i, o)| (i * o) as u64).sum()
}

/// SARL multiply-adds: (forward, train step).
fn sarl_macs(c: &SarlConfig, b: usize, n: usize) -> (u64, u64) {
    let sh = c.layer_shapes();
    let (r, b) = ((b * n) as u64, b as u64);
    let half = (sh[4].0 / 2 * sh[4].1) as u64;
    let per_row = macs(&sh[0..4]) + half + macs(&sh[5..7]);
    let per_sample = half + macs(&sh[7..11]);
    let fwd = r * per_row + b * per_sample;
    (fwd, 3 * fwd - r * (sh[0].0 * sh[0].1) as u64)
}

fn cadrl_macs(c: &CadrlConfig, b: usize, n: usize) -> (u64, u64) {
    let sh = c.layer_shapes();
    let m = macs(&sh);
    let (r, b) = ((b * n) as u64, b as u64);
    (r * m, r * m + b * (3 * m - (sh[0].0 * sh[0].1) as u64))
}

fn lstm_rl_macs(c: &LstmRlConfig, b: usize, n: usize) -> (u64, u64) {
    let m = macs(&c.mlp_shapes());
    let (h, din) = (c.lstm_hidden_dim as u64, c.input_dim as u64);
    let g = 4 * h;
    let (r, bs, n) = ((b * n) as u64, b as u64, n as u64);
    let fwd = r * (din + h) * g + bs * m;
    let bwd = 2 * bs * m + r * din * g + r * h * g + bs * (n - 1) * g * h;
    (fwd, fwd + bwd)
}

fn decision(bencher: Bencher, net: Box<dyn ValueNet>, macs: u64) {
    let (b, n) = DECISION;
    let x = input(b, n, net.row_dim());
    let mut ws = Workspace::new();
    let mut out = vec![0.0; b];
    net.forward(&x, b, n, &mut ws, &mut out);
    bencher.counter(ItemsCount::new(2 * macs)).bench_local(|| {
        net.forward(divan::black_box(&x), b, n, &mut ws, &mut out);
        divan::black_box(&out);
    });
}

fn train_step(bencher: Bencher, mut net: Box<dyn ValueNet>, macs: u64) {
    let (b, n) = TRAIN;
    let x = input(b, n, net.row_dim());
    let y: Vec<f32> = (0..b).map(|i| (i as f32 * 0.01).sin()).collect();
    let mut opt = Sgd::new(1e-4, 0.9);
    let mut ws = Workspace::new();
    net.train_step(&x, b, n, &y, &mut opt, &mut ws);
    bencher.counter(ItemsCount::new(2 * macs)).bench_local(|| {
        divan::black_box(net.train_step(divan::black_box(&x), b, n, &y, &mut opt, &mut ws));
    });
}

fn om_sarl() -> SarlConfig {
    SarlConfig {
        input_dim: 61,
        ..SarlConfig::default()
    }
}

mod sarl {
    use super::*;

    /// 81 actions × 5 humans.
    #[divan::bench]
    fn decision_b81_n5(bencher: Bencher) {
        let c = SarlConfig::default();
        let (b, n) = DECISION;
        decision(bencher, Box::new(Sarl::new(&c, 1)), sarl_macs(&c, b, n).0);
    }

    /// Batch 100 × 5 humans.
    #[divan::bench]
    fn train_step_b100_n5(bencher: Bencher) {
        let c = SarlConfig::default();
        let (b, n) = TRAIN;
        train_step(bencher, Box::new(Sarl::new(&c, 1)), sarl_macs(&c, b, n).1);
    }
}

mod om_sarl {
    use super::*;

    /// 81 actions × 5 humans, 61-feature rows.
    #[divan::bench]
    fn decision_b81_n5(bencher: Bencher) {
        let c = om_sarl();
        let (b, n) = DECISION;
        decision(bencher, Box::new(Sarl::new(&c, 1)), sarl_macs(&c, b, n).0);
    }

    /// Batch 100 × 5 humans, 61-feature rows.
    #[divan::bench]
    fn train_step_b100_n5(bencher: Bencher) {
        let c = om_sarl();
        let (b, n) = TRAIN;
        train_step(bencher, Box::new(Sarl::new(&c, 1)), sarl_macs(&c, b, n).1);
    }
}

mod cadrl {
    use super::*;

    /// 81 actions × 5 humans.
    #[divan::bench]
    fn decision_b81_n5(bencher: Bencher) {
        let c = CadrlConfig::default();
        let (b, n) = DECISION;
        decision(bencher, Box::new(Cadrl::new(&c, 1)), cadrl_macs(&c, b, n).0);
    }

    /// Batch 100 × 5 humans.
    #[divan::bench]
    fn train_step_b100_n5(bencher: Bencher) {
        let c = CadrlConfig::default();
        let (b, n) = TRAIN;
        train_step(bencher, Box::new(Cadrl::new(&c, 1)), cadrl_macs(&c, b, n).1);
    }
}

mod lstm_rl {
    use super::*;

    /// 81 actions × 5 humans.
    #[divan::bench]
    fn decision_b81_n5(bencher: Bencher) {
        let c = LstmRlConfig::default();
        let (b, n) = DECISION;
        decision(
            bencher,
            Box::new(LstmRl::new(&c, 1)),
            lstm_rl_macs(&c, b, n).0,
        );
    }

    /// Batch 100 × 5 humans.
    #[divan::bench]
    fn train_step_b100_n5(bencher: Bencher) {
        let c = LstmRlConfig::default();
        let (b, n) = TRAIN;
        train_step(
            bencher,
            Box::new(LstmRl::new(&c, 1)),
            lstm_rl_macs(&c, b, n).1,
        );
    }
}
