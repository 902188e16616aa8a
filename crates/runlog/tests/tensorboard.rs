//! The event file against the CSVs it is derived from: the events a learner appends row by
//! row are the bytes a rebuild from the CSVs writes, and a rebuild after the CSVs were cut
//! back (a resume), with half an event left by a kill, holds each step once, the CSVs'.

use std::path::{Path, PathBuf};

use herd_runlog::tensorboard::{self, Events, FILE, FILE_VERSION};
use herd_runlog::{
    IlRow, PpoTimingRow, PpoValRow, TimingRow, TrainRow, UpdateRow, ValRow, ppo, value, write,
};
use herd_sim::{Metrics, Outcome};

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("herd-tb-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Metrics of a validation, varied by `k`.
fn metrics(k: u64) -> Metrics {
    let mut m = Metrics::from_episodes(&[]);
    m.success_rate = k as f64 / 10.0;
    m.collision_rate = 0.05;
    m.timeout_rate = 1.0 - m.success_rate - 0.05;
    m.nav_time = k.is_multiple_of(2).then_some(10.0 + k as f64 / 7.0);
    m.discounted_reward = 0.1 * k as f64;
    m
}

/// One row a value run logs, in the order the trainer logs them.
#[derive(Clone)]
enum Call {
    Il(IlRow),
    Val(ValRow),
    Episode(TrainRow, TimingRow),
}

/// The rows of a value run of two stages of 5 episodes (validation every 2, IL 2 epochs).
fn value_calls() -> Vec<Call> {
    let outcomes = [Outcome::ReachGoal, Outcome::Collision, Outcome::Timeout];
    let mut calls = Vec::new();
    let mut g = 0;
    for stage in 1..=2u32 {
        for epoch in 0..2 {
            let loss = 1.0 / (epoch + stage as u64) as f64;
            calls.push(Call::Il(IlRow { stage, epoch, loss }));
        }
        for e in 0..=5u64 {
            if e.is_multiple_of(2) || e == 5 {
                calls.push(Call::Val(ValRow::new(g, stage, e, &metrics(g))));
            }
            if e == 5 {
                break;
            }
            let r = TrainRow {
                episode: g,
                stage,
                stage_episode: e,
                humans: stage as usize * 2,
                epsilon: 0.5 - 0.01 * g as f64,
                outcome: outcomes[g as usize % 3],
                steps: 10 + g,
                time: 2.5 + g as f64 * 0.25,
                discounted_reward: 0.3 - g as f64 / 100.0,
                loss: (g > 0).then_some(0.01 / g as f64),
            };
            // Wall clocks with more digits than the file's 6.
            let t = TimingRow {
                episode: g,
                act_seconds: 0.123_456_789_1 * (g + 1) as f64,
                train_seconds: 0.5 + g as f64 / 3.0,
            };
            calls.push(Call::Episode(r, t));
            g += 1;
        }
    }
    calls
}

/// Appends `calls`' events, as the trainer does.
fn play(events: &mut Events, calls: &[Call]) {
    for c in calls {
        match c {
            Call::Il(r) => events.imitation(r).unwrap(),
            Call::Val(r) => events.validation(r).unwrap(),
            Call::Episode(r, t) => events.episode(r, Some(t)).unwrap(),
        }
    }
    events.flush().unwrap();
}

/// Writes the CSVs of `calls`.
fn write_value(dir: &Path, calls: &[Call]) {
    let (mut train, mut val, mut il, mut timing) = (vec![], vec![], vec![], vec![]);
    for c in calls.iter().cloned() {
        match c {
            Call::Il(r) => il.push(r),
            Call::Val(r) => val.push(r),
            Call::Episode(r, t) => {
                train.push(r);
                timing.push(t);
            }
        }
    }
    write(&dir.join(value::TRAIN.file), &train).unwrap();
    write(&dir.join(value::VAL.file), &val).unwrap();
    write(&dir.join(value::IL.file), &il).unwrap();
    write(&dir.join(value::TIMING.file), &timing).unwrap();
}

/// `(tag, step, value)` of every scalar of the file, in order.
fn scalars(dir: &Path) -> Vec<(String, i64, f32)> {
    let events = tensorboard::read(&dir.join(FILE)).unwrap();
    assert_eq!(events[0].file_version.as_deref(), Some(FILE_VERSION));
    let mut out = Vec::new();
    for e in &events[1..] {
        assert!(e.file_version.is_none());
        for (tag, v) in &e.values {
            out.push((tag.clone(), e.step, *v));
        }
    }
    out
}

/// `(step, value)` of `tag`, in order.
fn series(s: &[(String, i64, f32)], tag: &str) -> Vec<(i64, f32)> {
    s.iter()
        .filter(|(t, _, _)| t == tag)
        .map(|(_, k, v)| (*k, *v))
        .collect()
}

#[test]
fn a_value_runs_appended_events_are_the_bytes_rebuilt_from_its_csvs() {
    let dir = tmpdir("value");
    let calls = value_calls();
    let mut events = Events::value(&dir).unwrap();
    play(&mut events, &calls);
    drop(events);
    write_value(&dir, &calls);
    let live = std::fs::read(dir.join(FILE)).unwrap();
    Events::value(&dir).unwrap();
    assert_eq!(std::fs::read(dir.join(FILE)).unwrap(), live);
    let s = scalars(&dir);
    // Every row's scalars at its step, as f32.
    let (mut eps, mut loss, mut success, mut nav, mut il) =
        (vec![], vec![], vec![], vec![], vec![]);
    for c in &calls {
        match c {
            Call::Episode(r, _) => {
                let k = r.episode as i64;
                eps.push((k, r.epsilon as f32));
                loss.extend(r.loss.map(|l| (k, l as f32)));
            }
            Call::Val(r) => {
                success.push((r.episode as i64, r.success_rate as f32));
                nav.extend(r.nav_time.map(|t| (r.episode as i64, t as f32)));
            }
            Call::Il(r) => il.push((il.len() as i64, r.loss as f32)),
        }
    }
    assert_eq!(series(&s, "train/epsilon"), eps);
    assert_eq!(series(&s, "train/loss"), loss);
    assert_eq!(series(&s, "val/success_rate"), success);
    assert_eq!(series(&s, "val/nav_time"), nav);
    assert_eq!(series(&s, "il/loss"), il);
    let success: Vec<f32> = series(&s, "train/success").iter().map(|x| x.1).collect();
    assert_eq!(success, [1.0, 0.0, 0.0].repeat(4)[..10]);
    // The wall clock as the file has it, and the relative wall time its running sum (a
    // validation's that of the episodes before it).
    let text = std::fs::read_to_string(dir.join(value::TIMING.file)).unwrap();
    let logged: Vec<(f64, f64)> = text
        .lines()
        .skip(1)
        .map(|l| {
            let f: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            (f[1], f[2])
        })
        .collect();
    let act: Vec<(i64, f32)> = (0..10).map(|k| (k, logged[k as usize].0 as f32)).collect();
    assert_eq!(series(&s, "time/act_seconds"), act);
    assert_ne!(
        act[1].1,
        (0.123_456_789_1f64 * 2.0) as f32,
        "rounded to the file's digits"
    );
    let events = tensorboard::read(&dir.join(FILE)).unwrap();
    let start = events[0].wall_time;
    let mut sum = 0.0;
    for e in &events[1..] {
        if e.values.iter().any(|(t, _)| t == "time/act_seconds") {
            let (a, t) = logged[e.step as usize];
            sum += a + t;
        }
        assert_eq!(e.wall_time, start + sum);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_value_rebuild_after_the_csvs_are_cut_back_holds_each_of_their_steps_once() {
    let (dir, whole) = (tmpdir("value-resume"), tmpdir("value-whole"));
    let calls = value_calls();
    let mut events = Events::value(&whole).unwrap();
    play(&mut events, &calls);
    drop(events);
    // Killed in stage 2 after its episode 3, the checkpoint at its episode 2: the CSVs cut
    // back to the checkpoint (its validation at episode 2 comes after it), the event file
    // holding every event before the kill and half of one more.
    let at = calls
        .iter()
        .position(|c| matches!(c, Call::Val(v) if v.stage == 2 && v.stage_episode == 2))
        .unwrap();
    let mut events = Events::value(&dir).unwrap();
    play(&mut events, &calls[..at + 3]);
    drop(events);
    write_value(&dir, &calls[..at]);
    let path = dir.join(FILE);
    let mut bytes = std::fs::read(&path).unwrap();
    let half = tensorboard::record(&[0x10, 0x07]);
    bytes.extend_from_slice(&half[..half.len() - 5]);
    std::fs::write(&path, &bytes).unwrap();
    // The resume rewrites the file, then logs the rows after the checkpoint again.
    let mut events = Events::value(&dir).unwrap();
    play(&mut events, &calls[at..]);
    drop(events);
    let resumed = scalars(&dir);
    assert_eq!(resumed, scalars(&whole));
    let steps = |tag: &str| -> Vec<i64> { series(&resumed, tag).iter().map(|x| x.0).collect() };
    assert_eq!(steps("train/epsilon"), (0..10).collect::<Vec<_>>());
    // A stage's last validation and the next stage's first are both at episode 5.
    assert_eq!(steps("val/success_rate"), vec![0, 2, 4, 5, 5, 7, 9, 10]);
    let _ = (
        std::fs::remove_dir_all(&dir),
        std::fs::remove_dir_all(&whole),
    );
}

#[test]
fn a_ppo_runs_appended_events_are_the_bytes_rebuilt_from_its_csvs() {
    let dir = tmpdir("ppo");
    let mut events = Events::ppo(&dir).unwrap();
    let (mut updates, mut val, mut timing) = (vec![], vec![], vec![]);
    for u in 0..=6u64 {
        if u.is_multiple_of(3) || u == 6 {
            let r = PpoValRow::new(u, u * 512, &metrics(u));
            events.ppo_validation(&r).unwrap();
            val.push(r);
        }
        if u == 6 {
            break;
        }
        let r = UpdateRow {
            update: u,
            steps: (u + 1) * 512,
            lr: 3e-4,
            episodes: u,
            mean_return: if u == 0 { f64::NAN } else { 1.0 / u as f64 },
            success_rate: if u == 0 { f64::NAN } else { 0.5 },
            policy_loss: -0.01 * u as f32,
            value_loss: 0.3,
            entropy: 1.2,
            approx_kl: 0.001,
            clip_fraction: 0.1,
            grad_norm: 0.7,
        };
        let t = PpoTimingRow {
            update: u,
            seconds: 0.25 * (u + 1) as f64 + 1e-9,
            steps_per_s: 2048.04,
        };
        events.update(&r, Some(&t)).unwrap();
        updates.push(r);
        timing.push(t);
    }
    events.flush().unwrap();
    drop(events);
    write(&dir.join(ppo::UPDATES.file), &updates).unwrap();
    write(&dir.join(ppo::VAL.file), &val).unwrap();
    write(&dir.join(ppo::TIMING.file), &timing).unwrap();
    let live = std::fs::read(dir.join(FILE)).unwrap();
    Events::ppo(&dir).unwrap();
    assert_eq!(std::fs::read(dir.join(FILE)).unwrap(), live);
    let s = scalars(&dir);
    let ret = series(&s, "ppo/mean_return");
    assert!(ret[0].1.is_nan() && ret[2] == (2, 0.5));
    let loss: Vec<(i64, f32)> = updates
        .iter()
        .map(|r| (r.update as i64, r.policy_loss))
        .collect();
    assert_eq!(series(&s, "ppo/policy_loss"), loss);
    assert_eq!(series(&s, "time/seconds")[5], (5, 1.5));
    assert_eq!(series(&s, "time/steps_per_s")[0], (0, 2048.0));
    let val_steps: Vec<i64> = series(&s, "val/steps").iter().map(|x| x.0).collect();
    assert_eq!(val_steps, vec![0, 3, 6]);
    assert_eq!(series(&s, "val/steps")[1], (3, 1536.0));
    let _ = std::fs::remove_dir_all(&dir);
}
