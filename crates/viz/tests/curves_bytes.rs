//! Value runs' learning-curve figures keep their bytes: each figure's length and FNV-1a
//! digest, pinned with the code from before PPO runs could be plotted (issue 20), so
//! drawing PPO runs changed nothing of a value run's figure.

mod common;

use std::path::Path;

use herd_viz::{
    CurveOptions, group_by_seed, label_runs, plot_learning_curves, plot_seed_curves,
    write_train_csv, write_val_csv,
};

/// FNV-1a, 64 bits (as `unchanged.rs`).
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

fn digests(paths: &[std::path::PathBuf]) -> Vec<String> {
    paths
        .iter()
        .map(|p| {
            let bytes = std::fs::read(p).unwrap();
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            format!("{name} {} {:016x}", bytes.len(), fnv1a(&bytes))
        })
        .collect()
}

/// Three seeds of one recipe and a lone run, as value run folders under `dir`.
fn value_runs(dir: &Path) -> Vec<std::path::PathBuf> {
    let mut dirs = Vec::new();
    for (name, seed) in [("a-seed0", 1), ("a-seed1", 2), ("a-seed2", 3), ("b", 4)] {
        let d = dir.join(name);
        std::fs::create_dir_all(&d).unwrap();
        write_train_csv(&d.join("train.csv"), &common::train_rows(1200, seed)).unwrap();
        write_val_csv(&d.join("val.csv"), &common::val_rows(1200, 200, seed)).unwrap();
        dirs.push(d);
    }
    dirs
}

#[test]
fn value_learning_curves_keep_their_bytes() {
    let dir = common::scratch("curves_bytes");
    let dirs = value_runs(&dir);
    let runs = label_runs(&dirs);
    let opts = CurveOptions {
        window: 100,
        width: 800,
        height: 600,
        ..CurveOptions::default()
    };
    let mut got = digests(&plot_learning_curves(&runs, &dir.join("runs"), &opts).unwrap());
    let groups = group_by_seed(&runs);
    got.extend(digests(
        &plot_seed_curves(&groups, &dir.join("seeds"), &opts).unwrap(),
    ));
    let want = [
        "runs.png 271039 490eb65139313ecf",
        "runs.svg 233537 e0961a2ee6aaa908",
        "seeds.png 258036 d3e73b59fd8b30a7",
        "seeds.svg 223794 cd2a6189ec09c887",
    ];
    assert_eq!(got, want, "a value run's learning-curve figure changed");
}
