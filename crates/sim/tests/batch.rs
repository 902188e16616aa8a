//! `Worlds`, the core of the Python envs: seeds, autoreset and refusals.

use herd_sim::batch::continuous_action;
use herd_sim::observe::ROW;
use herd_sim::{
    ActionSpace, Autoreset, Command, Commands, CrowdEnv, EnvConfig, ObsLayout, ObsOut, OrcaPolicy,
    Phase, RobotPolicy, Worlds, run_episode,
};

fn worlds(n: usize, autoreset: Autoreset) -> Worlds {
    let cfg = EnvConfig::default();
    Worlds::new(
        &cfg,
        n,
        ObsLayout::Rows,
        Command::Discrete(ActionSpace::Paper),
        autoreset,
    )
    .unwrap()
}

/// Steps `w` for `steps` steps with the action `(step·7 + world) mod 9`, returning every
/// observation and reward.
fn trajectory(w: &mut Worlds, seeds: &[u64], first: usize, steps: usize) -> (Vec<f32>, Vec<f64>) {
    let n = w.len();
    for (i, &s) in seeds.iter().enumerate() {
        w.seed(i, s);
        w.reset(i, None).unwrap();
    }
    let mut obs = vec![0f32; n * 5 * ROW];
    let (mut all_obs, mut rewards) = (Vec::new(), Vec::new());
    for t in 0..steps {
        let actions: Vec<i64> = (0..n).map(|i| ((t * 7 + i + first) % 9) as i64).collect();
        w.step(
            Commands::Discrete(&actions),
            &mut ObsOut::Rows(&mut obs),
            None,
        )
        .unwrap();
        all_obs.extend_from_slice(&obs);
        rewards.extend_from_slice(&w.out().reward);
    }
    (all_obs, rewards)
}

#[test]
fn world_i_of_worlds_seeded_s_plus_i_plays_what_a_single_world_seeded_s_plus_i_plays() {
    let steps = 300; // several episodes each, through NEXT_STEP resets
    let (obs, rewards) = trajectory(
        &mut worlds(4, Autoreset::NextStep),
        &[7, 8, 9, 10],
        0,
        steps,
    );
    for i in 0..4 {
        let (o1, r1) = trajectory(
            &mut worlds(1, Autoreset::NextStep),
            &[7 + i as u64],
            i,
            steps,
        );
        for t in 0..steps {
            let k = 5 * ROW;
            assert_eq!(
                &obs[(t * 4 + i) * k..(t * 4 + i + 1) * k],
                &o1[t * k..(t + 1) * k]
            );
            assert_eq!(rewards[t * 4 + i], r1[t]);
        }
    }
}

#[test]
fn same_seed_gives_the_same_observations_and_another_seed_other_cases() {
    let a = trajectory(&mut worlds(2, Autoreset::SameStep), &[1, 2], 0, 200);
    let b = trajectory(&mut worlds(2, Autoreset::SameStep), &[1, 2], 0, 200);
    let c = trajectory(&mut worlds(2, Autoreset::SameStep), &[3, 4], 0, 200);
    assert!(a == b);
    assert!(a.0 != c.0);
}

#[test]
fn an_out_of_range_action_is_refused_before_any_world_moves() {
    let mut w = worlds(2, Autoreset::NextStep);
    for i in 0..2 {
        w.reset(i, Some((Phase::Test, i as u64))).unwrap();
    }
    let before: Vec<_> = (0..2).map(|i| *w.env(i).robot()).collect();
    let mut obs = vec![0f32; 2 * 5 * ROW];
    let err = w
        .step(
            Commands::Discrete(&[1, 9]),
            &mut ObsOut::Rows(&mut obs),
            None,
        )
        .unwrap_err()
        .to_string();
    assert!(err.contains("action[1]") && err.contains("0..9"), "{err}");
    assert_eq!(
        before,
        (0..2).map(|i| *w.env(i).robot()).collect::<Vec<_>>()
    );
}

#[test]
fn disabled_autoreset_refuses_to_step_an_ended_world_and_same_step_resets_at_once() {
    for mode in [
        Autoreset::Disabled,
        Autoreset::SameStep,
        Autoreset::NextStep,
    ] {
        let mut w = worlds(1, mode);
        w.reset(0, Some((Phase::Test, 0))).unwrap();
        let mut obs = vec![0f32; 5 * ROW];
        let mut fin = vec![0f32; 5 * ROW];
        let mut steps = 0;
        // Standing still until the time limit: a Timeout at step 97.
        while w.ended_summary(0).is_none() {
            w.step(
                Commands::Discrete(&[0]),
                &mut ObsOut::Rows(&mut obs),
                Some(&mut ObsOut::Rows(&mut fin)),
            )
            .unwrap();
            steps += 1;
        }
        assert_eq!(steps, 97);
        assert!(w.out().truncated[0] && !w.out().terminated[0]);
        let next = w.step(Commands::Discrete(&[0]), &mut ObsOut::Rows(&mut obs), None);
        match mode {
            Autoreset::Disabled => assert!(next.unwrap_err().to_string().contains("reset")),
            Autoreset::SameStep => {
                // Already reset by the ending step: this step is the new episode's first.
                next.unwrap();
                assert_eq!(w.summary(0).steps, 1);
                assert_ne!(fin, vec![0f32; 5 * ROW]);
            }
            Autoreset::NextStep => {
                next.unwrap();
                assert_eq!(w.out().event[0], 5, "the reset step");
                assert_eq!(w.out().reward[0], 0.0);
                assert_eq!(w.summary(0).steps, 0);
            }
        }
    }
}

#[test]
fn the_orca_robot_through_continuous_commands_plays_herd_simulates_episodes() {
    let cfg = EnvConfig::default();
    let mut w = Worlds::new(
        &cfg,
        1,
        ObsLayout::Joint,
        Command::Continuous,
        Autoreset::Disabled,
    )
    .unwrap();
    let mut reference = CrowdEnv::new(cfg.clone());
    let mut orca = OrcaPolicy::new(0.0);
    let (mut robot, mut humans) = (vec![0.0; 9], vec![0.0; 25]);
    for case in 0..60 {
        let (want, _) = run_episode(&mut reference, &mut orca, Phase::Test, case, false).unwrap();
        w.reset(0, Some((Phase::Test, case))).unwrap();
        while w.ended_summary(0).is_none() {
            let env = w.env_mut(0);
            let v_pref = env.robot().v_pref;
            let (vx, vy) = orca.act(env).velocity(0.0);
            let cmd = [(vx / v_pref) as f32, (vy / v_pref) as f32];
            assert_eq!(
                continuous_action(env.config().kinematics, v_pref, cmd[0], cmd[1]).velocity(0.0),
                (vx, vy)
            );
            let mut out = ObsOut::Joint {
                robot: &mut robot,
                humans: &mut humans,
            };
            w.step(Commands::Continuous(&cmd), &mut out, None).unwrap();
        }
        assert_eq!(w.ended_summary(0), Some(&want), "case {case}");
    }
}
