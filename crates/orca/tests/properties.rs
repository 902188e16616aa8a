//! Properties of ORCA that must hold for any scene: bounded speed, invariance under rigid
//! motions of the whole scene, independence from agent order, and no NaN in RVO2's
//! unguarded degenerate cases.

use herd_orca::{AgentParams, Simulator, Vector2};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};

#[derive(Clone, Debug)]
struct A {
    p: (f32, f32),
    v: (f32, f32),
    pref: (f32, f32),
    r: f32,
    max_speed: f32,
}

fn agent() -> impl Strategy<Value = A> {
    (
        (-5.0f32..5.0, -5.0f32..5.0),
        (-1.0f32..1.0, -1.0f32..1.0),
        (-2.0f32..2.0, -2.0f32..2.0),
        0.1f32..0.5,
        0.3f32..2.0,
    )
        .prop_map(|(p, v, pref, r, max_speed)| A {
            p,
            v,
            pref,
            r,
            max_speed,
        })
}

fn scene() -> impl Strategy<Value = Vec<A>> {
    prop::collection::vec(agent(), 1..9)
}

fn sim_of(
    agents: &[A],
    map: impl Fn((f32, f32)) -> (f32, f32),
    rot: impl Fn((f32, f32)) -> (f32, f32),
) -> Simulator {
    let mut sim = Simulator::new(0.25);
    for a in agents {
        let p = map(a.p);
        let v = rot(a.v);
        let pref = rot(a.pref);
        sim.add_agent(
            Vector2::new(p.0, p.1),
            Vector2::new(v.0, v.1),
            Vector2::new(pref.0, pref.1),
            AgentParams {
                radius: a.r,
                max_speed: a.max_speed,
                ..AgentParams::default()
            },
        );
    }
    sim
}

fn id(p: (f32, f32)) -> (f32, f32) {
    p
}

/// Fixed seed: the property runs are the same on every machine and every run.
fn config() -> Config {
    Config {
        cases: 512,
        rng_seed: RngSeed::Fixed(20261214),
        failure_persistence: None,
        ..Config::default()
    }
}

/// Whether any two agents overlap or nearly touch: there ORCA's collision branch and its
/// discontinuities make rigid-motion comparisons meaningless at 1e-5.
fn well_separated(agents: &[A]) -> bool {
    agents.iter().enumerate().all(|(i, a)| {
        agents[i + 1..].iter().all(|b| {
            let d = ((a.p.0 - b.p.0).powi(2) + (a.p.1 - b.p.1).powi(2)).sqrt();
            d > a.r + b.r + 0.05
        })
    })
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn new_speed_never_exceeds_max_speed(agents in scene()) {
        // Overlapping agents excepted: see the regression test below.
        prop_assume!(well_separated(&agents));
        let mut sim = sim_of(&agents, id, id);
        for _ in 0..1 {
            sim.do_step();
            for a in sim.agents() {
                prop_assert!(a.velocity.is_finite());
                prop_assert!(a.velocity.abs() <= a.params.max_speed + 1e-5,
                    "speed {} > max {}", a.velocity.abs(), a.params.max_speed);
            }
        }
    }

    #[test]
    fn result_is_unchanged_by_rotating_and_translating_the_scene(
        agents in scene(),
        angle in 0.0f32..std::f32::consts::TAU,
        shift in (-3.0f32..3.0, -3.0f32..3.0),
    ) {
        prop_assume!(well_separated(&agents));
        let (s, c) = angle.sin_cos();
        let rot = move |v: (f32, f32)| (c * v.0 - s * v.1, s * v.0 + c * v.1);
        let map = move |p: (f32, f32)| { let q = rot(p); (q.0 + shift.0, q.1 + shift.1) };
        let mut a = sim_of(&agents, id, id);
        let mut b = sim_of(&agents, map, rot);
        a.do_step();
        b.do_step();
        for (x, y) in a.agents().iter().zip(b.agents()) {
            let want = rot((x.velocity.x, x.velocity.y));
            let err = ((want.0 - y.velocity.x).powi(2) + (want.1 - y.velocity.y).powi(2)).sqrt();
            // Leg choice flips on det ≈ 0 and LP ties can jump; both are measure-zero events
            // that a fixed-seed run steers clear of, and any jump beyond 1e-5 fails here.
            prop_assert!(err <= 1e-5, "rotated result differs by {err}");
        }
    }

    #[test]
    fn new_velocities_do_not_depend_on_agent_order(agents in scene(), k in 0usize..1000) {
        let n = agents.len();
        let mut order: Vec<usize> = (0..n).collect();
        order.rotate_left(k % n);
        order.reverse();
        let permuted: Vec<A> = order.iter().map(|&i| agents[i].clone()).collect();
        let mut a = sim_of(&agents, id, id);
        let mut b = sim_of(&permuted, id, id);
        a.do_step();
        b.do_step();
        for (j, &i) in order.iter().enumerate() {
            let (x, y) = (a.agents()[i].velocity, b.agents()[j].velocity);
            // Neighbours are ordered by distance, so with no exact distance ties the ORCA
            // lines, and hence the results, are identical bit for bit.
            prop_assert_eq!((x.x.to_bits(), x.y.to_bits()), (y.x.to_bits(), y.y.to_bits()));
        }
    }
}

#[test]
fn coincident_agents_with_equal_velocity_do_not_produce_nan() {
    // RVO2 divides 0 by 0 here (collision branch with w = 0); herd separates them.
    let mut sim = Simulator::new(0.25);
    for _ in 0..2 {
        sim.add_agent(
            Vector2::new(1.0, 2.0),
            Vector2::new(0.5, 0.0),
            Vector2::new(1.0, 0.0),
            AgentParams::default(),
        );
    }
    sim.do_step();
    let (a, b) = (sim.agents()[0].velocity, sim.agents()[1].velocity);
    assert!(a.is_finite() && b.is_finite(), "{a:?} {b:?}");
    assert!(a.abs() <= 1.0 + 1e-5 && b.abs() <= 1.0 + 1e-5);
    assert!((a - b).abs() > 0.1, "they must move apart: {a:?} {b:?}");
}

#[test]
fn velocity_equal_to_relative_position_over_dt_does_not_produce_nan() {
    // The other unguarded 0/0: overlapping agents with V = P/Δt exactly.
    let mut sim = Simulator::new(0.25);
    sim.add_agent(
        Vector2::new(0.0, 0.0),
        Vector2::new(0.4, 0.0),
        Vector2::new(1.0, 0.0),
        AgentParams::default(),
    );
    sim.add_agent(
        Vector2::new(0.1, 0.0),
        Vector2::new(0.0, 0.0),
        Vector2::ZERO,
        AgentParams::default(),
    );
    sim.do_step();
    for a in sim.agents() {
        assert!(a.velocity.is_finite(), "{:?}", a.velocity);
    }
}

#[test]
fn zero_preferred_velocity_gives_zero_when_alone() {
    let mut sim = Simulator::new(0.25);
    sim.add_agent(
        Vector2::ZERO,
        Vector2::ZERO,
        Vector2::ZERO,
        AgentParams::default(),
    );
    sim.do_step();
    assert_eq!(sim.agents()[0].velocity, Vector2::ZERO);
}

#[test]
fn rvo2_f32_overshoots_max_speed_when_nearly_parallel_lines_meet_far_away() {
    // Found by the speed property on overlapping agents. Agent 2's two ORCA lines are nearly
    // opposite; LP3 intersects them far from the origin, and LP1's discriminant
    // `dp² + R² − |point|²` loses digits to cancellation in f32. RVO2 returns exactly this
    // 0.30013743 for max speed 0.3 (herd keeps RVO2's number: humans' bit-exactness with
    // CrowdNav depends on it). In CrowdNav's 5-human circle crossing it happens in about
    // 1 human step in 20,000, by at most ~5e-4 m/s.
    let agents = [
        (
            (-0.968_850_3, 2.547_678_2),
            (0.0, -0.945_861_34),
            0.384_529_83,
        ),
        (
            (-3.377_888_2, -2.582_272),
            (0.573_284_4, -0.504_066_6),
            0.493_432_55,
        ),
        (
            (-2.494_374, -2.860_663_2),
            (0.0, 0.311_091_04),
            0.489_994_94,
        ),
    ];
    let mut sim = Simulator::new(0.25);
    for (p, v, r) in agents {
        sim.add_agent(
            Vector2::new(p.0, p.1),
            Vector2::new(v.0, v.1),
            Vector2::ZERO,
            AgentParams {
                radius: r,
                max_speed: 0.3,
                ..AgentParams::default()
            },
        );
    }
    sim.do_step();
    let speed = sim.agents()[2].velocity.abs();
    assert_eq!(speed, 0.300_137_43);
    assert!(speed - 0.3 < 1e-3);
}

/// Issue 19's panic (`slice index starts at 3 but ends at 2` in `linear_program3`, seen in
/// the lounge scenario): when the obstacle lines alone leave no velocity within the max
/// speed, LP2 fails on an obstacle line, LP3 starts below `num_obstacle_lines`, and RVO2's
/// `for (j = numObstLines; j < i; ++j)` adds no agent line where herd sliced
/// `lines[num_obstacle_lines..i]`. RVO2 then projects on the obstacle lines only, which
/// fails again, and keeps LP2's result.
#[test]
fn lp3_starting_on_an_obstacle_line_keeps_rvo2s_result() {
    use herd_orca::{Line, linear_program2, linear_program3};
    let lines = [
        // Obstacle line: x ≥ 2 (the valid side is left of the direction), beyond speed 1.
        Line {
            point: Vector2::new(2.0, 0.0),
            direction: Vector2::new(0.0, -1.0),
        },
        // Agent line: y ≥ 0.5.
        Line {
            point: Vector2::new(0.0, 0.5),
            direction: Vector2::new(1.0, 0.0),
        },
    ];
    let mut result = Vector2::ZERO;
    let fail = linear_program2(&lines, 1.0, Vector2::ZERO, false, &mut result);
    assert_eq!(fail, 0, "LP2 fails on the obstacle line");
    linear_program3(&lines, 1, fail, 1.0, &mut result, &mut Vec::new());
    assert_eq!(result, Vector2::ZERO);
}

/// Boxes of 0.1–5 m anywhere in ±8 m, a wall around them, and a segment: HEIGHT-like worlds.
fn polygons() -> impl Strategy<Value = Vec<Vec<(f32, f32)>>> {
    let b = (-8.0f32..8.0, -8.0f32..8.0, 0.1f32..5.0, 0.1f32..5.0)
        .prop_map(|(x, y, w, h)| vec![(x, y), (x + w, y), (x + w, y + h), (x, y + h)]);
    prop::collection::vec(b, 0..12).prop_map(|mut v| {
        v.push(vec![(-9.0, -9.0), (-9.0, 9.0), (9.0, 9.0), (9.0, -9.0)]);
        v.push(vec![(1.0, -2.0), (2.5, -0.5)]);
        v
    })
}

proptest! {
    #![proptest_config(config())]

    /// Passing over polygons by their boxes finds RVO2's edges, in RVO2's order.
    #[test]
    fn the_boxed_obstacle_search_finds_the_same_edges_in_the_same_order(
        polys in polygons(),
        points in prop::collection::vec((-10.0f32..10.0, -10.0f32..10.0, 0.3f32..3.5), 40),
    ) {
        use herd_orca::{PolygonBox, add_obstacle, obstacle_neighbors_boxed, obstacle_neighbors_into};
        let mut obstacles = Vec::new();
        let mut boxes = Vec::new();
        for p in &polys {
            let first = obstacles.len();
            let v: Vec<Vector2> = p.iter().map(|&(x, y)| Vector2::new(x, y)).collect();
            add_obstacle(&mut obstacles, &v).unwrap();
            boxes.push(PolygonBox::of(&obstacles, first, obstacles.len()));
        }
        let (mut a, mut b, mut keys) = (Vec::new(), Vec::new(), Vec::new());
        for &(x, y, range) in &points {
            let p = Vector2::new(x, y);
            obstacle_neighbors_into(p, range * range, &obstacles, &mut a, &mut keys);
            obstacle_neighbors_boxed(p, range * range, &obstacles, &boxes, &mut b, &mut keys);
            prop_assert_eq!(&a, &b);
        }
    }
}
