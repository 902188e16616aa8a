//! The robot's sensors (`herd_sim::sensing`), against hand-worked geometry: field of view and
//! range between edges, occlusion by humans and walls (and its tie rules), the lidar against
//! a box and walls at known distances, rays through a vertex and along an edge, every
//! obstacle and config error by name, DS-RNN's memory, noise, and the ray filter against
//! brute force.

use std::f64::consts::{FRAC_PI_2, PI, TAU};

use herd_sim::SimError;
use herd_sim::sensing::{
    Edges, LastSeen, NEVER_SEEN, Obstacle, Pose, PositionNoise, Rays, Scratch, SensorConfig,
    Unseen, Winding, detect, lidar, ray_disc, ray_segment, sense,
};
use herd_sim::state::ObservableState;
use proptest::prelude::*;

fn human(px: f64, py: f64, radius: f64) -> ObservableState {
    ObservableState {
        px,
        py,
        vx: 0.0,
        vy: 0.0,
        radius,
    }
}

fn robot(theta: f64) -> Pose {
    Pose {
        px: 0.0,
        py: 0.0,
        theta,
        radius: 0.3,
    }
}

fn mask_of(
    pose: &Pose,
    humans: &[ObservableState],
    cfg: &SensorConfig,
    edges: &Edges,
) -> Vec<bool> {
    let mut mask = Vec::new();
    let n = detect(pose, humans, cfg, edges, &mut Scratch::default(), &mut mask);
    assert_eq!(n, mask.iter().filter(|&&m| m).count());
    mask
}

fn scan(pose: &Pose, edges: &Edges, n: usize, range: f64) -> Vec<f64> {
    let mut out = Vec::new();
    lidar(pose, edges, n, range, &mut Scratch::default(), &mut out);
    out
}

/// The square wall at ±6 m, clockwise (it bounds the area the robot is in).
fn wall6() -> Obstacle {
    Obstacle::polygon(
        "env.obstacles[0]",
        &[[-6.0, -6.0], [-6.0, 6.0], [6.0, 6.0], [6.0, -6.0]],
    )
    .unwrap()
}

fn message(e: SimError) -> String {
    e.to_string()
}

#[test]
fn fov_edge_about_the_heading() {
    let cfg = SensorConfig {
        fov: FRAC_PI_2, // ±45°
        ..SensorConfig::default()
    };
    let none = Edges::default();
    // atan(0.99) = 44.7° is inside, atan(1.01) = 45.3° outside; behind is outside.
    let humans = [
        human(1.0, 0.99, 0.3),
        human(1.0, 1.01, 0.3),
        human(-1.0, 0.0, 0.3),
    ];
    assert_eq!(
        mask_of(&robot(0.0), &humans, &cfg, &none),
        [true, false, false]
    );
    // Facing backwards (θ = π) only the third is in view.
    assert_eq!(
        mask_of(&robot(PI), &humans, &cfg, &none),
        [false, false, true]
    );
    // The default sees all around.
    assert_eq!(
        mask_of(&robot(0.0), &humans, &SensorConfig::default(), &none),
        [true, true, true]
    );
}

#[test]
fn range_is_between_edges_not_centres() {
    let cfg = SensorConfig::crowdnav_pp(); // 5 m
    let none = Edges::default();
    // r_robot 0.3 + r_human 0.3: edge distances 4.99, 5.01 and 4.9 (centre 5.5 > 5: in).
    let humans = [
        human(5.59, 0.0, 0.3),
        human(0.0, -5.61, 0.3),
        human(-5.5, 0.0, 0.3),
    ];
    assert_eq!(
        mask_of(&robot(0.0), &humans, &cfg, &none),
        [true, false, true]
    );
}

#[test]
fn a_human_hides_another_behind_it() {
    let cfg = SensorConfig::height();
    let none = Edges::default();
    // B at 4 m subtends ±4.3°, inside A's ±8.6°: every ray that could reach B meets A first.
    let humans = [human(2.0, 0.0, 0.3), human(4.0, 0.0, 0.3)];
    assert_eq!(mask_of(&robot(0.0), &humans, &cfg, &none), [true, false]);
    // Without occlusion both are seen.
    assert_eq!(
        mask_of(&robot(0.0), &humans, &SensorConfig::default(), &none),
        [true, true]
    );
    // B off to the side (20.6°, ±4°) is seen again.
    let humans = [human(2.0, 0.0, 0.3), human(4.0, 1.5, 0.3)];
    assert_eq!(mask_of(&robot(0.0), &humans, &cfg, &none), [true, true]);
}

#[test]
fn a_wall_hides_a_human_behind_it() {
    let cfg = SensorConfig::height();
    let wall = Obstacle::segment("env.obstacles[0]", [2.0, -2.0], [2.0, 2.0]).unwrap();
    let edges = Edges::new(&[wall]);
    let humans = [human(4.0, 0.0, 0.3), human(1.0, 0.0, 0.3)];
    assert_eq!(mask_of(&robot(0.0), &humans, &cfg, &edges), [false, true]);
    // The lidar does not see humans; a wall does not hide without occlusion.
    assert_eq!(
        mask_of(&robot(0.0), &humans, &SensorConfig::default(), &edges),
        [true, true]
    );
}

#[test]
fn occlusion_ties_go_to_the_wall_and_to_the_lower_index() {
    let one_ray = SensorConfig {
        occlusion: Some(Rays {
            rays: 1,
            range: 25.0,
        }),
        ..SensorConfig::default()
    };
    // Ray 0 meets the disc (2.5, 0) r 0.5 at exactly 2 and the wall x = 2 at exactly 2.
    let wall = Obstacle::segment("w", [2.0, -1.0], [2.0, 1.0]).unwrap();
    let h = [human(2.5, 0.0, 0.5)];
    assert_eq!(ray_disc([0.0, 0.0], [1.0, 0.0], [2.5, 0.0], 0.5), 2.0);
    assert_eq!(
        mask_of(&robot(0.0), &h, &one_ray, &Edges::new(&[wall])),
        [false]
    );
    assert_eq!(
        mask_of(&robot(0.0), &h, &one_ray, &Edges::default()),
        [true]
    );
    // Two discs first met at exactly 1 m (one centred on the ray, one tangent to it).
    let a = human(1.5, 0.0, 0.5);
    let b = human(1.0, 0.5, 0.5);
    assert_eq!(ray_disc([0.0, 0.0], [1.0, 0.0], [1.0, 0.5], 0.5), 1.0);
    let none = Edges::default();
    assert_eq!(
        mask_of(&robot(0.0), &[a, b], &one_ray, &none),
        [true, false]
    );
    assert_eq!(
        mask_of(&robot(0.0), &[b, a], &one_ray, &none),
        [true, false]
    );
}

#[test]
fn occlusion_fan_range_limits_detection() {
    let cfg = SensorConfig {
        occlusion: Some(Rays {
            rays: 180,
            range: 3.0,
        }),
        ..SensorConfig::default()
    };
    // Nearest points at 2.7 m (in the fan's reach) and 3.2 m (beyond it).
    let humans = [human(3.0, 0.0, 0.3), human(0.0, 3.5, 0.3)];
    assert_eq!(
        mask_of(&robot(0.0), &humans, &cfg, &Edges::default()),
        [true, false]
    );
}

#[test]
fn lidar_against_a_box_and_the_walls() {
    let boxed = Obstacle::aabb("env.obstacles[1]", [2.0, -1.0], [3.0, 1.0]).unwrap();
    assert_eq!(boxed.winding(), Winding::CounterClockwise);
    let edges = Edges::new(&[wall6(), boxed]);
    // 4 rays: 0°, 90°, 180°, 270° from the heading.
    let d = scan(&robot(0.0), &edges, 4, 25.0);
    assert_eq!(d[0], 2.0);
    for (k, &dk) in d.iter().enumerate().skip(1) {
        assert!((dk - 6.0).abs() < 1e-12, "ray {k}: {dk}");
    }
    // Without the walls, nothing within range: the range.
    let d = scan(&robot(0.0), &Edges::new(&[boxed_only()]), 4, 10.0);
    assert_eq!(&d[1..], &[10.0, 10.0, 10.0]);
    // Turned by 90°, ray 3 (270° from the heading) faces the box; a short range caps it.
    let d = scan(&robot(FRAC_PI_2), &edges, 4, 25.0);
    assert!(
        (d[3] - 2.0).abs() < 1e-12 && (d[0] - 6.0).abs() < 1e-12,
        "{d:?}"
    );
    assert_eq!(scan(&robot(0.0), &edges, 4, 1.5), [1.5; 4]);
    // From (0, 0.5), 2° rays: ray 1 meets the box at 2/cos 2°.
    let pose = Pose {
        py: 0.5,
        ..robot(0.0)
    };
    let d = scan(&pose, &edges, 180, 25.0);
    assert!((d[1] - 2.0 / 2f64.to_radians().cos()).abs() < 1e-12);
}

fn boxed_only() -> Obstacle {
    Obstacle::aabb("b", [2.0, -1.0], [3.0, 1.0]).unwrap()
}

#[test]
fn a_ray_exactly_through_a_vertex() {
    // A diamond, counter-clockwise, its left vertex at (2, 0) on ray 0.
    let diamond =
        Obstacle::polygon("d", &[[3.0, -1.0], [4.0, 0.0], [3.0, 1.0], [2.0, 0.0]]).unwrap();
    assert_eq!(diamond.winding(), Winding::CounterClockwise);
    let d = scan(&robot(0.0), &Edges::new(&[diamond]), 8, 25.0);
    assert_eq!(d[0], 2.0);
    assert_eq!(
        ray_segment([0.0, 0.0], [1.0, 0.0], &[2.0, 0.0, 1.0, 1.0]),
        2.0
    );
    assert_eq!(
        ray_segment([0.0, 0.0], [1.0, 0.0], &[3.0, 1.0, -1.0, -1.0]),
        2.0
    );
}

#[test]
fn rays_parallel_to_an_edge() {
    // Along the box's bottom edge (y = 0): met at its near corner.
    let boxed = Obstacle::aabb("b", [2.0, 0.0], [3.0, 1.0]).unwrap();
    assert_eq!(scan(&robot(0.0), &Edges::new(&[boxed]), 4, 25.0)[0], 2.0);
    // Parallel but 0.5 m off the ray: missed.
    let off = Obstacle::segment("s", [1.0, 0.5], [5.0, 0.5]).unwrap();
    assert_eq!(scan(&robot(0.0), &Edges::new(&[off]), 4, 25.0)[0], 25.0);
    // Collinear, pointing away: missed; the robot on the segment: 0.
    assert_eq!(
        ray_segment([0.0, 0.0], [1.0, 0.0], &[-3.0, 0.0, 2.0, 0.0]),
        f64::INFINITY
    );
    assert_eq!(
        ray_segment([0.0, 0.0], [1.0, 0.0], &[-1.0, 0.0, 2.0, 0.0]),
        0.0
    );
    let through = Obstacle::segment("s", [-1.0, 0.0], [1.0, 0.0]).unwrap();
    assert_eq!(
        scan(&robot(0.0), &Edges::new(&[through]), 4, 25.0),
        [0.0; 4]
    );
}

#[test]
fn polygon_errors_name_the_vertex_or_polygon() {
    let f = "env.obstacles[2]";
    let e = message(Obstacle::from_vertices(f, &[[0.0, 0.0]]).unwrap_err());
    assert!(
        e.starts_with("env.obstacles[2] = 1 vertex:") && e.contains("2 vertices make a segment"),
        "{e}"
    );
    let e = message(Obstacle::polygon(f, &[[0.0, 0.0], [1.0, f64::NAN], [0.0, 1.0]]).unwrap_err());
    assert!(
        e.starts_with("env.obstacles[2][1] = [1.0, NaN]: must be finite"),
        "{e}"
    );
    let e =
        message(Obstacle::polygon(f, &[[0.0, 0.0], [1.0, 0.0], [f64::INFINITY, 1.0]]).unwrap_err());
    assert!(e.starts_with("env.obstacles[2][2] = [inf, 1.0]"), "{e}");
    let e = message(
        Obstacle::polygon(f, &[[0.0, 0.0], [1.0, 0.0], [1.0, 0.0], [0.0, 1.0]]).unwrap_err(),
    );
    assert!(
        e.starts_with("env.obstacles[2][2] = [1.0, 0.0] (the same point as vertex 1"),
        "{e}"
    );
    let e = message(Obstacle::polygon(f, &[[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]).unwrap_err());
    assert!(e.contains("zero area"), "{e}");
    // A bow tie: edge 0 (0,0)–(1,1) crosses edge 2 (1,0)–(0,1).
    let e = message(
        Obstacle::polygon(f, &[[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0]]).unwrap_err(),
    );
    assert!(
        e.contains("self-intersecting polygon (edge 0 meets edge 2)"),
        "{e}"
    );
    assert!(
        e.contains("counter-clockwise for a solid obstacle or clockwise"),
        "{e}"
    );
    // Edge 1 folds back onto edge 0.
    let e = message(
        Obstacle::polygon(f, &[[0.0, 0.0], [2.0, 0.0], [1.0, 0.0], [1.0, 1.0]]).unwrap_err(),
    );
    assert!(e.contains("(edge 0 meets edge 1)"), "{e}");
    // A vertex touching a non-adjacent edge.
    let e = message(
        Obstacle::polygon(
            f,
            &[[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [2.0, 0.0], [0.0, 4.0]],
        )
        .unwrap_err(),
    );
    assert!(e.contains("self-intersecting"), "{e}");
    let e = message(Obstacle::segment(f, [1.0, 1.0], [1.0, 1.0]).unwrap_err());
    assert!(e.contains("zero length"), "{e}");
    let e = message(Obstacle::segment(f, [1.0, 1.0], [f64::NAN, 1.0]).unwrap_err());
    assert!(e.starts_with("env.obstacles[2][1] = [NaN, 1.0]"), "{e}");
    let e = message(Obstacle::aabb(f, [1.0, 1.0], [0.0, 2.0]).unwrap_err());
    assert!(e.starts_with("env.obstacles[2] = box"), "{e}");
}

#[test]
fn polygon_windings_are_recorded() {
    assert_eq!(wall6().winding(), Winding::Clockwise);
    let s = Obstacle::from_vertices("s", &[[0.0, 0.0], [1.0, 0.0]]).unwrap();
    assert_eq!(s.winding(), Winding::Segment);
    assert_eq!(s.edges().count(), 1);
    assert_eq!(wall6().edges().count(), 4);
    // A concave but simple polygon (an L) is accepted.
    let l = [
        [0.0, 0.0],
        [2.0, 0.0],
        [2.0, 1.0],
        [1.0, 1.0],
        [1.0, 2.0],
        [0.0, 2.0],
    ];
    assert_eq!(
        Obstacle::polygon("l", &l).unwrap().winding(),
        Winding::CounterClockwise
    );
}

#[test]
fn sensor_config_errors_name_the_field() {
    let bad = |c: SensorConfig| message(c.validate("env.sensor").unwrap_err());
    let mut c = SensorConfig::height();
    c.lidar = Some(Rays {
        rays: 0,
        range: 25.0,
    });
    assert!(bad(c).starts_with("env.sensor.lidar.rays = 0: must be at least 1 ray"));
    let mut c = SensorConfig::height();
    c.occlusion = Some(Rays {
        rays: 180,
        range: f64::INFINITY,
    });
    assert!(bad(c).starts_with("env.sensor.occlusion.range = inf"));
    let c = SensorConfig {
        range: Some(-1.0),
        ..SensorConfig::default()
    };
    assert!(bad(c).starts_with("env.sensor.range = -1"));
    let c = SensorConfig {
        range: Some(f64::NAN),
        ..SensorConfig::default()
    };
    assert!(bad(c).starts_with("env.sensor.range = NaN"));
    for fov in [0.0, -1.0, TAU + 1e-9, f64::NAN] {
        let c = SensorConfig {
            fov,
            ..SensorConfig::default()
        };
        assert!(bad(c).starts_with("env.sensor.fov = "), "{fov}");
    }
    let c = SensorConfig {
        noise_std: f64::NAN,
        ..SensorConfig::default()
    };
    assert!(bad(c).starts_with("env.sensor.noise_std = NaN"));
    for ok in [
        SensorConfig::default(),
        SensorConfig::height(),
        SensorConfig::crowdnav_pp(),
    ] {
        ok.validate("env.sensor").unwrap();
    }
}

#[test]
fn sensor_config_serde_defaults_and_unknown_names() {
    let c: SensorConfig = serde_json::from_str("{}").unwrap();
    assert_eq!(c, SensorConfig::default());
    assert_eq!(c.fov, TAU);
    assert_eq!(
        serde_json::to_string(&c).unwrap(),
        r#"{"fov":6.283185307179586,"unseen":"mask","noise_std":0.0}"#
    );
    let h: SensorConfig = serde_json::from_str(
        r#"{"lidar":{"rays":180,"range":25.0},"occlusion":{"rays":180,"range":25.0}}"#,
    )
    .unwrap();
    assert_eq!(h, SensorConfig::height());
    let e = serde_json::from_str::<SensorConfig>(r#"{"lidr":{}}"#)
        .unwrap_err()
        .to_string();
    assert!(e.contains("unknown field `lidr`"), "{e}");
    let e = serde_json::from_str::<SensorConfig>(r#"{"lidar":{"rays":180,"rang":2}}"#)
        .unwrap_err()
        .to_string();
    assert!(e.contains("unknown field `rang`"), "{e}");
    let e = serde_json::from_str::<SensorConfig>(r#"{"unseen":"sonar"}"#)
        .unwrap_err()
        .to_string();
    assert!(e.contains("unknown variant `sonar`"), "{e}");
    let c: SensorConfig = serde_json::from_str(r#"{"unseen":"last_seen"}"#).unwrap();
    assert_eq!(c.unseen, Unseen::LastSeen);
}

#[test]
fn last_seen_extrapolates_at_constant_velocity() {
    let mut a = human(1.0, 2.0, 0.3);
    a.vx = 1.0;
    a.vy = 0.5;
    let b = human(3.0, 3.0, 0.4);
    let mut mem = LastSeen::new();
    mem.reset(&[a, b], &[true, false]);
    assert_eq!(mem.states(), &[a, NEVER_SEEN]);
    assert_eq!((NEVER_SEEN.px, NEVER_SEEN.py), (15.0, 15.0));
    // Both unseen for a step of 0.25 s: a moves on by v·dt, b stays at (15, 15).
    let moved = [human(9.0, 9.0, 0.3), human(9.0, 9.0, 0.3)];
    mem.update(&moved, &[false, false], 0.25);
    assert_eq!((mem.states()[0].px, mem.states()[0].py), (1.25, 2.125));
    assert_eq!(mem.states()[1], NEVER_SEEN);
    // Seen again: stored as observed.
    mem.update(&[a, b], &[true, true], 0.25);
    assert_eq!(mem.states(), &[a, b]);
    // A new episode forgets.
    mem.reset(&[a, b], &[false, false]);
    assert_eq!(mem.states(), &[NEVER_SEEN, NEVER_SEEN]);
}

#[test]
fn noise_is_seeded_and_zero_noise_is_identity() {
    let humans = [human(1.0, 2.0, 0.3), human(-1.0, 0.5, 0.3)];
    let noisy = |seed, std| {
        let mut h = humans;
        PositionNoise::new(seed, std).apply(&mut h);
        h
    };
    assert_eq!(noisy(7, 0.1), noisy(7, 0.1));
    assert_ne!(noisy(7, 0.1), noisy(8, 0.1));
    assert_eq!(noisy(7, 0.0), humans);
    let h = noisy(7, 0.1);
    assert_eq!((h[0].vx, h[0].radius), (0.0, 0.3));
    // The sample standard deviation of 20,000 draws is within 2 % of σ.
    let mut many = vec![human(0.0, 0.0, 0.3); 10_000];
    PositionNoise::new(1, 0.2).apply(&mut many);
    let xs: Vec<f64> = many.iter().flat_map(|h| [h.px, h.py]).collect();
    let mean = xs.iter().sum::<f64>() / xs.len() as f64;
    let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / xs.len() as f64;
    assert!(
        mean.abs() < 0.01 && (var.sqrt() - 0.2).abs() < 0.004,
        "{mean} {var}"
    );
}

#[test]
fn sensing_is_deterministic_and_scratch_reuse_changes_nothing() {
    let (world, humans) = height_world(3);
    let edges = Edges::new(&world);
    let cfg = SensorConfig::height();
    let mut scratch = Scratch::default();
    let (mut m1, mut d1) = (Vec::new(), Vec::new());
    let pose = Pose {
        px: 0.3,
        py: -0.2,
        theta: 1.0,
        radius: 0.2,
    };
    // Warm the scratch with other fans first.
    lidar(&pose, &edges, 7, 3.0, &mut scratch, &mut d1);
    detect(
        &robot(2.0),
        &humans[..3],
        &cfg,
        &edges,
        &mut scratch,
        &mut m1,
    );
    lidar(&pose, &edges, 180, 25.0, &mut scratch, &mut d1);
    detect(&pose, &humans, &cfg, &edges, &mut scratch, &mut m1);
    assert_eq!(d1, scan(&pose, &edges, 180, 25.0));
    assert_eq!(m1, mask_of(&pose, &humans, &cfg, &edges));
    assert!(d1.iter().all(|&d| d <= 6.0 * 2f64.sqrt() + 0.5));
}

/// A HEIGHT-like world: the ±6 m wall, 10 boxes on a grid, 8 humans between them.
fn height_world(seed: u64) -> (Vec<Obstacle>, Vec<ObservableState>) {
    let mut obstacles = vec![wall6()];
    let mut s = seed;
    let mut next = move || {
        s = herd_sim::policy::mix(s, 1);
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    for i in 0..10 {
        let (x, y) = (-5.0 + 2.0 * (i % 5) as f64, if i < 5 { -4.0 } else { 2.0 });
        let (w, h) = (0.3 + next(), 0.3 + next());
        obstacles.push(Obstacle::aabb(&format!("b{i}"), [x, y], [x + w, y + h]).unwrap());
    }
    let humans = (0..8)
        .map(|_| human(-5.0 + 10.0 * next(), -1.5 + 3.0 * next(), 0.25))
        .collect();
    (obstacles, humans)
}

/// Every edge with whether it is one-sided (a polygon's: seen from its right only).
fn segments(obstacles: &[Obstacle]) -> Vec<([f64; 4], bool)> {
    obstacles
        .iter()
        .flat_map(|o| {
            let one = o.winding() != Winding::Segment;
            o.edges()
                .map(move |(a, b)| ([a[0], a[1], b[0] - a[0], b[1] - a[1]], one))
        })
        .collect()
}

/// The edges seen from `o`, by RVO2's rule (or all of them, `two_sided`).
fn seen_from(o: [f64; 2], segs: &[([f64; 4], bool)], two_sided: bool) -> Vec<[f64; 4]> {
    segs.iter()
        .filter(|(e, one)| two_sided || !one || e[2] * (o[1] - e[1]) - e[3] * (o[0] - e[0]) <= 0.0)
        .map(|(e, _)| *e)
        .collect()
}

/// Brute force: every ray against every edge / disc, the module's ray order.
fn brute_dirs(theta: f64, n: usize) -> Vec<[f64; 2]> {
    let (s, c) = theta.sin_cos();
    (0..n)
        .map(|k| {
            let a = k as f64 * (TAU / n as f64);
            let (fc, fs) = (a.cos(), a.sin());
            [fc * c - fs * s, fc * s + fs * c]
        })
        .collect()
}

fn brute_lidar(o: [f64; 2], theta: f64, segs: &[[f64; 4]], n: usize, range: f64) -> Vec<f64> {
    brute_dirs(theta, n)
        .iter()
        .map(|&u| {
            segs.iter()
                .map(|s| ray_segment(o, u, s))
                .fold(range, f64::min)
        })
        .collect()
}

fn brute_hits(
    o: [f64; 2],
    theta: f64,
    segs: &[[f64; 4]],
    hs: &[ObservableState],
    n: usize,
    range: f64,
) -> Vec<bool> {
    let mut hit = vec![false; hs.len()];
    for u in brute_dirs(theta, n) {
        let wall = segs
            .iter()
            .map(|s| ray_segment(o, u, s))
            .fold(f64::INFINITY, f64::min);
        let mut best = (f64::INFINITY, usize::MAX);
        for (j, h) in hs.iter().enumerate() {
            let t = ray_disc(o, u, [h.px, h.py], h.radius);
            if t < best.0 {
                best = (t, j);
            }
        }
        if best.0 <= range && best.0 < wall {
            hit[best.1] = true;
        }
    }
    hit
}

proptest! {
    #[test]
    fn lidar_matches_the_analytic_distance_to_one_segment(
        theta in -10.0..10.0f64,
        ax in -8.0..8.0f64, ay in -8.0..-0.01f64,
        bx in -8.0..8.0f64, by in 0.01..8.0f64,
        range in 0.5..12.0f64,
        n in 1usize..400,
    ) {
        // In the robot's frame the segment crosses ray 0's line at x; back in the world.
        let (s, c) = theta.sin_cos();
        let (px, py) = (0.7, -1.3);
        let w = |x: f64, y: f64| [px + x * c - y * s, py + x * s + y * c];
        let seg = Obstacle::segment("s", w(ax, ay), w(bx, by)).unwrap();
        let pose = Pose { px, py, theta, radius: 0.3 };
        let d = scan(&pose, &Edges::new(&[seg]), n, range);
        prop_assert_eq!(d.len(), n);
        prop_assert!(d.iter().all(|&t| (0.0..=range).contains(&t)));
        let x = ax + (bx - ax) * (-ay) / (by - ay);
        let want = if x >= 0.0 { x.min(range) } else { range };
        prop_assert!((d[0] - want).abs() <= 1e-9 * (1.0 + x.abs()), "{} vs {}", d[0], want);
    }

    #[test]
    fn the_ray_filter_loses_nothing(
        seed in 0u64..1_000_000,
        px in -5.5..5.5f64, py in -5.5..5.5f64, theta in -7.0..7.0f64,
        n in 1usize..361,
        range in 0.5..30.0f64,
    ) {
        let (world, humans) = height_world(seed);
        let edges = Edges::new(&world);
        let segs = seen_from([px, py], &segments(&world), false);
        let pose = Pose { px, py, theta, radius: 0.2 };
        prop_assert_eq!(scan(&pose, &edges, n, range), brute_lidar([px, py], theta, &segs, n, range));
        let cfg = SensorConfig { occlusion: Some(Rays { rays: n as u32, range }), ..SensorConfig::default() };
        prop_assert_eq!(
            mask_of(&pose, &humans, &cfg, &edges),
            brute_hits([px, py], theta, &segs, &humans, n, range)
        );
    }

    #[test]
    fn one_sided_edges_change_nothing_from_free_space(
        seed in 0u64..1_000_000,
        px in -5.5..5.5f64, py in -5.5..5.5f64, theta in -7.0..7.0f64,
        n in 1usize..361,
    ) {
        let (world, _) = height_world(seed);
        let inside = world[1..].iter().any(|b| {
            let (lo, hi) = (b.vertices()[0], b.vertices()[2]);
            px >= lo[0] && px <= hi[0] && py >= lo[1] && py <= hi[1]
        });
        prop_assume!(!inside);
        let segs = segments(&world);
        let one = brute_lidar([px, py], theta, &seen_from([px, py], &segs, false), n, 25.0);
        let two = brute_lidar([px, py], theta, &seen_from([px, py], &segs, true), n, 25.0);
        prop_assert_eq!(&one, &two);
        let pose = Pose { px, py, theta, radius: 0.2 };
        prop_assert_eq!(scan(&pose, &Edges::new(&world), n, 25.0), two);
    }

    #[test]
    fn sense_is_detect_and_lidar(
        seed in 0u64..1_000_000,
        px in -5.5..5.5f64, py in -5.5..5.5f64, theta in -7.0..7.0f64,
        occ in 1u32..200, lid in 1u32..200, same in any::<bool>(),
        occ_range in 0.5..30.0f64, lid_range in 0.5..30.0f64,
    ) {
        let (world, humans) = height_world(seed);
        let edges = Edges::new(&world);
        let lid = if same { occ } else { lid };
        let cfg = SensorConfig {
            occlusion: Some(Rays { rays: occ, range: occ_range }),
            lidar: Some(Rays { rays: lid, range: lid_range }),
            ..SensorConfig::default()
        };
        let pose = Pose { px, py, theta, radius: 0.2 };
        let (mut mask, mut out) = (Vec::new(), Vec::new());
        let seen = sense(&pose, &humans, &cfg, &edges, &mut Scratch::default(), &mut mask, &mut out);
        prop_assert_eq!(&mask, &mask_of(&pose, &humans, &cfg, &edges));
        prop_assert_eq!(seen, mask.iter().filter(|&&m| m).count());
        prop_assert_eq!(out, scan(&pose, &edges, lid as usize, lid_range));
    }
}

/// NaN or infinite poses and humans, and fans a config would refuse, give some answer and
/// never a panic (nor an integer overflow in a debug build).
#[test]
fn non_finite_inputs_never_panic() {
    let (world, humans) = height_world(5);
    let edges = Edges::new(&world);
    let bad = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e300];
    let cfg = SensorConfig::height();
    let (mut mask, mut out, mut scratch) = (Vec::new(), Vec::new(), Scratch::default());
    for &x in &bad {
        for pose in [
            Pose {
                px: x,
                ..robot(0.0)
            },
            Pose {
                theta: x,
                ..robot(0.0)
            },
            Pose {
                radius: x,
                ..robot(0.0)
            },
        ] {
            sense(
                &pose,
                &humans,
                &cfg,
                &edges,
                &mut scratch,
                &mut mask,
                &mut out,
            );
            assert_eq!((mask.len(), out.len()), (8, 180));
        }
        let mut hs = humans.clone();
        hs[0].px = x;
        hs[1].radius = x;
        sense(
            &robot(0.3),
            &hs,
            &cfg,
            &edges,
            &mut scratch,
            &mut mask,
            &mut out,
        );
        assert_eq!(mask.len(), 8);
        assert!(out.iter().all(|d| (0.0..=25.0).contains(d)), "{out:?}");
    }
    let zero = SensorConfig {
        occlusion: Some(Rays {
            rays: 0,
            range: 25.0,
        }),
        lidar: Some(Rays {
            rays: 0,
            range: 25.0,
        }),
        ..SensorConfig::default()
    };
    assert_eq!(
        sense(
            &robot(0.0),
            &humans,
            &zero,
            &edges,
            &mut scratch,
            &mut mask,
            &mut out
        ),
        0
    );
    assert!(out.is_empty());
}
