//! `GruCell::forward_seq` / `backward_seq` (the input side and the weight gradients as one
//! GEMM over every step's rows) against `GruCell::forward` / `backward` step by step, bit
//! for bit, on every kernel path; with state resets inside the sequence, gradients already
//! accumulated before the call, and input widths that are and are not multiples of 16.

mod common;

use common::Lcg;
use herd_nn::kernel::{KernelPath, on_path, supported};
use herd_nn::layers::{GruCell, Params};

fn rand_vec(r: &mut Lcg, n: usize, lo: f32, hi: f32) -> Vec<f32> {
    (0..n).map(|_| r.range(lo, hi)).collect()
}

/// Zeroes row block `b` (width `w`) of `h` where `3` divides `t + b` (a reset pattern).
fn reset_rows(t: usize, h: &mut [f32], w: usize) {
    for (b, row) in h.chunks_mut(w).enumerate() {
        if (t + b).is_multiple_of(3) {
            row.fill(0.0);
        }
    }
}

/// Sizes of one case: `(input, hidden, batch, steps)`.
type Case = (usize, usize, usize, usize);

/// Every bit of the outputs, `∂L/∂x` and the gradients, after two passes (so the second
/// accumulates onto the first's gradients), step by step (`seq = false`) or by sequence.
fn run(seq: bool, (inp, hd, batch, steps): Case) -> Vec<u32> {
    let mut r = Lcg(11);
    let mut gru = GruCell::new(inp, hd, 3);
    let mut bits = Vec::new();
    for _pass in 0..2 {
        let x = rand_vec(&mut r, steps * batch * inp, -2.0, 2.0);
        let dy = rand_vec(&mut r, steps * batch * hd, -1.0, 1.0);
        let mut h = rand_vec(&mut r, batch * hd, -1.0, 1.0);
        let (ys, dx) = if seq {
            let (ys, caches) = gru.forward_seq(&x, &mut h, steps, |t, h| reset_rows(t, h, hd));
            let dx = gru.backward_seq(&caches, &dy, |t, dh| reset_rows(t, dh, hd));
            (ys, dx)
        } else {
            let (mut ys, mut caches) = (Vec::new(), Vec::new());
            for t in 0..steps {
                reset_rows(t, &mut h, hd);
                let xt = &x[t * batch * inp..(t + 1) * batch * inp];
                let (hn, c) = gru.forward(xt, &h, batch);
                ys.extend_from_slice(&hn);
                h = hn;
                caches.push(c);
            }
            let mut dx = vec![0.0f32; x.len()];
            let mut carry = vec![0.0f32; batch * hd];
            for t in (0..steps).rev() {
                for (c, &d) in carry.iter_mut().zip(&dy[t * batch * hd..]) {
                    *c += d;
                }
                let (dxt, mut dh) = gru.backward(&caches[t], &carry);
                dx[t * batch * inp..(t + 1) * batch * inp].copy_from_slice(&dxt);
                reset_rows(t, &mut dh, hd);
                carry = dh;
            }
            (ys, dx)
        };
        bits.extend(ys.iter().chain(&dx).chain(&h).map(|v| v.to_bits()));
    }
    for p in gru.params_and_grads() {
        bits.extend(p.grad.iter().map(|v| v.to_bits()));
    }
    bits
}

const CASES: [Case; 4] = [
    (64, 48, 6, 7),
    (13, 17, 5, 4),
    (24, 16, 1, 9),
    (16, 32, 3, 1),
];

#[test]
fn a_sequence_gives_the_bits_of_its_steps_on_every_kernel_path() {
    for case in CASES {
        let (want, n) = on_path(KernelPath::Scalar, || run(false, case));
        assert!(n > 0, "no kernel call on the scalar path");
        for path in [KernelPath::Scalar, KernelPath::Avx2Fma, KernelPath::Avx512] {
            if !supported(path) {
                eprintln!("{path:?} not supported here: skipped");
                continue;
            }
            let (steps, _) = on_path(path, || run(false, case));
            assert_eq!(
                steps, want,
                "{path:?}: step by step differs from scalar, {case:?}"
            );
            let (got, n) = on_path(path, || run(true, case));
            assert!(n > 0, "no kernel call on {path:?}");
            assert_eq!(
                got, want,
                "{path:?}: forward_seq/backward_seq differ, {case:?}"
            );
        }
    }
}
