//! PySocialForce's extended social force model (`herd_sim::extended_sfm`): each force on
//! hand-worked numbers, the integration rule and its quirks, and the refusals of bad
//! scenarios. The 100-step comparison with pysocialforce itself is in
//! `crates/py/tests/test_crowd.py`.

use herd_sim::extended_sfm::{
    Agent, Crowd, PYSOCIALFORCE_DT, Params, check, desired_force, group_forces, obstacle_force,
    rollout_into, segment_points, social_force, step, velocity,
};

fn close(got: [f64; 2], want: [f64; 2], tol: f64) {
    for k in 0..2 {
        assert!(
            (got[k] - want[k]).abs() <= tol * (1.0 + want[k].abs()),
            "component {k}: got {got:?}, want {want:?}"
        );
    }
}

fn agent(pos: [f64; 2], vel: [f64; 2], goal: [f64; 2]) -> Agent {
    Agent::new(pos, vel, goal, 0.5, &Params::default())
}

#[test]
fn defaults_are_pysocialforce_default_config_as_its_lookups_resolve() {
    let p = Params::default();
    assert_eq!(PYSOCIALFORCE_DT, 0.4);
    assert_eq!(
        (p.relaxation_time, p.goal_threshold, p.desired_factor),
        (0.5, 0.2, 1.0)
    );
    assert_eq!(
        (
            p.social_factor,
            p.lambda_importance,
            p.gamma,
            p.n,
            p.n_prime
        ),
        (5.1, 2.0, 0.35, 2.0, 3.0)
    );
    assert_eq!(
        (
            p.obstacle_factor,
            p.obstacle_sigma,
            p.obstacle_threshold,
            p.agent_radius
        ),
        (10.0, 0.2, 3.0, 0.35)
    );
    assert_eq!(
        (p.coherence_factor, p.group_repulsion_factor, p.gaze_factor),
        (1.0, 1.0, 1.0)
    );
    assert_eq!(
        (
            p.group_repulsion_threshold,
            p.max_speed_multiplier,
            p.stop_radius
        ),
        (0.55, 1.3, 0.5)
    );
}

#[test]
fn desired_force_drives_toward_the_goal_at_max_speed_and_brakes_near_it() {
    // Speed 0.5 → v_max 0.65; ê = (0.6, 0.8): ((0.39, 0.52) − (0.5, 0)) / 0.5.
    let a = agent([0.0, 0.0], [0.5, 0.0], [3.0, 4.0]);
    close(desired_force(&a, &Params::default()), [-0.22, 1.04], 1e-12);
    // 0.1 m from the goal (≤ 0.2): −v/τ.
    let a = agent([0.0, 0.0], [0.5, -0.25], [0.1, 0.0]);
    close(desired_force(&a, &Params::default()), [-1.0, 0.5], 1e-12);
}

#[test]
fn social_force_of_a_pair_at_rest_pushes_straight_apart() {
    // d = 1, D = ê = (1, 0), θ = 0, B = 0.35: 5.1·exp(−1/0.35) along +x.
    let agents = [
        agent([1.0, 0.0], [0.0, 0.0], [5.0, 0.0]),
        agent([0.0, 0.0], [0.0, 0.0], [-5.0, 0.0]),
    ];
    let p = Params::default();
    close(
        social_force(0, &agents, &p),
        [0.292_906_358_264_848_45, 0.0],
        1e-12,
    );
    close(
        social_force(1, &agents, &p),
        [-0.292_906_358_264_848_45, 0.0],
        1e-12,
    );
}

#[test]
fn social_force_bends_with_the_velocity_difference() {
    // v_j − v_i = (0, 0.5): D = 2·(0, 0.5) + (1, 0) = (1, 1), t = (1, 1)/√2, θ = π/4,
    // B = 0.35√2; along = exp(−d/B − (3Bθ)²) = 0.034031798,
    // side = −exp(−d/B − (2Bθ)²) = −0.072452916; 5.1·(along·t + side·(−t_y, t_x)).
    let agents = [
        agent([1.0, 0.0], [0.0, 0.0], [5.0, 0.0]),
        agent([0.0, 0.0], [0.0, 0.5], [0.0, 5.0]),
    ];
    close(
        social_force(0, &agents, &Params::default()),
        [0.384_009_925_456_527_7, -0.138_555_948_432_620_76],
        1e-12,
    );
}

#[test]
fn social_force_angle_is_not_wrapped() {
    // ê = (−1, 0) (angle π), D = 2·(0, −0.1) + (−1, 0) = (−1, −0.2) (angle −π + 0.197):
    // θ = −2π + 0.197 unwrapped, which nearly kills both terms; wrapped (θ = 0.197) it
    // would be (−0.350, 0.240).
    let agents = [
        agent([0.0, 0.0], [0.0, 0.1], [0.0, 5.0]),
        agent([1.0, 0.0], [0.0, 0.0], [5.0, 0.0]),
    ];
    close(
        social_force(0, &agents, &Params::default()),
        [3.859_015_383_235_41e-10, -1.929_507_692_187_046_2e-9],
        1e-9,
    );
}

#[test]
fn segments_are_sampled_as_numpy_linspace_of_int_ten_times_length_points() {
    let pts: Vec<[f64; 2]> = segment_points([0.0, 1.0, 2.0, 2.0], 10.0).collect();
    assert_eq!(pts.len(), 10);
    for (k, q) in pts.iter().enumerate() {
        let want = if k == 9 { 1.0 } else { k as f64 * (1.0 / 9.0) };
        assert_eq!(*q, [want, 2.0], "point {k}");
    }
    // 0.15 m: int(1.5) = 1 point, the start; 0.05 m: none.
    let one: Vec<[f64; 2]> = segment_points([0.3, 0.3, 0.0, 0.15], 10.0).collect();
    assert_eq!(one, vec![[0.3, 0.0]]);
    assert_eq!(segment_points([0.0, 0.05, 0.0, 0.0], 10.0).count(), 0);
}

#[test]
fn obstacle_force_decays_from_the_agents_edge_and_stops_at_the_threshold() {
    let p = Params::default();
    // One sample at (0, 0); agent 1 m above: dist = 1 − 0.35, 10·exp(−0.65/0.2) along +y.
    let seg = [[0.0, 0.15, 0.0, 0.0]];
    let a = agent([0.0, 1.0], [0.1, 0.0], [5.0, 1.0]);
    close(
        obstacle_force(&a, &seg, &p),
        [0.0, 0.387_742_078_317_220_1],
        1e-12,
    );
    // dist 3.34 < 3.35 counts, 3.36 does not.
    let near = agent([0.0, 3.69], [0.1, 0.0], [5.0, 1.0]);
    close(
        obstacle_force(&near, &seg, &p),
        [0.0, 10.0 * (-(3.69 - 0.35) / 0.2f64).exp()],
        1e-12,
    );
    let far = agent([0.0, 3.71], [0.1, 0.0], [5.0, 1.0]);
    assert_eq!(obstacle_force(&far, &seg, &p), [0.0, 0.0]);
}

#[test]
fn group_coherence_repulsion_and_gaze_on_hand_worked_groups() {
    let p = Params::default();
    // Coherence, pair 2 m apart: centre 1 m away, threshold 0.5; PySocialForce's norm of
    // c − p is always 0 (its `speeds` reads columns 2:4), so (tanh(0 − 0.5) + 1)/2 =
    // 0.2689414213699951 (1 − 0.7310585786300049), whatever the distance.
    let pair = [
        agent([0.0, 0.0], [0.1, 0.0], [10.0, 0.0]),
        agent([2.0, 0.0], [0.1, 0.0], [12.0, 0.0]),
    ];
    let [coh, rep, gaze] = group_forces(0, &pair, &[vec![0, 1]], &p);
    close(coh, [0.268_941_421_369_995_1, 0.0], 1e-12);
    let far_pair = [pair[0], agent([6.0, 0.0], [0.1, 0.0], [12.0, 0.0])];
    let [coh, _, _] = group_forces(0, &far_pair, &[vec![0, 1]], &p);
    close(coh, [3.0 * 0.268_941_421_369_995_1, 0.0], 1e-12);
    assert_eq!(rep, [0.0, 0.0]);
    // Gaze: the other member's centre is 2 m ahead, along the walking direction: 2·1/10.
    close(gaze, [0.2, 0.0], 1e-12);
    // Repulsion: p_i − p_j for members within 0.55 m (0.55 itself included).
    let close_pair = [
        agent([0.0, 0.0], [0.1, 0.0], [10.0, 0.0]),
        agent([0.5, 0.0], [0.1, 0.0], [10.0, 0.0]),
        agent([-0.55, 0.0], [0.1, 0.0], [10.0, 0.0]),
        agent([0.0, 0.6], [0.1, 0.0], [10.0, 0.0]),
    ];
    let [_, rep, _] = group_forces(0, &close_pair, &[vec![0, 1, 2, 3]], &p);
    close(rep, [0.05, 0.0], 1e-12);
    // Gaze off the walking direction: others' centre (1, 2), ‖r‖ = √5, ê·r̂ = 1/√5,
    // ‖g − p‖ = 10: 0.1 along ê.
    let trio = [
        agent([0.0, 0.0], [0.1, 0.0], [10.0, 0.0]),
        agent([0.0, 2.0], [0.1, 0.0], [10.0, 2.0]),
        agent([2.0, 2.0], [0.1, 0.0], [12.0, 2.0]),
    ];
    let [_, _, gaze] = group_forces(0, &trio, &[vec![0, 1, 2]], &p);
    close(gaze, [0.1, 0.0], 1e-12);
    // Not in any group: nothing.
    assert_eq!(
        group_forces(2, &trio, &[vec![0, 1]], &p),
        [[0.0, 0.0], [0.0, 0.0], [0.0, 0.0]]
    );
}

#[test]
fn velocity_is_capped_at_1_3_times_the_initial_speed_and_zero_near_the_goal() {
    let p = Params::default();
    let dt = PYSOCIALFORCE_DT;
    // Alone, far from its goal: v + 0.4·(ê·0.65 − v)/0.5 = (0.5, 0) + 0.4·(0.3, 0) = 0.62.
    let alone = [agent([0.0, 0.0], [0.5, 0.0], [10.0, 0.0])];
    close(velocity(0, &alone, &[], &[], &p, dt), [0.62, 0.0], 1e-12);
    // Facing backwards at speed 1: the force pulls toward +x but the cap is 1.3.
    let back = [agent([0.0, 0.0], [-1.0, 0.0], [10.0, 0.0])];
    // v + 0.4·((1.3, 0) − (−1, 0))/0.5 = (−1 + 1.84, 0) = (0.84, 0): under the cap.
    close(velocity(0, &back, &[], &[], &p, dt), [0.84, 0.0], 1e-12);
    let sideways = [agent([0.0, 0.0], [0.0, 1.0], [10.0, 0.0])];
    // (0, 1) + 0.4·((1.3, 0) − (0, 1))/0.5 = (1.04, 0.2), ‖·‖ = 1.059 < 1.3; a longer dt
    // (0.9) gives (2.34, −0.8), capped to 1.3.
    close(velocity(0, &sideways, &[], &[], &p, dt), [1.04, 0.2], 1e-12);
    let v = velocity(0, &sideways, &[], &[], &p, 0.9);
    assert!(
        ((v[0] * v[0] + v[1] * v[1]).sqrt() - 1.3).abs() < 1e-12,
        "{v:?}"
    );
    // Created at rest: v_max = 0, it never moves.
    let rest = [agent([0.0, 0.0], [0.0, 0.0], [10.0, 0.0])];
    assert_eq!(velocity(0, &rest, &[], &[], &p, dt), [0.0, 0.0]);
    // 0.45 m from the goal: stopped.
    let there = [agent([0.0, 0.0], [1.0, 0.0], [0.45, 0.0])];
    assert_eq!(velocity(0, &there, &[], &[], &p, dt), [0.0, 0.0]);
}

/// A scene with every force at work: 6 agents, two groups, two walls.
fn scene() -> (Crowd, Vec<[f64; 4]>, Vec<Vec<usize>>) {
    let rows = [
        [0.0, 0.0, 0.5, 0.1, 8.0, 1.0, 0.5],
        [0.4, 0.5, 0.6, 0.0, 8.0, 1.5, 0.5],
        [8.0, 0.8, -0.7, 0.0, 0.0, 0.5, 0.5],
        [7.5, 1.2, -0.6, 0.1, 0.0, 1.0, 0.5],
        [4.0, -2.0, 0.0, 0.8, 4.0, 4.0, 0.5],
        [3.0, 3.0, 0.3, -0.6, 5.0, -3.0, 0.5],
    ];
    let crowd = Crowd::from_rows(&rows, &Params::default()).unwrap();
    let walls = vec![[-1.0, 9.0, 2.5, 2.5], [-1.0, 9.0, -1.5, -1.0]];
    (crowd, walls, vec![vec![0, 1], vec![2, 3]])
}

#[test]
fn step_takes_every_velocity_from_the_state_at_t_then_moves_everyone() {
    let (mut crowd, walls, groups) = scene();
    let p = Params::default();
    let before = crowd.agents.clone();
    step(&mut crowd, &walls, &groups, &p, PYSOCIALFORCE_DT).unwrap();
    for (i, a) in crowd.agents.iter().enumerate() {
        let v = velocity(i, &before, &walls, &groups, &p, PYSOCIALFORCE_DT);
        assert_eq!(a.vel, v, "agent {i}");
        let moved = [
            before[i].pos[0] + v[0] * PYSOCIALFORCE_DT,
            before[i].pos[1] + v[1] * PYSOCIALFORCE_DT,
        ];
        assert_eq!(a.pos, moved, "agent {i}");
        assert_eq!(a.max_speed, before[i].max_speed);
    }
    // Moving agent 0 before computing agent 1 (sequential update) would differ.
    let mut seq = before.clone();
    let v0 = velocity(0, &seq, &walls, &groups, &p, PYSOCIALFORCE_DT);
    seq[0].pos = [
        seq[0].pos[0] + v0[0] * PYSOCIALFORCE_DT,
        seq[0].pos[1] + v0[1] * PYSOCIALFORCE_DT,
    ];
    assert_ne!(
        velocity(1, &seq, &walls, &groups, &p, PYSOCIALFORCE_DT),
        crowd.agents[1].vel
    );
}

#[test]
fn rollout_writes_each_step_and_equals_repeated_steps() {
    let (crowd, walls, groups) = scene();
    let p = Params::default();
    let (steps, n) = (20, crowd.agents.len());
    let mut out = vec![f64::NAN; steps * n * 4];
    let mut a = crowd.clone();
    rollout_into(&mut a, &walls, &groups, &p, PYSOCIALFORCE_DT, &mut out).unwrap();
    let mut b = crowd.clone();
    for s in 0..steps {
        step(&mut b, &walls, &groups, &p, PYSOCIALFORCE_DT).unwrap();
        for i in 0..n {
            assert_eq!(
                &out[(s * n + i) * 4..][..4],
                &b.row(i)[..],
                "step {s} agent {i}"
            );
        }
    }
    assert_eq!(a, b);
    // An empty crowd steps to nothing.
    let mut empty = Crowd::default();
    rollout_into(&mut empty, &walls, &[], &p, PYSOCIALFORCE_DT, &mut []).unwrap();
}

#[test]
fn the_state_tau_column_does_not_change_the_motion() {
    // PySocialForce's DesiredForce relaxes over the config's relaxation_time, not τ.
    let (crowd, walls, groups) = scene();
    let p = Params::default();
    let mut slow = crowd.clone();
    for a in &mut slow.agents {
        a.tau = 3.0;
    }
    let mut fast = crowd;
    for _ in 0..10 {
        step(&mut slow, &walls, &groups, &p, PYSOCIALFORCE_DT).unwrap();
        step(&mut fast, &walls, &groups, &p, PYSOCIALFORCE_DT).unwrap();
    }
    for (s, f) in slow.agents.iter().zip(&fast.agents) {
        assert_eq!((s.pos, s.vel), (f.pos, f.vel));
    }
}

fn err(r: Result<impl std::fmt::Debug, herd_sim::SimError>) -> String {
    r.expect_err("must be refused").to_string()
}

#[test]
fn bad_scenarios_are_refused_with_the_field_and_the_fix() {
    let p = Params::default();
    let ok = [0.0, 0.0, 1.0, 0.0, 5.0, 0.0, 0.5];
    let mut nan = ok;
    nan[1] = f64::NAN;
    let e = err(Crowd::from_rows(&[ok, nan], &p));
    assert!(
        e.contains("state[1][1] (y) = NaN") && e.contains("finite"),
        "{e}"
    );
    let mut inf = ok;
    inf[4] = f64::INFINITY;
    assert!(err(Crowd::from_rows(&[inf], &p)).contains("state[0][4] (gx) = inf"));
    let mut tau = ok;
    tau[6] = 0.0;
    assert!(err(Crowd::from_rows(&[tau], &p)).contains("state[0][6] (tau) = 0: must be positive"));

    let crowd = Crowd::from_rows(&[ok, ok], &p).unwrap();
    let a = &crowd.agents;
    for dt in [0.0, -0.4, f64::NAN, f64::INFINITY, 1.0, 2.5] {
        let e = err(check(a, &[], &[], &p, dt));
        assert!(e.starts_with("dt = ") && e.contains("in (0, 1) s"), "{e}");
    }
    check(a, &[], &[], &p, 0.99).unwrap();
    let e = err(check(a, &[[0.0, 1.0, f64::NAN, 0.0]], &[], &p, 0.4));
    assert!(e.contains("obstacles[0][2] (y1) = NaN"), "{e}");
    let e = err(check(a, &[[0.0, 1e6, 0.0, 0.0]], &[], &p, 0.4));
    assert!(
        e.contains("obstacles[0] (length)") && e.contains("split"),
        "{e}"
    );
    let e = err(check(a, &[], &[vec![0, 2]], &p, 0.4));
    assert!(
        e.contains("groups[0][1] = 2: must be an agent index below 2"),
        "{e}"
    );
    let e = err(check(a, &[], &[vec![1], vec![0, 0]], &p, 0.4));
    assert!(
        e.contains("groups[1][1] = 0") && e.contains("once per group"),
        "{e}"
    );
    let e = err(check(a, &[], &[vec![]], &p, 0.4));
    assert!(e.contains("groups[0] = []"), "{e}");
    let bad = Params {
        relaxation_time: 0.0,
        ..Params::default()
    };
    assert!(err(check(a, &[], &[], &bad, 0.4)).contains("relaxation_time = 0"));
    // step refuses the same, leaving the crowd as it was.
    let mut c = crowd.clone();
    assert!(step(&mut c, &[], &[vec![5]], &p, 0.4).is_err());
    assert_eq!(c, crowd);
}

#[test]
fn obstacle_force_skips_only_samples_beyond_the_threshold() {
    // The force sums only the samples that can be within reach; summing every sample in
    // PySocialForce's order (the masked ones add nothing) must give the same bits.
    let p = Params::default();
    let walls = [
        [-6.0, 6.0, -6.0, -6.0],
        [-6.0, -6.0, -6.0, 6.0],
        [1.0, 2.5, 0.0, 1.0],
        [3.0, 3.0, 3.0, 3.17],
        [0.2, -4.7, 5.9, 2.3],
    ];
    let brute = |a: &Agent| {
        let mut sum = [0.0, 0.0];
        for &seg in &walls {
            for q in segment_points(seg, p.resolution) {
                let (dx, dy) = (a.pos[0] - q[0], a.pos[1] - q[1]);
                let d = dx.hypot(dy);
                let dist = d - p.agent_radius;
                if dist < p.obstacle_threshold + p.agent_radius {
                    let e = (-dist / p.obstacle_sigma).exp();
                    sum = [sum[0] + dx / d * e, sum[1] + dy / d * e];
                }
            }
        }
        [sum[0] * p.obstacle_factor, sum[1] * p.obstacle_factor]
    };
    let mut seen_nonzero = 0;
    for i in 0..60 {
        for j in 0..60 {
            let pos = [-9.0 + 0.3 * i as f64 + 0.013, -9.0 + 0.3 * j as f64 + 0.007];
            let a = agent(pos, [0.1, 0.0], [0.0, 0.0]);
            let f = obstacle_force(&a, &walls, &p);
            assert_eq!(f, brute(&a), "at {pos:?}");
            seen_nonzero += usize::from(f != [0.0, 0.0]);
        }
    }
    assert!(seen_nonzero > 1000, "{seen_nonzero}");
}
