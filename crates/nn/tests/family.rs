//! The whole family behind the `ValueNet` seam: SARL, OM-SARL (SARL with 61-feature
//! rows), CADRL, LSTM-RL. Parameter counts, OM-SARL's training and checkpoints, and an
//! allocation-free hot path (this binary counts its heap allocations per thread).

mod common;

use common::*;
use herd_nn::{
    Cadrl, CadrlConfig, LstmRl, LstmRlConfig, Sarl, SarlConfig, Sgd, ValueNet, Workspace,
};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    static ALLOCS: Cell<usize> = const { Cell::new(0) };
}

fn count() {
    let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
}

// SAFETY: forwards to `System`, only counting.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static COUNTING: Counting = Counting;

fn allocations() -> usize {
    ALLOCS.with(|c| c.get())
}

fn om_sarl() -> SarlConfig {
    SarlConfig {
        input_dim: 61,
        ..SarlConfig::default()
    }
}

fn family() -> Vec<Box<dyn ValueNet>> {
    vec![
        Box::new(Sarl::new(&SarlConfig::default(), 1)),
        Box::new(Sarl::new(&om_sarl(), 1)),
        Box::new(Cadrl::new(&CadrlConfig::default(), 1)),
        Box::new(LstmRl::new(&LstmRlConfig::default(), 1)),
    ]
}

#[test]
fn parameter_counts_match_crowdnav() {
    let counts: Vec<(&str, usize, usize)> = family()
        .iter()
        .map(|n| (n.kind(), n.row_dim(), n.num_params()))
        .collect();
    assert_eq!(
        counts,
        [
            ("sarl", 13, 96_502),
            ("sarl", 61, 103_702),
            ("cadrl", 13, 27_401),
            ("lstm_rl", 13, 46_851),
        ]
    );
    for net in family() {
        let total: usize = tensors(net.as_ref()).iter().map(|(_, _, v)| v.len()).sum();
        assert_eq!(total, net.num_params(), "{}", net.kind());
    }
    assert_eq!(om_sarl().num_params(), 103_702);
    let om = Sarl::new(&om_sarl(), 0);
    assert_eq!(om.tensor_shape("mlp1.0.weight"), Some(vec![150, 61]));
}

#[test]
fn om_sarl_trains_round_trips_and_is_batch_independent() {
    let mut m = Sarl::new(&om_sarl(), 21);
    let (b, n) = (16, 5);
    let x = batch(b, n, 61, 22);
    let y = targets(b, 23);
    let mut opt = Sgd::new(0.01, 0.9);
    let mut ws = Workspace::new();
    let first = m.train_step(&x, b, n, &y, &mut opt, &mut ws);
    let mut last = first;
    for _ in 0..100 {
        last = m.train_step(&x, b, n, &y, &mut opt, &mut ws);
    }
    assert!(last < 0.5 * first, "loss {first} -> {last}");
    let m2 = Sarl::from_bytes(&m.to_bytes(), "mem").unwrap();
    assert_eq!(m2.to_bytes(), m.to_bytes());
    assert_eq!(m2.config(), &om_sarl());
    // Inferred from the shapes too.
    let plain = Sarl::from_bytes(&plain_file(&tensors(&m)), "plain").unwrap();
    assert_eq!(plain, m);
    assert_batch_independent(&m, &batch(100, 5, 61, 24), 100, 5);
}

/// After one warm-up call of each shape, forward passes and train steps allocate nothing.
#[test]
fn hot_path_is_allocation_free() {
    let before = allocations();
    drop(std::hint::black_box(vec![0u8; 10]));
    assert_eq!(allocations() - before, 1, "the counter counts");
    for mut net in family() {
        let d = net.row_dim();
        let mut ws = Workspace::new();
        let mut opt = Sgd::new(1e-3, 0.9);
        let (xd, xt) = (batch(81, 5, d, 1), batch(100, 5, d, 2));
        let y = targets(100, 3);
        let mut out = vec![0.0; 100];
        net.forward(&xd, 81, 5, &mut ws, &mut out[..81]);
        net.train_step(&xt, 100, 5, &y, &mut opt, &mut ws);
        let before = allocations();
        for _ in 0..3 {
            net.forward(&xd, 81, 5, &mut ws, &mut out[..81]);
            net.forward(&xt[..9 * 5 * d], 9, 5, &mut ws, &mut out[..9]);
            net.train_step(&xt, 100, 5, &y, &mut opt, &mut ws);
            net.train_step(&xt[..20 * 5 * d], 20, 5, &y[..20], &mut opt, &mut ws);
        }
        assert_eq!(allocations() - before, 0, "{} allocates", net.kind());
    }
}

/// One workspace serves every network at once; each keeps its own scratch.
#[test]
fn one_workspace_for_the_whole_family() {
    let nets = family();
    let mut shared = Workspace::new();
    for round in 0..2 {
        for net in &nets {
            let d = net.row_dim();
            let x = batch(7, 3 + round, d, 5);
            let mut a = vec![0.0; 7];
            let mut b = vec![0.0; 7];
            net.forward(&x, 7, 3 + round, &mut shared, &mut a);
            net.forward(&x, 7, 3 + round, &mut Workspace::new(), &mut b);
            assert_eq!(a, b, "{}", net.kind());
        }
    }
}
