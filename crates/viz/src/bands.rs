//! Curves of a group of runs — the seeds of one recipe — as their mean and the band they
//! span. On a common grid of x (training episodes of value runs, environment steps of PPO
//! runs),
//!
//! `mean(x) = (1/n) Σ_r y_r(x)`,  `band(x) = [min_r y_r(x), max_r y_r(x)]`,
//!
//! where `y_r(x)` is run r's latest point in `(x − reach, x]`. An x at which any run has no
//! point (it has not got that far, or a window without a success has no navigation time) is
//! left out, so the mean never silently averages fewer runs than the legend says.

use crate::curves::Curves;

/// The mean curves of a group and the lower and upper edges of its band; all three share
/// their x values.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Spread {
    pub mean: Curves,
    pub lo: Curves,
    pub hi: Curves,
}

/// Aggregates `runs` on `grid` (sorted) with points looked up within `reach` episodes.
pub fn spread(runs: &[Curves], grid: &[f64], reach: f64) -> Spread {
    let mut s = Spread::default();
    let one = |read: fn(&Curves) -> &Vec<(f64, f64)>| {
        let series: Vec<&[(f64, f64)]> = runs.iter().map(|c| read(c).as_slice()).collect();
        let (mut mean, mut lo, mut hi) = (Vec::new(), Vec::new(), Vec::new());
        for &x in grid {
            if let Some((m, l, h)) = at(&series, x, reach) {
                mean.push((x, m));
                lo.push((x, l));
                hi.push((x, h));
            }
        }
        (mean, lo, hi)
    };
    (s.mean.success, s.lo.success, s.hi.success) = one(|c| &c.success);
    (s.mean.collision, s.lo.collision, s.hi.collision) = one(|c| &c.collision);
    (s.mean.nav_time, s.lo.nav_time, s.hi.nav_time) = one(|c| &c.nav_time);
    (s.mean.reward, s.lo.reward, s.hi.reward) = one(|c| &c.reward);
    s
}

/// Mean, lowest and highest of the runs' values at `x`; None if a run has no point there.
fn at(series: &[&[(f64, f64)]], x: f64, reach: f64) -> Option<(f64, f64, f64)> {
    let (mut sum, mut lo, mut hi) = (0.0, f64::INFINITY, f64::NEG_INFINITY);
    for points in series {
        let i = points.partition_point(|p| p.0 <= x);
        let &(px, y) = points[..i].last()?;
        if px <= x - reach {
            return None;
        }
        sum += y;
        lo = lo.min(y);
        hi = hi.max(y);
    }
    (!series.is_empty()).then(|| (sum / series.len() as f64, lo, hi))
}

/// The grid of training curves: every `step` episodes up to the furthest run, with `step`
/// chosen so the grid has at most `max_points` points; returns the grid and the step.
pub fn training_grid(runs: &[Curves], max_points: usize) -> (Vec<f64>, f64) {
    training_grid_every(runs, max_points, 1.0)
}

/// [`training_grid`] with a step of at least `min_step`: the spacing of a PPO run's points
/// (the environment steps of one update), so that every grid point finds each run's point
/// within reach.
pub fn training_grid_every(runs: &[Curves], max_points: usize, min_step: f64) -> (Vec<f64>, f64) {
    let x_max = runs
        .iter()
        .filter_map(|c| c.success.last().map(|p| p.0))
        .fold(0.0f64, f64::max);
    let step = (x_max / max_points.max(1) as f64)
        .ceil()
        .max(1.0)
        .max(min_step);
    let n = (x_max / step).floor() as usize;
    ((0..=n).map(|k| k as f64 * step).collect(), step)
}

/// The grid of validation curves: every episode at which any run validated.
pub fn validation_grid(runs: &[Curves]) -> Vec<f64> {
    let mut xs: Vec<f64> = runs
        .iter()
        .flat_map(|c| [&c.success, &c.collision, &c.nav_time, &c.reward])
        .flat_map(|v| v.iter().map(|p| p.0))
        .collect();
    xs.sort_by(f64::total_cmp);
    xs.dedup();
    xs
}

/// Splits band points `(x, lo, hi)` where consecutive x are more than `gap` apart, so a
/// band is not drawn across episodes where it has no value.
pub fn segments(lo: &[(f64, f64)], hi: &[(f64, f64)], gap: f64) -> Vec<Vec<(f64, f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64, f64)>> = Vec::new();
    for (l, h) in lo.iter().zip(hi) {
        match out.last_mut() {
            Some(seg) if seg.last().is_some_and(|p| l.0 - p.0 <= gap) => seg.push((l.0, l.1, h.1)),
            _ => out.push(vec![(l.0, l.1, h.1)]),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn curves(success: &[(f64, f64)]) -> Curves {
        Curves {
            success: success.to_vec(),
            ..Curves::default()
        }
    }

    #[test]
    fn mean_and_band_where_every_run_has_a_point() {
        let a = curves(&[(0.0, 0.0), (1.0, 0.2), (2.0, 0.4), (3.0, 0.6)]);
        let b = curves(&[(1.0, 0.6), (2.0, 0.8)]);
        let s = spread(&[a, b], &[0.0, 1.0, 2.0, 3.0], 1.0);
        // x = 0: b has no point yet; x = 3: b's last point (2) is a whole step back.
        assert_eq!(s.mean.success, vec![(1.0, 0.4), (2.0, 0.6000000000000001)]);
        assert_eq!(s.lo.success, vec![(1.0, 0.2), (2.0, 0.4)]);
        assert_eq!(s.hi.success, vec![(1.0, 0.6), (2.0, 0.8)]);
        assert!(s.mean.reward.is_empty(), "no run has a reward curve");
    }

    #[test]
    fn a_point_within_reach_stands_for_the_grid_point() {
        let a = curves(&[(0.0, 1.0), (9.0, 0.5)]);
        let s = spread(&[a], &[5.0, 10.0, 20.0], 5.0);
        assert_eq!(s.mean.success, vec![(10.0, 0.5)]);
    }

    #[test]
    fn grids_and_segments() {
        let a = curves(&[(10.0, 0.0), (1000.0, 1.0)]);
        let (grid, step) = training_grid(std::slice::from_ref(&a), 100);
        assert_eq!(step, 10.0);
        assert_eq!(grid.len(), 101);
        assert_eq!(grid.last(), Some(&1000.0));
        let b = curves(&[(10.0, 0.0), (500.0, 1.0)]);
        assert_eq!(validation_grid(&[a, b]), vec![10.0, 500.0, 1000.0]);
        let lo = [(0.0, 0.1), (1.0, 0.2), (5.0, 0.3)];
        let hi = [(0.0, 0.5), (1.0, 0.6), (5.0, 0.7)];
        let segs = segments(&lo, &hi, 1.5);
        assert_eq!(
            segs,
            vec![
                vec![(0.0, 0.1, 0.5), (1.0, 0.2, 0.6)],
                vec![(5.0, 0.3, 0.7)]
            ]
        );
    }
}
