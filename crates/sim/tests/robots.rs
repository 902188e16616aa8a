//! The robots of DS-RNN, CrowdNav++ and HEIGHT (`dsrnn_unicycle`, `crowdnav_pp_unicycle`,
//! `turtlebot`) on hand-worked cases, their fits, action set and continuous commands, and the
//! holonomic and unicycle robots moving exactly as the formulas of `kinematics`' module doc.

use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, TAU};

use herd_sim::batch::continuous_action;
use herd_sim::kinematics::{DSRNN_STILL_TURN, signed_speed};
use herd_sim::{
    Action, ActionSpace, Autoreset, Command, CrowdEnv, EnvConfig, FullState, Kinematics,
    LinearPolicy, ObsLayout, Outcome, Phase, Worlds, run_episode,
};

const DT: f64 = 0.25;

/// A robot at (px, py) with heading θ, moving at signed speed `v` along it, v_pref 1.
fn robot(px: f64, py: f64, theta: f64, v: f64, omega: f64) -> FullState {
    FullState {
        px,
        py,
        vx: v * theta.cos(),
        vy: v * theta.sin(),
        radius: 0.3,
        gx: 0.0,
        gy: 4.0,
        v_pref: 1.0,
        theta,
        omega,
    }
}

fn close(a: f64, b: f64, what: &str) {
    assert!((a - b).abs() < 1e-12, "{what}: {a} != {b}");
}

fn delta(dv: f64, dr: f64) -> Action {
    Action::Delta { dv, dr }
}

#[test]
fn dsrnn_unicycle_drives_the_exact_arc() {
    // v = 0.5 + 0.1 = 0.6, R = 0.6 / (0.1 / 0.25) = 1.5 about the centre (1, 3.5).
    let r = robot(1.0, 2.0, 0.0, 0.5, 0.0);
    let n = Kinematics::DsrnnUnicycle.propagate(&r, &delta(0.1, 0.1), DT);
    close(n.px, 1.1497501249702422, "px"); // 1 + 1.5·sin 0.1
    close(n.py, 2.0074937520829614, "py"); // 2 + 1.5·(1 − cos 0.1)
    close(n.theta, 0.1, "theta");
    close(n.vx, 0.5970024991668155, "vx"); // 0.6·cos 0.1
    close(n.vy, 0.05990004998809689, "vy");
    close(n.omega, 0.4, "omega"); // Δθ/dt
    close((n.px - 1.0).hypot(n.py - 3.5), 1.5, "on the circle");
    close(signed_speed(&n), 0.6, "speed");
}

#[test]
fn dsrnn_unicycle_does_not_move_when_the_turn_is_below_1e_4() {
    // DS-RNN's quirk: |Δθ| < 1e-4 gives R = 0; the robot turns and reports its speed.
    let r = robot(1.0, 2.0, 0.3, 0.5, 0.0);
    for dr in [0.0, 5e-5, -9.9e-5] {
        let n = Kinematics::DsrnnUnicycle.propagate(&r, &delta(0.1, dr), DT);
        assert_eq!(
            (n.px, n.py),
            (r.px, r.py),
            "Δθ = {dr} must not move the robot"
        );
        close(n.theta, 0.3 + dr, "theta");
        close(signed_speed(&n), 0.6, "speed");
    }
    // At the threshold it moves: |Δθ| < 1e-4 is the test, as in DS-RNN.
    let n = Kinematics::DsrnnUnicycle.propagate(&r, &delta(0.1, DSRNN_STILL_TURN), DT);
    let chord = (n.px - r.px).hypot(n.py - r.py);
    assert!(
        (chord - 0.6 * DT).abs() < 1e-9,
        "chord ≈ arc at 1e-4: {chord}"
    );
    assert_eq!(DSRNN_STILL_TURN, 1e-4);
}

#[test]
fn dsrnn_unicycle_clips_its_changes_and_its_speed_to_v_pref() {
    let r = robot(0.0, 0.0, 0.0, 0.0, 0.0);
    assert_eq!(
        Kinematics::DsrnnUnicycle.fit(&delta(0.5, -0.5), 0.0),
        delta(0.1, -0.1)
    );
    let n = Kinematics::DsrnnUnicycle.propagate(&r, &delta(0.5, -0.5), DT);
    let m = Kinematics::DsrnnUnicycle.propagate(&r, &delta(0.1, -0.1), DT);
    assert_eq!(n, m);
    // v = clip(0.95 + 0.1, −1, 1) = 1 (DS-RNN clips to ±v_pref), and −1 backwards.
    let fast = robot(0.0, 0.0, 0.0, 0.95, 0.0);
    let n = Kinematics::DsrnnUnicycle.propagate(&fast, &delta(0.1, 0.05), DT);
    close(signed_speed(&n), 1.0, "forward limit");
    let back = robot(0.0, 0.0, 0.0, -0.95, 0.0);
    let n = Kinematics::DsrnnUnicycle.propagate(&back, &delta(-0.1, 0.05), DT);
    close(signed_speed(&n), -1.0, "backward limit");
    // θ is kept modulo 2π.
    let r = robot(0.0, 0.0, TAU - 0.05, 0.5, 0.0);
    let n = Kinematics::DsrnnUnicycle.propagate(&r, &delta(0.0, 0.1), DT);
    close(n.theta, 0.05, "theta wraps");
}

#[test]
fn crowdnav_pp_unicycle_has_its_own_limits() {
    let k = Kinematics::CrowdnavPpUnicycle;
    assert_eq!(k.fit(&delta(0.5, -0.5), 0.0), delta(0.087, -0.06));
    assert_eq!(k.fit(&delta(-0.5, 0.5), 0.0), delta(-0.1, 0.06));
    // From rest facing +y: v = 0.087, R = 0.087 / (−0.06 / 0.25) = −0.3625.
    let r = robot(0.0, 0.0, FRAC_PI_2, 0.0, 0.0);
    let n = k.propagate(&r, &delta(0.5, -0.5), DT);
    close(n.px, 0.0006523042734885021, "px"); // 0.3625·(1 − cos 0.06)
    close(n.py, 0.021736952348798688, "py"); // 0.3625·sin 0.06
    close(n.theta, FRAC_PI_2 - 0.06, "theta");
    close(signed_speed(&n), 0.087, "speed");
}

#[test]
fn turtlebot_drives_straight_and_on_arcs() {
    let k = Kinematics::Turtlebot;
    let r = robot(0.0, 0.0, 0.0, 0.0, 0.0);
    let n = k.propagate(&r, &delta(0.05, 0.0), DT);
    close(n.px, 0.0125, "straight px");
    assert_eq!((n.py, n.theta, n.omega), (0.0, 0.0, 0.0));
    close(n.vx, 0.05, "vx");
    // v = 0.5, ω = 1 from (0.45, 0.9): R = 0.5, θ' = 0.25.
    let r = robot(0.0, 0.0, 0.0, 0.45, 0.9);
    let n = k.propagate(&r, &delta(0.05, 0.1), DT);
    close(n.px, 0.12370197962726147, "arc px"); // 0.5·sin 0.25
    close(n.py, 0.015543789144677633, "arc py"); // 0.5·(1 − cos 0.25)
    close(n.theta, 0.25, "theta");
    close(n.omega, 1.0, "omega");
    close(signed_speed(&n), 0.5, "speed");
    // An ω of rounding size is a straight line, not a division by nearly 0.
    let r = robot(0.0, 0.0, 0.0, 0.4, 0.0);
    let n = k.propagate(&r, &delta(0.0, 2.7e-17), DT);
    close(n.px, 0.1, "tiny ω px");
    close(n.py, 0.0, "tiny ω py");
}

#[test]
fn turtlebot_clips_speed_omega_and_changes() {
    let k = Kinematics::Turtlebot;
    assert_eq!(k.fit(&delta(0.2, -0.3), 0.0), delta(0.05, -0.1));
    let r = robot(0.0, 0.0, 1.0, 0.48, 0.95);
    let n = k.propagate(&r, &delta(0.2, 0.3), DT);
    close(signed_speed(&n), 0.5, "v ≤ 0.5");
    close(n.omega, 1.0, "ω ≤ 1");
    let r = robot(0.0, 0.0, 1.0, -0.48, -0.95);
    let n = k.propagate(&r, &delta(-0.2, -0.3), DT);
    close(signed_speed(&n), -0.5, "v ≥ −0.5");
    close(n.omega, -1.0, "ω ≥ −1");
}

#[test]
fn turtlebot_action_set_is_heights_nine_in_its_order() {
    let want = [
        (0.05, 0.1),
        (0.05, 0.0),
        (0.05, -0.1),
        (0.0, 0.1),
        (0.0, 0.0),
        (0.0, -0.1),
        (-0.05, 0.1),
        (-0.05, 0.0),
        (-0.05, -0.1),
    ];
    let got = ActionSpace::Turtlebot.build(1.0);
    let want: Vec<Action> = want.iter().map(|&(dv, dr)| delta(dv, dr)).collect();
    assert_eq!(got, want);
    assert_eq!(
        ActionSpace::Turtlebot.build(0.3),
        want,
        "independent of v_pref"
    );
    assert_eq!(ActionSpace::Turtlebot.kinematics(), Kinematics::Turtlebot);
    assert_eq!(ActionSpace::Turtlebot.as_str(), "turtlebot");
}

#[test]
fn xy_commands_fit_robots_of_changes() {
    let dt = DT;
    let rest = robot(0.0, 0.0, 0.0, 0.0, 0.0);
    // Asked to go +y at 1 m/s from rest facing +x: the largest turn left and speed-up.
    let xy = Action::XY { vx: 0.0, vy: 1.0 };
    let d = Kinematics::DsrnnUnicycle;
    assert_eq!(d.fit_state(&xy, &rest, dt), delta(0.1, 0.1));
    let p = Kinematics::CrowdnavPpUnicycle;
    assert_eq!(p.fit_state(&xy, &rest, dt), delta(0.087, 0.06));
    // Straight ahead: the nearest turn that moves a DS-RNN robot at all is 1e-4.
    let ahead = Action::XY { vx: 1.0, vy: 0.0 };
    assert_eq!(d.fit_state(&ahead, &rest, dt), delta(0.1, DSRNN_STILL_TURN));
    let n = d.propagate(&rest, &ahead, dt);
    assert!(n.px > 0.024, "the fitted command moves the robot: {n:?}");
    // Slowing down toward the command's speed; a small turn right stays as it is.
    let fast = robot(0.0, 0.0, 0.0, 0.8, 0.0);
    let slow = Action::XY {
        vx: 0.5 * 0.02f64.cos(),
        vy: -0.5 * 0.02f64.sin(),
    };
    let Action::Delta { dv, dr } = d.fit_state(&slow, &fast, dt) else {
        panic!("a DS-RNN robot follows Delta");
    };
    close(dv, -0.1, "dv");
    close(dr, -0.02, "dr");
    // TurtleBot from rest: ω* = min(π/2 / 0.25, √(2·0.4·π/2), 1) = 1, so Δω = +0.1.
    let t = Kinematics::Turtlebot;
    assert_eq!(t.fit_state(&xy, &rest, dt), delta(0.05, 0.1));
    // Braking: a quarter turn left, already turning at 1 rad/s, with 0.05 rad to go:
    // ω* = min(0.2, √(2·0.4·0.05) = 0.2, 1) = 0.2 → Δω = clip(0.2 − 1) = −0.1.
    let turning = robot(0.0, 0.0, FRAC_PI_2 - 0.05, 0.3, 1.0);
    let Action::Delta { dv, dr } = t.fit_state(&xy, &turning, dt) else {
        panic!("a TurtleBot follows Delta");
    };
    close(dv, 0.05, "dv");
    close(dr, -0.1, "dr");
    // Stop: slow down and stop turning, at the limits.
    let moving = robot(0.0, 0.0, 0.0, 0.3, 0.5);
    assert_eq!(t.fit_state(&Action::STOP, &moving, dt), delta(-0.05, -0.1));
    // A Rot command is a velocity too: speed v toward θ + r.
    let rot = Action::Rot {
        v: 1.0,
        r: FRAC_PI_2,
    };
    assert_eq!(d.fit_state(&rot, &rest, dt), delta(0.1, 0.1));
    // The heading-only fit leaves what needs the speed to propagate.
    assert_eq!(d.fit(&xy, 0.0), xy);
}

#[test]
fn linear_policy_drives_every_robot_to_its_goal() {
    for k in [
        Kinematics::Holonomic,
        Kinematics::Unicycle,
        Kinematics::DsrnnUnicycle,
        Kinematics::CrowdnavPpUnicycle,
        Kinematics::Turtlebot,
    ] {
        let cfg = EnvConfig {
            humans: 0,
            kinematics: k,
            ..EnvConfig::default()
        };
        let mut env = CrowdEnv::new(cfg);
        let (s, _) = run_episode(&mut env, &mut LinearPolicy, Phase::Test, 0, false).unwrap();
        assert_eq!(s.outcome, Outcome::ReachGoal, "{}", k.as_str());
    }
}

#[test]
fn holonomic_and_unicycle_move_as_the_module_doc_says() {
    let r = FullState {
        vx: 0.1,
        vy: -0.2,
        ..robot(1.0, 2.0, 6.0, 0.0, 0.0)
    };
    // Holonomic: p ← p + a·dt, v ← a; a Rot moves along θ + r without turning.
    let n = Kinematics::Holonomic.propagate(&r, &Action::XY { vx: 0.3, vy: -0.4 }, DT);
    assert_eq!((n.px, n.py), (1.0 + 0.3 * DT, 2.0 + -0.4 * DT));
    assert_eq!((n.vx, n.vy, n.theta, n.omega), (0.3, -0.4, 6.0, 0.0));
    let n = Kinematics::Holonomic.propagate(&r, &Action::Rot { v: 0.7, r: 0.5 }, DT);
    let (vx, vy) = (0.7 * 6.5f64.cos(), 0.7 * 6.5f64.sin());
    assert_eq!(
        (n.px, n.py, n.vx, n.vy),
        (1.0 + vx * DT, 2.0 + vy * DT, vx, vy)
    );
    assert_eq!(n.theta, 6.0);
    // Unicycle: θ ← θ + r, p ← p + v·(cos θ, sin θ)·dt, θ mod 2π, v ← v·(cos θ, sin θ).
    for (v, turn, applied) in [
        (0.7, 0.5, 0.5),
        (0.4, 2.0, FRAC_PI_4),
        (0.4, -1.0, -FRAC_PI_4),
    ] {
        let n = Kinematics::Unicycle.propagate(&r, &Action::Rot { v, r: turn }, DT);
        let th = 6.0 + applied;
        assert_eq!(n.px, 1.0 + th.cos() * v * DT);
        assert_eq!(n.py, 2.0 + th.sin() * v * DT);
        let wrapped = th.rem_euclid(TAU);
        assert_eq!(
            (n.theta, n.vx, n.vy),
            (wrapped, v * wrapped.cos(), v * wrapped.sin())
        );
        assert_eq!(n.omega, 0.0);
    }
    // XY to a unicycle: turn toward the velocity (within ±π/4) and drive at its speed.
    let xy = Action::XY { vx: 0.0, vy: 0.5 };
    let fitted = Kinematics::Unicycle.fit(&xy, 0.0);
    assert_eq!(
        fitted,
        Action::Rot {
            v: 0.5,
            r: FRAC_PI_4
        }
    );
    assert_eq!(
        Kinematics::Unicycle.propagate(&r, &xy, DT),
        Kinematics::Unicycle.propagate(&r, &Kinematics::Unicycle.fit(&xy, r.theta), DT)
    );
}

#[test]
fn delta_commands_for_holonomic_and_unicycle_robots() {
    // Holonomic: speed ‖v‖ + dv (within [0, v_pref]) along the motion turned by dr.
    let r = FullState {
        vx: 0.3,
        vy: 0.4,
        ..robot(0.0, 0.0, 0.0, 0.0, 0.0)
    };
    let n = Kinematics::Holonomic.propagate(&r, &delta(0.1, 0.0), DT);
    close(n.vx, 0.36, "vx");
    close(n.vy, 0.48, "vy");
    assert_eq!(n.theta, 0.0, "a holonomic robot does not turn");
    let n = Kinematics::Holonomic.propagate(&r, &delta(0.9, FRAC_PI_2), DT);
    close(n.vx, -0.8, "capped at v_pref, turned left: vx");
    close(n.vy, 0.6, "vy");
    // Unicycle: Rot { v: clamp(s + dv, ±v_pref), r: clamp(dr, ±π/4) }.
    let u = robot(0.0, 0.0, 0.0, 0.5, 0.0);
    assert_eq!(
        Kinematics::Unicycle.fit_state(&delta(0.1, 0.2), &u, DT),
        Action::Rot { v: 0.6, r: 0.2 }
    );
    assert_eq!(
        Kinematics::Unicycle.fit_state(&delta(0.7, -1.0), &u, DT),
        Action::Rot {
            v: 1.0,
            r: -FRAC_PI_4
        }
    );
    // Action::velocity_from starts from the signed speed; velocity from rest.
    close(delta(0.1, 0.0).velocity_from(&u).0, 0.6, "velocity_from");
    assert_eq!(delta(0.1, 0.0).velocity(0.0), (0.1, 0.0));
}

#[test]
fn continuous_commands_scale_to_the_limits_of_changes() {
    let pp = Kinematics::CrowdnavPpUnicycle;
    assert_eq!(continuous_action(pp, 1.0, 1.0, -1.0), delta(0.087, -0.06));
    assert_eq!(continuous_action(pp, 1.0, -1.0, 1.0), delta(-0.1, 0.06));
    assert_eq!(continuous_action(pp, 1.0, 0.0, 0.0), delta(0.0, 0.0));
    let d = Kinematics::DsrnnUnicycle;
    assert_eq!(continuous_action(d, 1.0, 5.0, -0.5), delta(0.1, -0.05));
    let t = Kinematics::Turtlebot;
    assert_eq!(continuous_action(t, 1.0, 0.5, 0.5), delta(0.025, 0.05));
}

#[test]
fn mismatched_action_sets_are_refused() {
    let err = ActionSpace::Turtlebot
        .check(Kinematics::Holonomic, "policy.action_space")
        .unwrap_err();
    assert!(err.contains("policy.action_space = \"turtlebot\""), "{err}");
    assert!(err.contains("env.kinematics = \"turtlebot\""), "{err}");
    let err = ActionSpace::Paper
        .check(Kinematics::Turtlebot, "policy.action_space")
        .unwrap_err();
    assert!(err.contains("use \"turtlebot\""), "{err}");
    let err = ActionSpace::Turtlebot
        .check(Kinematics::DsrnnUnicycle, "policy.action_space")
        .unwrap_err();
    assert!(err.contains("continuous"), "{err}");
    assert!(
        ActionSpace::Turtlebot
            .check(Kinematics::Turtlebot, "a")
            .is_ok()
    );
    // A world refuses them at construction; the matching pair and continuous commands pass.
    let world = |k, command| {
        let cfg = EnvConfig {
            kinematics: k,
            ..EnvConfig::default()
        };
        Worlds::new(&cfg, 1, ObsLayout::Rows, command, Autoreset::NextStep)
    };
    let Err(refused) = world(
        Kinematics::Holonomic,
        Command::Discrete(ActionSpace::Turtlebot),
    ) else {
        panic!("turtlebot actions for a holonomic robot must be refused");
    };
    let msg = refused.to_string();
    assert!(msg.contains("action_space"), "{msg}");
    assert!(world(Kinematics::Turtlebot, Command::Discrete(ActionSpace::Paper)).is_err());
    assert!(
        world(
            Kinematics::Turtlebot,
            Command::Discrete(ActionSpace::Turtlebot)
        )
        .is_ok()
    );
    assert!(world(Kinematics::CrowdnavPpUnicycle, Command::Continuous).is_ok());
}
