//! Where a chart's legend hides the fewest data points. Used by
//! `dynservo plot` (PNG figures) and by the recording's blueprint (the
//! viewer's time-series legends), so both put the legend in the same place.

/// A corner of a chart.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Corner {
    /// Top right (the first choice when corners tie).
    UpperRight,
    /// Top left.
    UpperLeft,
    /// Bottom right.
    LowerRight,
    /// Bottom left.
    LowerLeft,
}

/// The corner whose box (`size.0` of the x range wide, `size.1` of the y
/// range tall: the legend's share of the chart) holds the fewest of
/// `points`, for a chart spanning `x` × `y`. Ties go in the order of
/// [`Corner`]'s variants.
pub fn least_covered_corner<'a>(
    points: impl Iterator<Item = &'a (f64, f64)> + Clone,
    x: (f64, f64),
    y: (f64, f64),
    size: (f64, f64),
) -> Corner {
    let (w, h) = (size.0 * (x.1 - x.0), size.1 * (y.1 - y.0));
    let corners = [
        (Corner::UpperRight, x.1 - w, x.1, y.1 - h, y.1),
        (Corner::UpperLeft, x.0, x.0 + w, y.1 - h, y.1),
        (Corner::LowerRight, x.1 - w, x.1, y.0, y.0 + h),
        (Corner::LowerLeft, x.0, x.0 + w, y.0, y.0 + h),
    ];
    let mut best = (usize::MAX, Corner::UpperRight);
    for (c, x0, x1, y0, y1) in corners {
        let n = points
            .clone()
            .filter(|&&(px, py)| px >= x0 && px <= x1 && py >= y0 && py <= y1)
            .count();
        if n < best.0 {
            best = (n, c);
        }
    }
    best.1
}

/// `[lo, hi]` of the points' coordinates, or `None` without points.
pub fn extent<'a>(
    points: impl Iterator<Item = &'a (f64, f64)>,
) -> Option<((f64, f64), (f64, f64))> {
    let mut b: Option<((f64, f64), (f64, f64))> = None;
    for &(x, y) in points {
        let ((x0, x1), (y0, y1)) = b.get_or_insert(((x, x), (y, y)));
        *x0 = x0.min(x);
        *x1 = x1.max(x);
        *y0 = y0.min(y);
        *y1 = y1.max(y);
    }
    b
}

#[cfg(test)]
mod tests {
    use super::*;

    const PNG: (f64, f64) = (0.35, 0.30);

    #[test]
    fn legends_avoid_the_curves() {
        // Falling from the upper left to the lower right: upper right is free.
        let falling: Vec<(f64, f64)> = (0..=100).map(|i| (i as f64, 100.0 - i as f64)).collect();
        let (x, y) = extent(falling.iter()).unwrap();
        assert_eq!(
            least_covered_corner(falling.iter(), x, y, PNG),
            Corner::UpperRight
        );
        // Rising from the lower left, then flat along the top, plus a flat
        // start along the top left: only the lower right is free.
        let mut pts: Vec<(f64, f64)> = (0..=50).map(|i| (i as f64, 2.0 * i as f64)).collect();
        pts.extend((51..=100).map(|i| (i as f64, 100.0)));
        pts.extend((0..=30).map(|i| (i as f64 * 0.3, 100.0)));
        let (x, y) = extent(pts.iter()).unwrap();
        assert_eq!(
            least_covered_corner(pts.iter(), x, y, PNG),
            Corner::LowerRight
        );
        // Rising diagonal: the upper left wins the tie-break after the
        // occupied upper right.
        let rising: Vec<(f64, f64)> = (0..=100).map(|i| (i as f64, i as f64)).collect();
        let (x, y) = extent(rising.iter()).unwrap();
        assert_eq!(
            least_covered_corner(rising.iter(), x, y, PNG),
            Corner::UpperLeft
        );
        assert_eq!(extent([].iter()), None);
    }
}
