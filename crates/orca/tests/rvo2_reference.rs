//! herd-orca against RVO2's own float32 outputs (`fixtures/vectors.json`, see its README):
//! every case step by step, the ORCA lines of step 1, and every linear program.

use herd_orca::{AgentParams, Line, Simulator, Vector2, linear_program2, linear_program3};
use serde_json::Value;

fn fixtures() -> Value {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/vectors.json"
    ))
    .unwrap();
    serde_json::from_str(&text).unwrap()
}

fn v2(v: &Value) -> Vector2 {
    Vector2::new(v[0].as_f64().unwrap() as f32, v[1].as_f64().unwrap() as f32)
}

fn f(v: &Value) -> f32 {
    v.as_f64().unwrap() as f32
}

fn line(v: &Value) -> Line {
    Line {
        point: v2(&v["point"]),
        direction: v2(&v["direction"]),
    }
}

/// CrowdNav's preferred velocity, in f64 from the f32 position, rounded to f32 for ORCA.
fn antipode_pref(goal: [f64; 2], p: Vector2) -> Vector2 {
    let dx = goal[0] - p.x as f64;
    let dy = goal[1] - p.y as f64;
    let speed = (dx * dx + dy * dy).sqrt();
    let (dx, dy) = if speed > 1.0 {
        (dx / speed, dy / speed)
    } else {
        (dx, dy)
    };
    Vector2::new(dx as f32, dy as f32)
}

fn build(case: &Value) -> (Simulator, Vec<[f64; 2]>) {
    let mut sim = Simulator::new(f(&case["time_step"]));
    let mut goals = Vec::new();
    for a in case["agents"].as_array().unwrap() {
        let params = AgentParams {
            radius: f(&a["radius"]),
            max_speed: f(&a["max_speed"]),
            neighbor_dist: f(&a["neighbor_dist"]),
            max_neighbors: a["max_neighbors"].as_u64().unwrap() as usize,
            time_horizon: f(&a["time_horizon"]),
            time_horizon_obst: f(&a["time_horizon_obst"]),
        };
        sim.add_agent(
            v2(&a["position"]),
            v2(&a["velocity"]),
            v2(&a["pref_velocity"]),
            params,
        );
        goals.push([
            -a["position"][0].as_f64().unwrap(),
            -a["position"][1].as_f64().unwrap(),
        ]);
    }
    for poly in case["obstacles"].as_array().unwrap() {
        let verts: Vec<Vector2> = poly.as_array().unwrap().iter().map(v2).collect();
        sim.add_obstacle(&verts).unwrap();
    }
    (sim, goals)
}

fn bits(v: Vector2) -> (u32, u32) {
    (v.x.to_bits(), v.y.to_bits())
}

#[test]
fn every_case_is_bit_exact_with_rvo2_f32() {
    let fx = fixtures();
    let cases = fx["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 18);
    let mut checked = 0;
    for case in cases {
        let name = case["name"].as_str().unwrap();
        let (mut sim, goals) = build(case);
        let antipode = case["pref_rule"] == "toward_antipode_clipped";
        let expected = &case["expected"]["f32"];
        let steps = case["steps"].as_u64().unwrap();
        for step in 1..=steps {
            if antipode {
                for (i, goal) in goals.iter().enumerate() {
                    let p = sim.agents()[i].position;
                    sim.agent_mut(i).pref_velocity = antipode_pref(*goal, p);
                }
            }
            sim.do_step();
            if step == 1
                && let Some(lines) = case["expected"].get("orca_lines_f32")
            {
                for (agent, want) in lines.as_object().unwrap() {
                    let i: usize = agent.parse().unwrap();
                    let got = sim.orca_lines(i);
                    let want: Vec<Line> = want.as_array().unwrap().iter().map(line).collect();
                    assert_eq!(got.len(), want.len(), "{name}: agent {i} line count");
                    for (k, (g, w)) in got.iter().zip(&want).enumerate() {
                        assert_eq!(bits(g.point), bits(w.point), "{name}: agent {i} line {k}");
                        assert_eq!(
                            bits(g.direction),
                            bits(w.direction),
                            "{name}: agent {i} line {k}"
                        );
                    }
                }
            }
            if let Some(want) = expected.get(step.to_string()) {
                for (i, w) in want.as_array().unwrap().iter().enumerate() {
                    let a = &sim.agents()[i];
                    assert_eq!(
                        bits(a.velocity),
                        bits(v2(&w["velocity"])),
                        "{name}: step {step} agent {i} velocity {:?} vs {:?}",
                        a.velocity,
                        v2(&w["velocity"])
                    );
                    assert_eq!(
                        bits(a.position),
                        bits(v2(&w["position"])),
                        "{name}: step {step} agent {i} position"
                    );
                    checked += 1;
                }
            }
        }
    }
    assert!(checked > 50, "only {checked} agent states compared");
}

#[test]
fn every_linear_program_is_bit_exact_with_rvo2_f32() {
    let fx = fixtures();
    let lps = fx["linear_programs"].as_array().unwrap();
    assert_eq!(lps.len(), 8);
    for lp in lps {
        let name = lp["name"].as_str().unwrap();
        let lines: Vec<Line> = lp["lines"].as_array().unwrap().iter().map(line).collect();
        let want = &lp["expected"]["f32"];
        let mut result = Vector2::ZERO;
        let ret = linear_program2(
            &lines,
            f(&lp["radius"]),
            v2(&lp["opt_velocity"]),
            lp["direction_opt"].as_bool().unwrap(),
            &mut result,
        );
        assert_eq!(
            ret as u64,
            want["lp2_ret"].as_u64().unwrap(),
            "{name}: lp2_ret"
        );
        assert_eq!(
            bits(result),
            bits(v2(&want["lp2"])),
            "{name}: lp2 {result:?}"
        );
        if let Some(lp3) = want.get("lp3") {
            let mut proj = Vec::new();
            linear_program3(
                &lines,
                lp["num_obstacle_lines"].as_u64().unwrap() as usize,
                ret,
                f(&lp["radius"]),
                &mut result,
                &mut proj,
            );
            assert_eq!(bits(result), bits(v2(lp3)), "{name}: lp3 {result:?}");
        }
    }
}
