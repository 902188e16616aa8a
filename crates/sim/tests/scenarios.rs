//! Scenarios as data: every built-in loads, validates and runs under the scripted robots;
//! their worlds hold what their files say (obstacles, walls, crowd ranges, sensors); bad
//! scenario files are refused naming the file and the field.

use herd_sim::scenarios::{self, Scenario};
use herd_sim::spawn::clear_of;
use herd_sim::{CrowdEnv, EnvConfig, Event, LinearPolicy, OrcaPolicy, Outcome, Phase, evaluate};

fn world(name: &str) -> EnvConfig {
    scenarios::env_config(name, &toml::Table::new()).unwrap()
}

#[test]
fn every_builtin_scenario_loads_and_runs_episodes_with_each_scripted_robot() {
    let all = scenarios::builtin();
    let names: Vec<&str> = all.iter().map(|s| s.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "circle_crossing",
            "square_crossing",
            "dsrnn",
            "crowdnav_pp",
            "height",
            "hallway",
            "doorway",
            "lounge"
        ]
    );
    for s in &all {
        assert!(!s.description.is_empty() && !s.description.contains('\n'));
        let cfg = s.world(&toml::Table::new()).unwrap();
        for policy in [
            &mut LinearPolicy as &mut dyn herd_sim::RobotPolicy,
            &mut OrcaPolicy::new(0.0),
        ] {
            let m = evaluate(&cfg, policy, Phase::Test, 0..10, &mut []).unwrap();
            assert_eq!(m.episodes, 10, "{}", s.name);
            let sum = m.success_rate + m.collision_rate + m.timeout_rate;
            assert!((sum - 1.0).abs() < 1e-12, "{}", s.name);
            if cfg.obstacles.any() {
                let split = m.collision_human_rate.unwrap()
                    + m.collision_obstacle_rate.unwrap()
                    + m.collision_wall_rate.unwrap();
                assert!((split - m.collision_rate).abs() < 1e-12, "{}", s.name);
            } else {
                assert_eq!(m.collision_human_rate, None, "{}", s.name);
            }
        }
    }
}

#[test]
fn circle_crossing_by_name_is_the_default_world() {
    let mut by_name = world("circle_crossing");
    assert_eq!(by_name.name.as_deref(), Some("circle_crossing"));
    by_name.name = None;
    assert_eq!(by_name, EnvConfig::default());
    let mut table = toml::Table::new();
    table.insert("scenario".into(), "circle_crossing".into());
    scenarios::resolve_env_table(&mut table).unwrap();
    let cfg = scenarios::deserialize(table).unwrap();
    assert_eq!(
        cfg,
        EnvConfig::default(),
        "CrowdNav's placements need no file"
    );
}

#[test]
fn height_draws_its_crowd_boxes_and_robot_by_its_rules() {
    let cfg = world("height");
    let mut env = CrowdEnv::new(cfg.clone());
    let mut counts = std::collections::BTreeSet::new();
    for case in 0..40 {
        env.reset(Phase::Test, case).unwrap();
        let n = env.humans().len();
        let statics = env.static_humans();
        assert!(
            (5..=9).contains(&(n - statics)) && statics <= 2,
            "case {case}"
        );
        counts.insert(n);
        // The wall and 8-12 boxes.
        let walls = env.walls().filter(|&w| w).count();
        assert_eq!(walls, 1);
        assert!((9..=13).contains(&env.obstacles().len()), "case {case}");
        let r = env.robot();
        let d = (r.gx - r.px).hypot(r.gy - r.py);
        assert!((5.0..=6.0).contains(&d), "robot start–goal {d}");
        assert!(env.lidar().unwrap().len() == 180);
        assert!(env.detected().unwrap().len() == n);
        // Static humans stand on their goal; nobody starts in an obstacle.
        let placed = env.obstacles();
        for (i, h) in env.humans().iter().enumerate() {
            assert!(
                clear_of(placed, [h.px, h.py], h.radius),
                "case {case} human {i}"
            );
            if i >= n - statics {
                assert_eq!((h.px, h.py), (h.gx, h.gy));
            }
            let to_robot = (h.px - r.px).hypot(h.py - r.py);
            assert!(
                to_robot >= 3.0,
                "case {case}: human {i} {to_robot} m from the robot"
            );
        }
    }
    assert!(counts.len() > 3, "crowd sizes drawn: {counts:?}");
}

#[test]
fn static_humans_never_move() {
    let cfg = world("height");
    let mut env = CrowdEnv::new(cfg);
    let case = (0..50)
        .find(|&k| {
            env.reset(Phase::Test, k).unwrap();
            env.static_humans() > 0
        })
        .unwrap();
    env.reset(Phase::Test, case).unwrap();
    let first = env.humans().len() - env.static_humans();
    let before: Vec<_> = env.humans()[first..].to_vec();
    for _ in 0..30 {
        let r = env.step(&herd_sim::Action::Delta { dv: 0.05, dr: 0.0 });
        if r.done {
            break;
        }
    }
    assert_eq!(&env.humans()[first..], &before[..]);
}

#[test]
fn a_robot_driving_into_a_wall_collides_with_the_wall_not_a_human() {
    let mut cfg = world("hallway");
    cfg.humans = 0;
    let mut env = CrowdEnv::new(cfg);
    env.reset(Phase::Test, 0).unwrap();
    let mut last = Event::Nothing;
    for _ in 0..20 {
        let r = env.step(&herd_sim::Action::XY { vx: 0.0, vy: 1.0 });
        last = r.event;
        if r.done {
            break;
        }
    }
    assert_eq!(last, Event::CollisionWall);
    assert_eq!(last.outcome(), Some(Outcome::Collision));
}

#[test]
fn a_robot_driving_into_a_box_collides_with_an_obstacle() {
    let mut cfg = world("lounge");
    cfg.humans = 0;
    let mut env = CrowdEnv::new(cfg);
    env.reset(Phase::Test, 0).unwrap();
    // From (-4, -4) up to the sofa [-3, -1.8]–[-2.2, 1.8]: right 1.4 m, then up.
    let mut last = Event::Nothing;
    for k in 0..40 {
        let a = if k < 6 {
            herd_sim::Action::XY { vx: 1.0, vy: 0.0 }
        } else {
            herd_sim::Action::XY { vx: 0.0, vy: 1.0 }
        };
        let r = env.step(&a);
        last = r.event;
        if r.done {
            break;
        }
    }
    assert_eq!(last, Event::CollisionObstacle);
}

#[test]
fn orca_humans_keep_out_of_the_walls() {
    let cfg = world("hallway");
    let mut env = CrowdEnv::new(cfg);
    for case in 0..5 {
        env.reset(Phase::Test, case).unwrap();
        for _ in 0..80 {
            if env.step(&herd_sim::Action::STOP).done {
                break;
            }
            for h in env.humans() {
                assert!(h.py.abs() + h.radius <= 1.5 + 0.05, "case {case}: {h:?}");
            }
        }
    }
}

#[test]
fn a_sensor_range_masks_far_humans_in_the_observation() {
    let cfg = world("crowdnav_pp");
    let mut env = CrowdEnv::new(cfg);
    env.reset(Phase::Test, 3).unwrap();
    let detected = env.detected().unwrap().iter().filter(|&&d| d).count();
    assert!(
        detected < env.humans().len(),
        "some of 20 humans are beyond 5 m"
    );
    assert_eq!(env.observation().humans.len(), detected);
    assert_eq!(env.human_observables().len(), env.humans().len());
}

#[test]
fn scenarios_are_deterministic_and_differ_by_seed() {
    for name in ["height", "dsrnn", "doorway"] {
        let cfg = world(name);
        let a = herd_sim::scenario::generate(&cfg, 1000).unwrap();
        let b = herd_sim::scenario::generate(&cfg, 1000).unwrap();
        let c = herd_sim::scenario::generate(&cfg, 1001).unwrap();
        assert_eq!(a, b, "{name}");
        assert_ne!(a.humans, c.humans, "{name}");
    }
}

fn parse_err(text: &str) -> String {
    scenarios::parse(text, "bad.toml").unwrap_err().to_string()
}

#[test]
fn bad_scenario_files_are_refused_naming_the_file_and_the_field() {
    let head = "name = \"x\"\ndescription = \"y\"\n";
    let cases = [
        (format!("{head}[env]\nhumanz = 3\n"), "humanz"),
        (
            format!("{head}[env.obstacles]\nboxes = [[1, 1, 0, 2]]\n"),
            "env.obstacles.boxes[0]",
        ),
        (
            format!("{head}[env.obstacles]\npolygons = [[[0, 0], [1, 1], [1, 0], [0, 1]]]\n"),
            "env.obstacles.polygons[0]",
        ),
        (
            format!("{head}[env.sensor]\nlidar = {{ rays = 0, range = 5.0 }}\n"),
            "lidar",
        ),
        (
            format!(
                "{head}[env.spawn.robot]\nrule = \"fixed\"\nstart = [0.0, 0.0]\ngoal = [1.0, 1.0]\n[env.obstacles]\nboxes = [[-1, -1, 1, 1]]\n"
            ),
            "robot",
        ),
        (
            format!("{head}[env.spawn.humans]\nrule = \"spiral\"\n"),
            "spiral",
        ),
        (
            format!("{head}[env]\nhuman_model = \"helbing\"\n"),
            "helbing",
        ),
        (
            format!("{head}[env]\nmin_humans = 7\nhumans = 5\n"),
            "env.min_humans",
        ),
        ("description = \"y\"\n".to_string(), "name"),
    ];
    for (text, field) in cases {
        let e = parse_err(&text);
        assert!(e.contains("bad.toml") && e.contains(field), "{field}: {e}");
    }
}

#[test]
fn a_crowd_too_large_for_a_room_is_refused_with_the_count_that_fits() {
    let mut t = toml::Table::new();
    t.insert("humans".into(), toml::Value::Integer(200));
    let e = scenarios::env_config("hallway", &t)
        .unwrap_err()
        .to_string();
    assert!(e.contains("env.humans") && e.contains("at most"), "{e}");
}

#[test]
fn unknown_scenarios_name_the_built_ins() {
    let e = scenarios::load("atrium").unwrap_err().to_string();
    assert!(e.contains("height") && e.contains("lounge"), "{e}");
    let _: Vec<Scenario> = scenarios::builtin();
}

/// A world of `n` humans on the default circle with these goal changes, robot parked far
/// away so it never ends the episode early.
fn goal_world(goals: &str, dt: f64) -> CrowdEnv {
    let text = format!(
        "name = \"g\"\ndescription = \"goals\"\n[env]\ntime_step = {dt}\ntime_limit = 200.0\n\
         humans = 4\n[env.spawn.robot]\nrule = \"fixed\"\nstart = [30.0, 30.0]\ngoal = [60.0, 60.0]\n\
         [env.goals]\n{goals}\n"
    );
    let cfg = scenarios::parse(&text, "goals.toml")
        .unwrap()
        .world(&toml::Table::new())
        .unwrap();
    let mut env = CrowdEnv::new(cfg);
    env.reset(Phase::Test, 0).unwrap();
    env
}

fn goals(env: &CrowdEnv) -> Vec<(f64, f64)> {
    env.humans().iter().map(|h| (h.gx, h.gy)).collect()
}

/// The steps (1-based) after which some goal changed, in `steps` steps.
fn changes(env: &mut CrowdEnv, steps: usize) -> Vec<usize> {
    let mut at = Vec::new();
    for k in 1..=steps {
        let before = goals(env);
        env.step(&herd_sim::Action::STOP);
        if goals(env) != before {
            at.push(k);
        }
    }
    at
}

#[test]
fn random_goal_changes_fire_only_at_multiples_of_the_period() {
    let mut env = goal_world("random_every = 5.0\nrandom_p = 1.0", 0.25);
    let at = changes(&mut env, 100);
    assert_eq!(at, [20, 40, 60, 80, 100], "every 5 s at dt 0.25");
    let mut env = goal_world("random_every = 5.0\nrandom_p = 1.0", 0.1);
    assert_eq!(changes(&mut env, 100), [50, 100], "every 5 s at dt 0.1");
    // The successors' float test t % 5 == 0 never holds with dt = 0.1 (WORLDS.md §5).
    let mut env = goal_world(
        "random_every = 5.0\nrandom_p = 1.0\nexact_time_quirk = true",
        0.1,
    );
    assert_eq!(changes(&mut env, 100), Vec::<usize>::new());
    let mut env = goal_world("random_every = 5.0\nrandom_p = 0.0", 0.25);
    assert_eq!(
        changes(&mut env, 100),
        Vec::<usize>::new(),
        "p = 0 never changes"
    );
}

#[test]
fn a_human_at_its_goal_gets_a_new_one_or_is_replaced_or_stays() {
    let walk = |rule: &str| {
        let mut env = goal_world(&format!("at_goal = \"{rule}\""), 0.25);
        let start: Vec<_> = env.humans().iter().map(|h| (h.px, h.py)).collect();
        let first = goals(&env);
        let mut jumps = 0;
        for _ in 0..200 {
            let before: Vec<_> = env.humans().iter().map(|h| (h.px, h.py)).collect();
            env.step(&herd_sim::Action::STOP);
            for (b, h) in before.iter().zip(env.humans()) {
                if (h.px - b.0).hypot(h.py - b.1) > 1.0 {
                    jumps += 1;
                }
            }
        }
        (start, first, goals(&env), jumps)
    };
    let (_, first, last, jumps) = walk("stay");
    assert_eq!(first, last);
    assert_eq!(jumps, 0);
    let (_, first, last, jumps) = walk("new_goal");
    assert_ne!(first, last, "arrivals got new goals");
    assert_eq!(jumps, 0, "nobody teleports");
    let (_, _, _, jumps) = walk("replace");
    assert!(jumps > 0, "an arrival is replaced by a human elsewhere");
}

/// The bug: Python's `render()` framed every world by CrowdNav's frame (± 7 m), cutting
/// the hallway's ends and HEIGHT's walls off.
#[test]
fn the_view_extent_shows_the_walls_and_keeps_crowdnavs_frame() {
    assert_eq!(
        EnvConfig::default().view_extent(),
        7.0,
        "max(4, 10 / 2) + 2, as before"
    );
    assert_eq!(world("hallway").view_extent(), 7.5);
    assert_eq!(world("height").view_extent(), 6.5);
    assert!(world("crowdnav_pp").view_extent() >= 8.49 + 2.0);
}
