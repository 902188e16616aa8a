//! End-to-end PPO throughput (env steps, inference and updates per second of wall clock,
//! one thread) of the MLP actor-critic, and the run's learning curve.
//!
//! `cargo run --release -p herd-learn --example ppo_speed -- [WORLD] [UPDATES] [HEAD] [SIZES] [ENTROPY]`
//! WORLD: `paper` (5 ORCA humans, the paper's circle crossing; default), `empty` (no humans,
//! random start and goal within 2 m), `static` (one static human between start and goal)
//! or `paper_shaped` (the paper's world with the tests' shaping: −0.02·d per step, ±5);
//! HEAD: `gaussian` (default) or `paper` (the 9-action set, categorical); SIZES: `small`
//! (16 worlds × 64 steps, 4 epochs × 4 minibatches, lr 3e-4: the tests' settings; default)
//! or `protocol` (PROTOCOLS.md's DS-RNN numbers: 12 × 30, 5 epochs × 2 minibatches);
//! ENTROPY: the entropy coefficient (default 0).

use herd_learn::ppo::{Actions, Envs, PpoConfig, evaluate, train_with};
use herd_sim::layout::{HumanSpawn, RobotSpawn};
use herd_sim::{ActionSpace, Command, EnvConfig, Phase};

fn world(name: &str) -> EnvConfig {
    let mut env = EnvConfig::default();
    env.reward.shaping = true;
    env.reward.shaping_alpha = 0.1;
    match name {
        "empty" => {
            env.humans = 0;
            env.time_limit = 12.0;
            env.spawn.robot = RobotSpawn::Random {
                half_width: 2.0,
                min_dist: 1.5,
                max_dist: 3.5,
                random_heading: false,
                min_crossings: 0,
            };
        }
        "static" => {
            env.reward.shaped_collision_penalty = -5.0;
            env.reward.shaped_success_reward = 5.0;
            env.reward.shaping_alpha = 0.02;
            env.humans = 0;
            env.static_humans = 1;
            env.time_limit = 12.0;
            env.spawn.humans = HumanSpawn::Regions {
                starts: vec![[-0.1, -0.1, 0.1, 0.1]],
                goals: vec![[-0.1, -0.1, 0.1, 0.1]],
                gap: 0.25,
                robot_clearance: 0.0,
            };
            env.spawn.robot = RobotSpawn::Fixed {
                start: [0.0, -2.0],
                goal: [0.0, 2.0],
                theta: None,
            };
        }
        "paper_shaped" => {
            env.reward.shaping_alpha = 0.02;
            env.reward.shaped_success_reward = 5.0;
            env.reward.shaped_collision_penalty = -5.0;
        }
        _ => {}
    }
    env
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let name = args.get(1).map_or("paper", String::as_str);
    let updates: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(20);
    let env = world(name);
    let mut cfg = PpoConfig {
        n_envs: 16,
        n_steps: 64,
        epochs: 4,
        minibatches: 4,
        lr: 3e-4,
        action_space: (args.get(3).map(String::as_str) == Some("paper"))
            .then_some(ActionSpace::Paper),
        ..PpoConfig::default()
    };
    if args.get(4).map(String::as_str) == Some("protocol") {
        let d = PpoConfig::default();
        (cfg.n_envs, cfg.n_steps, cfg.epochs, cfg.minibatches) =
            (d.n_envs, d.n_steps, d.epochs, d.minibatches);
    }
    cfg.total_steps = updates * cfg.batch() as u64;
    if let Some(e) = args.get(5).and_then(|s| s.parse().ok()) {
        cfg.entropy_coef = e;
    }
    let start = std::time::Instant::now();
    let run = train_with(&cfg, &env, &mut |stats| {
        let s = &stats.row;
        println!(
            "update {:3} steps {:7} episodes {:4} return {:8.3} success {:.3} pi {:+.4} v {:.4} H {:.3} kl {:.4} clip {:.3} {:.0} steps/s",
            s.update,
            s.steps,
            s.episodes,
            s.mean_return,
            s.success_rate,
            s.policy_loss,
            s.value_loss,
            s.entropy,
            s.approx_kl,
            s.clip_fraction,
            stats.steps_per_s
        )
    });
    let mut run = match run {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(2);
        }
    };
    let secs = start.elapsed().as_secs_f64();
    let steps = cfg.updates() * cfg.batch() as u64;
    println!(
        "{name}: {steps} steps in {secs:.2} s = {:.0} steps/s end to end (one thread)",
        steps as f64 / secs
    );
    env_alone(&cfg, &env, steps);
    let cases: Vec<u64> = (0..500).collect();
    match evaluate(&mut run.policy, &cfg, &env, Phase::Test, &cases) {
        Ok(e) => println!("deterministic policy, 500 test cases: {e:?}"),
        Err(e) => eprintln!("evaluate: {e}"),
    }
}

/// The worlds alone (features included, no network): `steps` steps of `cfg.n_envs` worlds
/// commanded to drive at (0.6, 0.6), the same share of resets as a robot that wanders.
fn env_alone(cfg: &PpoConfig, env: &EnvConfig, steps: u64) {
    let command = cfg
        .action_space
        .map_or(Command::Continuous, Command::Discrete);
    let mut envs = Envs::new(env, cfg.n_envs, command).expect("worlds");
    envs.reset_all(cfg.seed).expect("reset");
    let a = match cfg.action_space {
        Some(_) => Actions::Discrete(vec![1; cfg.n_envs]),
        None => Actions::Continuous(vec![0.6; 2 * cfg.n_envs]),
    };
    let start = std::time::Instant::now();
    let rounds = steps / cfg.n_envs as u64;
    for _ in 0..rounds {
        envs.step(&a).expect("step");
    }
    let secs = start.elapsed().as_secs_f64();
    println!(
        "the worlds alone: {} steps in {secs:.2} s = {:.0} steps/s",
        rounds * cfg.n_envs as u64,
        (rounds * cfg.n_envs as u64) as f64 / secs
    );
}
