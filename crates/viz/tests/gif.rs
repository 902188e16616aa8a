//! Animated GIFs.

mod common;

use std::io::BufReader;
use std::path::Path;

use herd_sim::{CrowdEnv, EnvConfig, LinearPolicy, Phase, run_episode};
use herd_viz::{RenderOptions, RenderSummary, VizError, render_frame_png, render_gif};
use image::AnimationDecoder;
use image::codecs::gif::GifDecoder;

fn decode(path: &Path) -> Vec<image::RgbaImage> {
    let file = std::fs::File::open(path).unwrap();
    let decoder = GifDecoder::new(BufReader::new(file)).unwrap();
    decoder
        .into_frames()
        .collect_frames()
        .unwrap()
        .into_iter()
        .map(|f| f.into_buffer())
        .collect()
}

fn count_near(img: &image::RgbaImage, rgb: [u8; 3], tol: i32) -> usize {
    img.pixels()
        .filter(|p| (0..3).all(|c| (p.0[c] as i32 - rgb[c] as i32).abs() <= tol))
        .count()
}

#[test]
fn annotated_episode() {
    let dir = common::scratch("gif_annotated");
    let rec = common::crossing_record(5, 36, true);
    let out = dir.join("episode.gif");
    let summary = render_gif(&rec, &out, &RenderOptions::default()).unwrap();
    assert_eq!(
        summary,
        RenderSummary {
            frames: 37,
            width: 640,
            height: 640
        }
    );
    let frames = decode(&out);
    assert_eq!(frames.len(), 37);
    for f in &frames {
        assert_eq!(f.dimensions(), (640, 640));
    }
    // The robot's gold is there, exactly, in the first and the last frame; frames differ.
    assert!(count_near(&frames[0], [255, 196, 0], 0) > 200);
    assert!(count_near(&frames[36], [255, 196, 0], 0) > 200);
    assert_ne!(frames[0], frames[20]);
    // A frame as the GIF shows it (after quantisation), to look at.
    frames[10].save(dir.join("gif_frame10.png")).unwrap();
    // The best action is highlighted in crimson.
    assert!(count_near(&frames[5], [220, 20, 60], 10) > 30);
    // First frames as PNGs to look at.
    let opts = RenderOptions::default();
    render_frame_png(&rec, 0, &dir.join("frame0.png"), &opts).unwrap();
    render_frame_png(&rec, 14, &dir.join("frame14.png"), &opts).unwrap();
    let png = image::open(dir.join("frame14.png")).unwrap();
    assert_eq!((png.width(), png.height()), (640, 640));
    let bytes = std::fs::metadata(&out).unwrap().len();
    assert!(bytes < 2_000_000, "{bytes} bytes");
}

#[test]
fn a_100_frame_gif_stays_small() {
    let dir = common::scratch("gif_size");
    let rec = common::crossing_record(5, 99, true);
    let out = dir.join("long.gif");
    let s = render_gif(&rec, &out, &RenderOptions::default()).unwrap();
    assert_eq!(s.frames, 100);
    let bytes = std::fs::metadata(&out).unwrap().len();
    eprintln!("100-frame GIF: {bytes} bytes");
    assert!(bytes < 3_000_000, "{bytes} bytes");
    assert_eq!(decode(&out).len(), 100);
}

#[test]
fn simulated_episode_without_annotation() {
    let dir = common::scratch("gif_sim");
    let mut env = CrowdEnv::new(EnvConfig::default());
    let (_, rec) = run_episode(&mut env, &mut LinearPolicy, Phase::Test, 3, true).unwrap();
    let rec = rec.unwrap();
    let out = dir.join("linear.gif");
    let opts = RenderOptions {
        width: 480,
        height: 400,
        frame_delay_ms: 100,
        ..RenderOptions::default()
    };
    let s = render_gif(&rec, &out, &opts).unwrap();
    assert_eq!((s.frames, s.width, s.height), (rec.frames.len(), 480, 400));
    let frames = decode(&out);
    assert_eq!(frames.len(), rec.frames.len());
    assert_eq!(frames[0].dimensions(), (480, 400));
    render_frame_png(&rec, rec.frames.len() - 1, &dir.join("last.png"), &opts).unwrap();
}

#[test]
fn zero_humans_one_frame_and_huge_coordinates() {
    let dir = common::scratch("gif_edge");
    let none = common::crossing_record(0, 12, true);
    let s = render_gif(&none, &dir.join("none.gif"), &RenderOptions::default()).unwrap();
    assert_eq!(s.frames, 13);
    assert_eq!(decode(&dir.join("none.gif")).len(), 13);

    let one = common::crossing_record(2, 0, false);
    let s = render_gif(&one, &dir.join("one.gif"), &RenderOptions::default()).unwrap();
    assert_eq!(s.frames, 1);
    assert_eq!(decode(&dir.join("one.gif")).len(), 1);

    let mut huge = common::crossing_record(3, 10, true);
    huge.frames[4].humans[1] = [1e15, 3e14, 0.0, 0.0];
    huge.frames[5].robot = [-2e10, 1e10, 0.0, 0.0];
    huge.frames[6].humans[0] = [5.9, 0.0, 0.0, 0.0];
    huge.robot_radius = 1e6;
    let s = render_gif(&huge, &dir.join("huge.gif"), &RenderOptions::default()).unwrap();
    assert_eq!(s.frames, 11);
    assert_eq!(decode(&dir.join("huge.gif")).len(), 11);
    render_frame_png(&huge, 5, &dir.join("huge5.png"), &RenderOptions::default()).unwrap();

    // Another number of action values (no fan, only the table), and empty annotations.
    let mut odd = common::crossing_record(2, 4, true);
    for s in &mut odd.steps {
        let a = s.annotation.as_mut().unwrap();
        a.action_values = vec![0.1, 0.5, -0.2];
    }
    odd.steps[1]
        .annotation
        .as_mut()
        .unwrap()
        .action_values
        .clear();
    odd.steps[2].annotation.as_mut().unwrap().attention.clear();
    render_gif(&odd, &dir.join("odd.gif"), &RenderOptions::default()).unwrap();
    // CrowdNav's 81 actions.
    let mut many = common::crossing_record(2, 4, true);
    for s in &mut many.steps {
        s.annotation.as_mut().unwrap().action_values =
            (0..81).map(|j| (j as f32 * 0.1).cos()).collect();
    }
    render_frame_png(&many, 1, &dir.join("many.png"), &RenderOptions::default()).unwrap();
}

#[test]
fn bad_inputs_are_errors() {
    let dir = common::scratch("gif_bad");
    let mut rec = common::crossing_record(1, 3, false);
    rec.frames.clear();
    let err = render_gif(&rec, &dir.join("x.gif"), &RenderOptions::default()).unwrap_err();
    assert!(matches!(err, VizError::Input { .. }), "{err:?}");
    assert!(err.to_string().contains("x.gif"));
    let rec = common::crossing_record(1, 3, false);
    let err = render_frame_png(&rec, 4, &dir.join("x.png"), &RenderOptions::default()).unwrap_err();
    assert!(err.to_string().contains("4 frames"), "{err}");
    let opts = RenderOptions {
        width: 10,
        ..RenderOptions::default()
    };
    assert!(render_gif(&rec, &dir.join("x.gif"), &opts).is_err());
}

/// The candidate actions are drawn from the record's action set, not guessed from how many
/// values there are: 81 unicycle values draw a fan (and the best action in crimson); values
/// whose count does not match the record's set, or a record without a set, draw none.
#[test]
fn action_fans_come_from_the_records_action_set() {
    use herd_sim::{Action, ActionSpace, Kinematics};
    let dir = common::scratch("gif_action_set");
    let mut rec = common::crossing_record(3, 12, true);
    rec.env.kinematics = Kinematics::Unicycle;
    rec.action_space = Some(ActionSpace::CrowdnavUnicycle);
    for (k, s) in rec.steps.iter_mut().enumerate() {
        s.action = Action::Rot { v: 1.0, r: 0.1 };
        let a = s.annotation.as_mut().unwrap();
        a.action_values = (0..81).map(|j| ((j + k) as f32 * 0.37).sin()).collect();
    }
    for (k, f) in rec.frames.iter_mut().enumerate() {
        f.robot_theta = std::f64::consts::FRAC_PI_2 + 0.1 * k as f64;
    }
    let opts = RenderOptions::default();
    let png = |rec: &herd_sim::EpisodeRecord, name: &str| {
        let p = dir.join(name);
        render_frame_png(rec, 4, &p, &opts).unwrap();
        image::open(&p).unwrap().to_rgba8()
    };
    let crimson = [220, 20, 60];
    let with_fan = png(&rec, "unicycle.png");
    let mut unknown = rec.clone();
    unknown.action_space = None;
    let without_set = png(&unknown, "no_set.png");
    let mut wrong = rec.clone();
    wrong.action_space = Some(ActionSpace::Paper);
    let mismatched = png(&wrong, "mismatched.png");
    assert!(count_near(&with_fan, crimson, 10) > count_near(&without_set, crimson, 10) + 30);
    assert_eq!(without_set, mismatched);
}
