//! Figures of records without obstacles, lidar or a sensor keep their bytes: each fixture
//! figure's length and FNV-1a digest must equal the ones in `fixtures/unchanged-digests.txt`,
//! made with the code from before obstacles, lidar and the field of view were drawn (see
//! `fixtures/README.md`).

mod common;

use std::path::Path;

use herd_sim::{
    Action, ActionSpace, CrowdEnv, EnvConfig, EpisodeRecord, Kinematics, LinearPolicy, Phase,
    run_episode,
};
use herd_viz::{
    RenderOptions, TrajectoryOptions, plot_trajectories, render_frame_png, render_frame_rgb,
    render_gif,
};

const DIGESTS: &str = "tests/fixtures/unchanged-digests.txt";

/// FNV-1a, 64 bits: enough to tell two figures apart (not a cryptographic digest).
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

fn line(name: &str, bytes: &[u8]) -> String {
    format!("{name} {} {:016x}", bytes.len(), fnv1a(bytes))
}

/// A unicycle record with CrowdNav's 81 action values (the heading and the dot fan).
fn unicycle_record() -> EpisodeRecord {
    let mut rec = common::crossing_record(3, 12, true);
    rec.env.kinematics = Kinematics::Unicycle;
    rec.action_space = Some(ActionSpace::CrowdnavUnicycle);
    for (k, s) in rec.steps.iter_mut().enumerate() {
        s.action = Action::Rot { v: 1.0, r: 0.1 };
        s.annotation.as_mut().unwrap().action_values =
            (0..81).map(|j| ((j + k) as f32 * 0.37).sin()).collect();
    }
    for (k, f) in rec.frames.iter_mut().enumerate() {
        f.robot_theta = std::f64::consts::FRAC_PI_2 + 0.1 * k as f64;
    }
    rec
}

/// Every fixture figure, as digest lines.
fn render_all(dir: &Path) -> Vec<String> {
    let read = |p: &Path| std::fs::read(p).unwrap();
    let mut lines = Vec::new();
    let panels = vec![
        (
            "(a) plain".to_string(),
            common::crossing_record(5, 36, false),
        ),
        (
            "(b) annotated".to_string(),
            common::crossing_record(2, 20, true),
        ),
    ];
    let out = plot_trajectories(&panels, &dir.join("traj"), &TrajectoryOptions::default()).unwrap();
    lines.push(line("trajectories.png", &read(&out[0])));
    lines.push(line("trajectories.svg", &read(&out[1])));
    let opts = RenderOptions::default();
    let gif = dir.join("annotated.gif");
    render_gif(&common::crossing_record(5, 36, true), &gif, &opts).unwrap();
    lines.push(line("annotated.gif", &read(&gif)));
    let uni = unicycle_record();
    let gif = dir.join("unicycle.gif");
    render_gif(&uni, &gif, &opts).unwrap();
    lines.push(line("unicycle.gif", &read(&gif)));
    let png = dir.join("unicycle4.png");
    render_frame_png(&uni, 4, &png, &opts).unwrap();
    lines.push(line("unicycle4.png", &read(&png)));
    let rgb = render_frame_rgb(&common::crossing_record(4, 10, false), 7, &opts).unwrap();
    lines.push(line("frame7.rgb", &rgb));
    lines
}

#[test]
fn figures_without_obstacles_lidar_or_sensor_keep_their_bytes() {
    let dir = common::scratch("unchanged");
    let got = render_all(&dir).join("\n") + "\n";
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(DIGESTS);
    if std::env::var_os("HERD_VIZ_WRITE_DIGESTS").is_some() {
        std::fs::write(&path, &got).unwrap();
    }
    let want = std::fs::read_to_string(&path).unwrap();
    assert_eq!(got, want, "a figure of a record without obstacles changed");
}

/// The records of CrowdNav's world (what results/ was drawn from) have none of what the
/// figures draw only when a record has it, so they are drawn as the digests above pin.
#[test]
fn crowdnav_world_records_have_no_obstacles_lidar_or_detections() {
    let mut env = CrowdEnv::new(EnvConfig::default());
    let (_, rec) = run_episode(&mut env, &mut LinearPolicy, Phase::Test, 0, true).unwrap();
    let rec = rec.unwrap();
    assert!(rec.obstacles.is_empty());
    assert!(rec.env.sensor.is_default());
    assert!(
        rec.frames
            .iter()
            .all(|f| f.lidar.is_none() && f.detected.is_none())
    );
}
