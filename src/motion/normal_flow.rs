//! Normal flow `V_n = −It ∇I / |∇I|²` (§4.1) on the derivative grid, and
//! subsampled arrows for drawing it.

use crate::motion::derivatives::Derivatives;

/// Normal flow of sample `k` in pixels per frame, `None` when the gradient
/// magnitude does not exceed `threshold` (gray levels per pixel).
#[inline]
pub fn normal_flow_px(d: &Derivatives, k: usize, threshold: f64) -> Option<[f32; 2]> {
    let (gx, gy, gt) = (d.ix[k], d.iy[k], d.it[k]);
    let g2 = gx * gx + gy * gy;
    if g2.is_nan() || g2 <= (threshold * threshold) as f32 || !g2.is_finite() {
        return None;
    }
    let s = -gt / g2;
    Some([s * gx, s * gy])
}

/// Normal-flow arrows for drawing: for every `step`-th sample in both
/// directions whose gradient exceeds `threshold`, pushes
/// `(origin, vector)` where `origin` is the sample position in continuous
/// pixel coordinates (see [`Derivatives::position`]) and `vector` the normal
/// flow in pixels per frame. `out` is cleared first and reused. `step = 0`
/// is treated as 1.
pub fn normal_flow_arrows(
    d: &Derivatives,
    threshold: f64,
    step: usize,
    out: &mut Vec<([f32; 2], [f32; 2])>,
) {
    out.clear();
    let step = step.max(1);
    let off = d.offset() as f32;
    for j in (0..d.height).step_by(step) {
        for i in (0..d.width).step_by(step) {
            if let Some(v) = normal_flow_px(d, j * d.width + i, threshold) {
                out.push(([i as f32 + off, j as f32 + off], v));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normal_flow_is_the_projection_of_the_flow_on_the_gradient() {
        // Flow (1.5, −0.5) px/frame, gradient (3, 4): It = −(3·1.5 − 4·0.5) = −2.5,
        // V_n = (V·n) n = 2.5/5 · (0.6, 0.8) = (0.3, 0.4).
        let d = Derivatives {
            width: 3,
            height: 2,
            cell: 4,
            ix: vec![3.0, 0.1, 3.0, 3.0, 3.0, 3.0],
            iy: vec![4.0, 0.0, 4.0, 4.0, 4.0, 4.0],
            it: vec![-2.5; 6],
        };
        let v = normal_flow_px(&d, 0, 1.0).unwrap();
        assert!((v[0] - 0.3).abs() < 1e-6 && (v[1] - 0.4).abs() < 1e-6);
        assert!(normal_flow_px(&d, 1, 1.0).is_none());
        let mut arrows = Vec::new();
        normal_flow_arrows(&d, 1.0, 2, &mut arrows);
        // Step 2 visits samples (0,0) and (2,0) only.
        assert_eq!(arrows.len(), 2);
        assert_eq!(arrows[1].0, [4.0, 2.0]);
    }
}
