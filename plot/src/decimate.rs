//! Min/max decimation for drawing: a run of 60 000 ticks has far more points than a figure
//! has pixel columns, and drawing every point is slow while skipping points hides peaks.
//! Keeping, per column, the lowest and the highest point (in time order) draws exactly the
//! same picture as all the points would.

/// The points of `points` (x ascending) reduced to at most two per column of `columns`
/// equal columns over `x_range`: each column's minimum and maximum, in x order. Points with
/// a non-finite coordinate are left out (a diverging run's last rows).
pub fn min_max(
    points: impl IntoIterator<Item = (f64, f64)>,
    x_range: (f64, f64),
    columns: usize,
) -> Vec<(f64, f64)> {
    let (x0, x1) = x_range;
    let columns = columns.max(1);
    let width = (x1 - x0).max(f64::MIN_POSITIVE);
    let mut out = Vec::with_capacity(2 * columns + 2);
    let mut current: Option<(usize, (f64, f64), (f64, f64))> = None;
    let flush = |out: &mut Vec<(f64, f64)>, lo: (f64, f64), hi: (f64, f64)| {
        let (a, b) = if lo.0 <= hi.0 { (lo, hi) } else { (hi, lo) };
        out.push(a);
        if b != a {
            out.push(b);
        }
    };
    for p in points {
        if !(p.0.is_finite() && p.1.is_finite()) {
            continue;
        }
        let col =
            (((p.0 - x0) / width * columns as f64).floor().max(0.0) as usize).min(columns - 1);
        match &mut current {
            Some((c, lo, hi)) if *c == col => {
                if p.1 < lo.1 {
                    *lo = p;
                }
                if p.1 > hi.1 {
                    *hi = p;
                }
            }
            _ => {
                if let Some((_, lo, hi)) = current.take() {
                    flush(&mut out, lo, hi);
                }
                current = Some((col, p, p));
            }
        }
    }
    if let Some((_, lo, hi)) = current {
        flush(&mut out, lo, hi);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::min_max;

    #[test]
    fn keeps_each_columns_extremes_in_time_order() {
        // 60 000 points of a slow sine with one spike: the spike survives.
        let pts: Vec<(f64, f64)> = (0..60_000)
            .map(|k| {
                let t = k as f64 * 1e-3;
                (t, if k == 31_234 { 50.0 } else { t.sin() })
            })
            .collect();
        let d = min_max(pts.iter().copied(), (0.0, 60.0), 500);
        assert!(d.len() <= 1000, "{}", d.len());
        assert!(d.contains(&(31.234, 50.0)));
        assert!(d.windows(2).all(|w| w[0].0 < w[1].0));
        let lowest = pts.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
        assert_eq!(d.iter().map(|p| p.1).fold(f64::INFINITY, f64::min), lowest);
    }

    #[test]
    fn few_points_pass_unchanged_and_non_finite_ones_are_dropped() {
        let pts = [(0.0, 1.0), (1.0, f64::NAN), (2.0, 3.0)];
        assert_eq!(min_max(pts, (0.0, 2.0), 100), vec![(0.0, 1.0), (2.0, 3.0)]);
        assert!(min_max([], (0.0, 1.0), 10).is_empty());
    }
}
