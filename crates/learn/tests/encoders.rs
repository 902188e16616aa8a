//! The joint-state encoders of the network family: LSTM-RL's distance order and OM-SARL's
//! occupancy maps, checked against hand-worked scenes.

use herd_learn::{ByDistance, Encoder, OccupancyMaps, Rotate};
use herd_sim::observe::ROW;
use herd_sim::{FullState, Kinematics, ObservableState, Observation};

fn robot() -> FullState {
    FullState {
        px: 0.0,
        py: -4.0,
        vx: 0.0,
        vy: 0.0,
        radius: 0.3,
        gx: 0.0,
        gy: 4.0,
        v_pref: 1.0,
        theta: std::f64::consts::FRAC_PI_2,
        omega: 0.0,
    }
}

fn human(px: f64, py: f64, vx: f64, vy: f64) -> ObservableState {
    ObservableState {
        px,
        py,
        vx,
        vy,
        radius: 0.3,
    }
}

const OM: OccupancyMaps = OccupancyMaps {
    kinematics: Kinematics::Holonomic,
    cell_num: 4,
    cell_size: 1.0,
    channels: 3,
};

/// Human 0 at the origin walking along +x (its map's x-axis is the world's); human 1 half a
/// metre ahead and to its left, walking along +y: cell (⌊0.5 + 2⌋, ⌊0.5 + 2⌋) = (2, 2), index
/// 4·2 + 2 = 10, occupancy 1 and relative velocity (cos(π/2), sin(π/2)) = (0, 1). Human 2 is
/// 5 m away: outside the 4 m map.
#[test]
fn occupancy_map_of_a_hand_worked_scene() {
    let humans = [
        human(0.0, 0.0, 1.0, 0.0),
        human(0.5, 0.5, 0.0, 1.0),
        human(5.0, 0.0, 0.0, 0.0),
    ];
    let mut maps = Vec::new();
    OM.maps(&humans, &mut maps);
    assert_eq!(maps.len(), 3 * 48);
    let m0 = &maps[..48];
    for (k, v) in m0.iter().enumerate() {
        let want = match k {
            30 => 1.0,
            32 => 1.0,
            _ => 0.0,
        };
        assert!((v - want).abs() < 1e-12, "value {k}: {v} vs {want}");
    }
    // Human 1 walks along +y, so its x-axis is the world's +y: human 0, 0.71 m behind-right
    // of it (ρ = atan2(−0.5, −0.5) − π/2 = −5π/4, so (x, y) = (−0.5, 0.5)), lands in cell
    // (⌊1.5⌋, ⌊2.5⌋) = (1, 2), index 9; its velocity (1, 0) turned by −π/2 is (0, −1).
    let m1 = &maps[48..96];
    assert!((m1[27] - 1.0).abs() < 1e-12);
    assert!(m1[28].abs() < 1e-12 && (m1[29] + 1.0).abs() < 1e-12);
    assert_eq!(m1.iter().filter(|v| v.abs() > 1e-12).count(), 2);
    // Human 2 sees nobody within 2 m.
    assert!(maps[96..].iter().all(|&v| v == 0.0));
}

/// Two humans in the same cell give the mean of their velocities; a human equal to another
/// in every value is not in its map (CrowdNav compares states by value).
#[test]
fn occupancy_cells_average_and_identical_states_exclude_each_other() {
    let humans = [
        human(0.0, 0.0, 1.0, 0.0),
        human(0.2, 0.2, 1.0, 0.0),
        human(0.4, 0.3, 0.0, 1.0),
        human(0.0, 0.0, 1.0, 0.0),
    ];
    let mut maps = Vec::new();
    OM.maps(&humans, &mut maps);
    let m0 = &maps[..48];
    // Humans 1 and 2 are both in cell (2, 2) of human 0; human 3 (a copy of 0) is left out.
    assert_eq!(m0[30], 1.0);
    assert!((m0[31] - 0.5).abs() < 1e-12 && (m0[32] - 0.5).abs() < 1e-12);
    assert_eq!(m0.iter().filter(|v| v.abs() > 1e-12).count(), 3);
    assert_eq!(&maps[..48], &maps[3 * 48..]);
}

#[test]
fn om_rows_are_the_rotated_row_then_the_map() {
    let humans = [human(0.0, 0.0, 1.0, 0.0), human(0.5, 0.5, 0.0, 1.0)];
    let r = robot();
    let mut rows = Vec::new();
    assert_eq!(OM.encode(&r, (r.gx, r.gy), &humans, &mut rows), 2);
    assert_eq!(OM.row_dim(), 61);
    assert_eq!(rows.len(), 2 * 61);
    let mut plain = Vec::new();
    Rotate {
        kinematics: Kinematics::Holonomic,
    }
    .encode(&r, (r.gx, r.gy), &humans, &mut plain);
    assert_eq!(&rows[..ROW], &plain[..ROW]);
    assert_eq!(&rows[61..61 + ROW], &plain[ROW..]);
    assert_eq!(rows[ROW + 30], 1.0);
    // Without humans: the placeholder row and an empty map.
    let mut empty = Vec::new();
    assert_eq!(OM.encode(&r, (r.gx, r.gy), &[], &mut empty), 1);
    assert_eq!(empty.len(), 61);
    assert!(empty[ROW..].iter().all(|&v| v == 0.0));
}

#[test]
fn lstm_rows_put_the_closest_human_last_and_keep_the_present_order_in_the_lookahead() {
    let r = robot();
    let humans = [
        human(0.0, -3.0, 0.0, 0.0),  // 1 m
        human(3.0, -4.0, 0.0, 0.0),  // 3 m
        human(0.0, 0.0, 0.0, 0.0),   // 4 m
        human(-2.0, -4.0, 0.0, 0.0), // 2 m
    ];
    let enc = ByDistance {
        kinematics: Kinematics::Holonomic,
    };
    let mut rows = Vec::new();
    assert_eq!(enc.encode(&r, (r.gx, r.gy), &humans, &mut rows), 4);
    let d: Vec<f32> = (0..4).map(|i| rows[i * ROW + 11]).collect();
    assert_eq!(d, vec![4.0, 3.0, 2.0, 1.0]);
    // Candidates: human 0 is predicted to walk far away; the order stays the present one.
    let mut moved = humans;
    moved[0].py = 10.0;
    let now = Observation {
        robot: r,
        humans: humans.to_vec(),
        time_step: 0.25,
        kinematics: Kinematics::Holonomic,
        obstacles: Default::default(),
    };
    let mut cand = Vec::new();
    assert_eq!(
        enc.encode_candidates(&now, &[r, r], &[humans, moved].concat(), &mut cand),
        4
    );
    assert_eq!(&cand[..4 * ROW], &rows[..]);
    assert_eq!(
        cand[4 * ROW + 3 * ROW + 11],
        14.0,
        "moved human 0 still read last"
    );
}
