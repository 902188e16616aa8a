//! Worlds beyond the crowd in the figures: obstacles and walls, the field of view, undetected
//! humans and lidar rays (issue 19), on hand-made records.

mod common;

use std::f64::consts::{FRAC_PI_2, PI};
use std::path::Path;

use herd_sim::EpisodeRecord;
use herd_viz::{RenderOptions, TrajectoryOptions, plot_trajectories, render_frame_png, render_gif};
use image::{AnimationDecoder, RgbaImage};

const OBSTACLE_FILL: [u8; 3] = [172, 172, 172];
const OBSTACLE_EDGE: [u8; 3] = [64, 64, 64];
const FOV_FILL: [u8; 3] = [255, 240, 190];
const LIDAR_RAY: [u8; 3] = [0, 190, 140];
/// Human 2's red.
const HUMAN2: [u8; 3] = [214, 39, 40];

/// `rgb` mixed with white, as viz tints: `amount` 0 gives white, 1 the colour.
fn tint(rgb: [u8; 3], amount: f64) -> [u8; 3] {
    rgb.map(|c| (255.0 - (255.0 - c as f64) * amount).round() as u8)
}

/// A pixel of a lidar ray, anti-aliased against the white or grey background: green well
/// above red and above blue (no other colour of these figures is).
fn ray_like(p: &image::Rgba<u8>) -> bool {
    let [r, g, b, _] = p.0.map(i32::from);
    g - r >= 50 && g > b
}

/// Where a plot's world box lies in the image: pixel edges of the plotting area and the
/// view (m) they show.
struct Plot {
    left: f64,
    right: f64,
    top: f64,
    bottom: f64,
    view: [f64; 4],
}

/// A GIF frame of 640×640 px (default options) of a record whose view is the automatic
/// [−6, 6]², widened to the plotting area's aspect (576×534 px).
fn frame_plot() -> Plot {
    let half = 6.0 * 576.0 / 534.0;
    Plot {
        left: 52.0,
        right: 628.0,
        top: 62.0,
        bottom: 596.0,
        view: [-half, half, -6.0, 6.0],
    }
}

/// The one panel of a trajectory figure (800 px panel, 706×720 px plot), view [−6, 6]²
/// heightened to the aspect.
fn trajectory_plot() -> Plot {
    let half = 6.0 * 720.0 / 706.0;
    Plot {
        left: 80.0,
        right: 786.0,
        top: 60.0,
        bottom: 780.0,
        view: [-6.0, 6.0, -half, half],
    }
}

impl Plot {
    fn px(&self, x: f64, y: f64) -> (f64, f64) {
        let [x0, x1, y0, y1] = self.view;
        (
            self.left + (x - x0) / (x1 - x0) * (self.right - self.left),
            self.top + (y1 - y) / (y1 - y0) * (self.bottom - self.top),
        )
    }
    fn scale(&self) -> f64 {
        (self.right - self.left) / (self.view[1] - self.view[0])
    }
    /// The pixel box of the world box [x0, x1] × [y0, y1], grown by `grow` pixels.
    fn rect(&self, [x0, y0, x1, y1]: [f64; 4], grow: f64) -> [f64; 4] {
        let (a, b) = (self.px(x0, y1), self.px(x1, y0));
        [a.0 - grow, a.1 - grow, b.0 + grow, b.1 + grow]
    }
}

fn is(p: &image::Rgba<u8>, rgb: [u8; 3]) -> bool {
    p.0[..3] == rgb
}

fn inside(r: [f64; 4], x: u32, y: u32) -> bool {
    let (x, y) = (x as f64, y as f64);
    x >= r[0] && x <= r[2] && y >= r[1] && y <= r[3]
}

/// Pixels of colour `rgb`, as (x, y).
fn pixels_of(img: &RgbaImage, rgb: [u8; 3]) -> Vec<(u32, u32)> {
    img.enumerate_pixels()
        .filter(|(_, _, p)| is(p, rgb))
        .map(|(x, y, _)| (x, y))
        .collect()
}

fn frame(rec: &EpisodeRecord, k: usize, opts: &RenderOptions, path: &Path) -> RgbaImage {
    render_frame_png(rec, k, path, opts).unwrap();
    image::open(path).unwrap().to_rgba8()
}

fn trajectory(rec: &EpisodeRecord, stem: &Path) -> RgbaImage {
    let out = plot_trajectories(
        &[("world".into(), rec.clone())],
        stem,
        &TrajectoryOptions::default(),
    )
    .unwrap();
    image::open(&out[0]).unwrap().to_rgba8()
}

/// The box lies in the fourth quadrant, away from the robot's path (x = 0) and the two
/// humans' (the line y = 0.55·x through the first and third).
const BOX: [f64; 4] = [2.0, -3.0, 4.0, -1.5];

/// Obstacle grey fills the box's place and nothing else changes: outside the box (grown by
/// the outline's width) the image is the one of the same record without the obstacle.
fn check_box(with: &RgbaImage, without: &RgbaImage, plot: &Plot) {
    let core = plot.rect(BOX, -3.0);
    let outer = plot.rect(BOX, 4.0);
    let core_area = (core[2] - core[0]) * (core[3] - core[1]);
    let grey = pixels_of(with, OBSTACLE_FILL);
    let in_core = grey.iter().filter(|&&(x, y)| inside(core, x, y)).count();
    assert!(
        in_core as f64 > 0.95 * core_area,
        "{in_core} grey pixels in the box's {core_area} px"
    );
    let edge = pixels_of(with, OBSTACLE_EDGE);
    let on_edge = edge
        .iter()
        .filter(|&&(x, y)| inside(outer, x, y) && !inside(core, x, y))
        .count();
    let perimeter = 2.0 * (core[2] - core[0] + core[3] - core[1]);
    assert!(on_edge as f64 > perimeter, "{on_edge} outline pixels");
    let changed_outside = with
        .enumerate_pixels()
        .filter(|&(x, y, p)| !inside(outer, x, y) && p != without.get_pixel(x, y))
        .count();
    assert_eq!(changed_outside, 0, "pixels changed away from the box");
}

#[test]
fn a_box_obstacle_is_grey_at_its_place_and_nowhere_else() {
    let dir = common::scratch("worlds_box");
    let plain = common::crossing_record(2, 10, false);
    let mut boxed = plain.clone();
    boxed
        .obstacles
        .push(common::box_obstacle(BOX[0], BOX[1], BOX[2], BOX[3]));
    let opts = RenderOptions::default();
    check_box(
        &frame(&boxed, 3, &opts, &dir.join("box.png")),
        &frame(&plain, 3, &opts, &dir.join("plain.png")),
        &frame_plot(),
    );
    check_box(
        &trajectory(&boxed, &dir.join("traj_box")),
        &trajectory(&plain, &dir.join("traj_plain")),
        &trajectory_plot(),
    );
    // The GIF keeps the obstacle's colours exact.
    let gif = dir.join("box.gif");
    render_gif(&boxed, &gif, &opts).unwrap();
    let file = std::io::BufReader::new(std::fs::File::open(&gif).unwrap());
    let frames = image::codecs::gif::GifDecoder::new(file)
        .unwrap()
        .into_frames()
        .collect_frames()
        .unwrap();
    let last = frames.last().unwrap().buffer();
    assert!(pixels_of(last, OBSTACLE_FILL).len() > 1000);
}

#[test]
fn walls_and_segments_are_thick_lines_without_fill() {
    let dir = common::scratch("worlds_walls");
    let mut rec = common::crossing_record(2, 10, false);
    let mut walls = common::box_obstacle(-5.0, -5.0, 5.0, 5.0);
    walls.reverse();
    rec.obstacles = vec![walls, vec![[2.0, -3.0], [4.0, -3.0]]];
    let plot = frame_plot();
    let img = frame(&rec, 0, &RenderOptions::default(), &dir.join("walls.png"));
    let plain = common::crossing_record(2, 10, false);
    let before = frame(&plain, 0, &RenderOptions::default(), &dir.join("plain.png"));
    // (Anti-aliased text has a few pixels of every grey.)
    assert_eq!(
        pixels_of(&img, OBSTACLE_FILL).len(),
        pixels_of(&before, OBSTACLE_FILL).len(),
        "walls are filled"
    );
    let edge = pixels_of(&img, OBSTACLE_EDGE);
    // The walls' 4 × 10 m and the segment's 2 m, each about 4 px thick.
    let len_px = 42.0 * plot.scale();
    assert!(
        edge.len() as f64 > 3.0 * len_px,
        "{} wall pixels",
        edge.len()
    );
    let (sx, sy) = plot.px(3.0, -3.0);
    let near_segment = edge
        .iter()
        .filter(|&&(x, y)| {
            (x as f64 - sx).abs() < 0.9 * plot.scale() && (y as f64 - sy).abs() < 4.0
        })
        .count();
    assert!(
        near_segment as f64 > 2.0 * 1.8 * plot.scale(),
        "{near_segment}"
    );
}

/// The view takes in the obstacles: a box at (11, 11) m, beyond the default ±6 m, is drawn.
#[test]
fn the_view_includes_the_obstacles() {
    let dir = common::scratch("worlds_extent");
    let mut rec = common::crossing_record(2, 10, false);
    rec.obstacles
        .push(common::box_obstacle(11.0, 11.0, 12.0, 12.0));
    let img = frame(&rec, 0, &RenderOptions::default(), &dir.join("far.png"));
    assert!(pixels_of(&img, OBSTACLE_FILL).len() > 300);
    let traj = trajectory(&rec, &dir.join("far"));
    assert!(pixels_of(&traj, OBSTACLE_FILL).len() > 300);
}

#[test]
fn the_field_of_view_is_a_wedge_ahead_of_the_robot() {
    let dir = common::scratch("worlds_fov");
    let plain = common::crossing_record(2, 10, false);
    let plot = frame_plot();
    let opts = RenderOptions::default();
    assert!(pixels_of(&frame(&plain, 0, &opts, &dir.join("plain.png")), FOV_FILL).is_empty());

    // 90° about the heading (up), 2 m between edges: radius 2.3 m about the robot (0, −4).
    let mut rec = plain.clone();
    rec.env.sensor.fov = FRAC_PI_2;
    rec.env.sensor.range = Some(2.0);
    let wedge = pixels_of(&frame(&rec, 0, &opts, &dir.join("fov.png")), FOV_FILL);
    let (cx, cy) = plot.px(0.0, -4.0);
    let radius = 2.3 * plot.scale();
    let area = 0.5 * radius * radius * FRAC_PI_2;
    assert!(
        wedge.len() as f64 > 0.6 * area,
        "{} of {area} px",
        wedge.len()
    );
    for &(x, y) in &wedge {
        let (dx, dy) = (x as f64 - cx, cy - y as f64);
        assert!(dx.hypot(dy) <= radius + 2.0, "({x}, {y}) beyond the range");
        assert!(dy >= dx.abs() - 2.0, "({x}, {y}) outside the 90° ahead");
    }

    // Unlimited range: the wedge reaches the top of the plot; all around with a range: a
    // disc, below the robot too.
    rec.env.sensor.range = None;
    let far = pixels_of(&frame(&rec, 0, &opts, &dir.join("unlimited.png")), FOV_FILL);
    assert!(far.iter().any(|&(_, y)| (y as f64) < plot.top + 3.0));
    rec.env.sensor.fov = 2.0 * PI;
    rec.env.sensor.range = Some(1.0);
    let disc = pixels_of(&frame(&rec, 0, &opts, &dir.join("disc.png")), FOV_FILL);
    assert!(
        disc.iter()
            .any(|&(_, y)| y as f64 > cy + 0.5 * plot.scale())
    );
}

#[test]
fn undetected_humans_are_faded_rings() {
    let dir = common::scratch("worlds_detected");
    let opts = RenderOptions {
        annotations: false,
        ..RenderOptions::default()
    };
    let plain = common::crossing_record(2, 10, false);
    let mut all_seen = plain.clone();
    let mut one_unseen = plain.clone();
    for f in &mut all_seen.frames {
        f.detected = Some(vec![true, true]);
    }
    for f in &mut one_unseen.frames {
        f.detected = Some(vec![true, false]);
    }
    let a = frame(&plain, 0, &opts, &dir.join("plain.png"));
    let b = frame(&all_seen, 0, &opts, &dir.join("seen.png"));
    let c = frame(&one_unseen, 0, &opts, &dir.join("unseen.png"));
    assert_eq!(a, b, "detecting everyone draws as before");
    assert_ne!(b, c);
    // Human 2's fill (tinted 0.25) goes, its faded outline (tinted 0.45) comes.
    let (fill, faded) = (tint(HUMAN2, 0.25), tint(HUMAN2, 0.45));
    let fill_seen = pixels_of(&b, fill).len();
    assert!(fill_seen > 300, "{fill_seen}");
    assert!(pixels_of(&c, fill).len() < fill_seen / 10);
    assert!(
        pixels_of(&c, faded).len() > 40,
        "{}",
        pixels_of(&c, faded).len()
    );
    assert!(pixels_of(&b, faded).is_empty());
}

#[test]
fn lidar_rays_are_drawn_only_when_asked() {
    let dir = common::scratch("worlds_lidar");
    let plot = frame_plot();
    let plain = common::crossing_record(2, 10, false);
    let rec = common::with_lidar(plain.clone(), 36, 2.5);
    let off = RenderOptions::default();
    let on = RenderOptions {
        lidar_rays: true,
        ..RenderOptions::default()
    };
    assert_eq!(
        frame(&rec, 0, &off, &dir.join("off.png")),
        frame(&plain, 0, &off, &dir.join("plain.png")),
        "rays drawn without the option"
    );
    let img = frame(&rec, 0, &on, &dir.join("on.png"));
    let rays: Vec<(u32, u32)> = img
        .enumerate_pixels()
        .filter(|(_, _, p)| ray_like(p))
        .map(|(x, y, _)| (x, y))
        .collect();
    let plain_img = frame(&plain, 0, &on, &dir.join("plain_on.png"));
    assert_eq!(plain_img.pixels().filter(|p| ray_like(p)).count(), 0);
    assert!(pixels_of(&img, LIDAR_RAY).len() > 100);
    // 36 rays of 2.5 m, each visible beyond the robot's disc (0.3 m).
    let visible = 36.0 * 2.2 * plot.scale();
    assert!(
        rays.len() as f64 > 0.6 * visible,
        "{} ray pixels",
        rays.len()
    );
    let (cx, cy) = plot.px(0.0, -4.0);
    for &(x, y) in &rays {
        let d = (x as f64 - cx).hypot(y as f64 - cy);
        assert!(
            d <= 2.5 * plot.scale() + 2.0,
            "ray pixel ({x}, {y}) beyond its range"
        );
    }
    let gif = dir.join("lidar.gif");
    render_gif(&rec, &gif, &on).unwrap();
    let file = std::io::BufReader::new(std::fs::File::open(&gif).unwrap());
    let frames = image::codecs::gif::GifDecoder::new(file)
        .unwrap()
        .into_frames()
        .collect_frames()
        .unwrap();
    assert!(pixels_of(frames[5].buffer(), LIDAR_RAY).len() > 100);
}
