//! One RVO2 `doStep` of 6 agents (the size of CrowdNav's world: 5 humans and the robot).
//! Run: `cargo bench -p herd-orca`.

use herd_orca::{AgentParams, Simulator, Vector2};

fn main() {
    divan::main();
}

fn six_agents() -> Simulator {
    let mut sim = Simulator::new(0.25);
    for k in 0..6 {
        let a = k as f32 * std::f32::consts::TAU / 6.0 + 0.1;
        let p = Vector2::new(4.0 * a.cos(), 4.0 * a.sin());
        sim.add_agent(p, -p * 0.2, -p * 0.25, AgentParams::default());
    }
    // Move into the crowded middle, where every agent has 5 ORCA lines that bind.
    for _ in 0..10 {
        sim.do_step();
    }
    sim
}

#[divan::bench]
fn orca_step_6_agents(bencher: divan::Bencher) {
    let sim = six_agents();
    bencher.bench_local(|| {
        let mut s = sim.clone();
        s.do_step();
        divan::black_box(s.agents()[0].velocity)
    });
}
