//! The 8-parameter quadratic planar motion model (Adiv; Longuet-Higgins;
//! Motion2D's `MDL_QUADRATIC_PLANAR`) and its least-squares fit.
//!
//! A plane `1/Z = (1 − γ1 x − γ2 y)/Z0` (Eq. 12) seen by a camera moving
//! with `(U, V, W)` and rotating with `(A, B, C)` has, by Eq. 10, exactly the
//! instantaneous flow
//!
//! ```text
//! u = a1 + a2 x + a3 y + q1 x² + q2 x y
//! v = a4 + a5 x + a6 y + q1 x y + q2 y²
//! ```
//!
//! with `a1 … a6` those of Eq. 13 and `q1 = −B − W γ1/Z0`,
//! `q2 = A − W γ2/Z0`. The 6-parameter affine fit of Eq. 11 absorbs the
//! quadratic terms into the first-order ones (the mean of `y²` over the image
//! into `a4`, of `x²` into `a1`), a bias of `q2 <y²>` on `a4` that matters
//! on an inclined floor; fitting the 8-parameter model leaves `a1 … a6` the
//! first-order terms at the principal point that Eq. 13 describes.
//!
//! The rows are those of [`crate::motion::affine`] plus the two columns
//! `x (gx x + gy y)` and `y (gx x + gy y)`; the 8×8 normal equations are
//! built from the moments of [`crate::motion::affine::accumulate_quadratic`]
//! and solved with the same Jacobi equilibration and conditioning report.

use crate::camera::{FocalPoint, Intrinsics};
use crate::motion::affine::{
    accumulate_quadratic, column_positions, AffineFit, Moments, Roi, SolveLimits, UnitWeights,
};
use crate::motion::derivatives::Derivatives;
use crate::observation::{AffineParams, Degeneracy};
use nalgebra::{SMatrix, SVector};

/// 8×8 normal matrix.
pub type Matrix8 = SMatrix<f64, 8, 8>;
/// 8-vector.
pub type Vector8 = SVector<f64, 8>;

/// The image-motion model fitted by the affine estimators (scenario field
/// `[estimator] model`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum MotionModel {
    /// The 6-parameter affine model of Eq. 11 (the report's choice, §5.3).
    #[default]
    Affine,
    /// The 8-parameter quadratic planar model (see the module documentation):
    /// `a1 … a6` free of the bias of the quadratic terms.
    Quadratic,
}

/// The flow `(u, v)` of the quadratic model at `p` (per frame if the
/// parameters are).
pub fn quadratic_flow_at(a: &AffineParams, q: [f64; 2], p: FocalPoint) -> (f64, f64) {
    let (u, v) = a.flow_at(p);
    let r = q[0] * p.x + q[1] * p.y;
    (u + p.x * r, v + p.y * r)
}

/// The exact `(a1 … a6, [q1, q2])` of a plane `Z = Z0 + γ1 X + γ2 Y` (camera
/// frame) for the translation `(U, V, W)` and rotation `(A, B, C)` of the
/// camera (Eqs. 10, 12, 13), instantaneous, per unit time.
pub fn planar_parameters(
    translation: [f64; 3],
    rotation: [f64; 3],
    z0: f64,
    gamma: [f64; 2],
) -> (AffineParams, [f64; 2]) {
    let [u, v, w] = translation;
    let [a, b, c] = rotation;
    let [g1, g2] = gamma;
    let p = AffineParams([
        -u / z0 - b,
        (g1 * u + w) / z0,
        g2 * u / z0 + c,
        -v / z0 + a,
        g1 * v / z0 - c,
        (g2 * v + w) / z0,
    ]);
    (p, [-b - w * g1 / z0, a - w * g2 / z0])
}

/// A column of the quadratic rows: up to two terms `g_c · x^ex y^ey`, with
/// `c` 0 for `Ix`, 1 for `Iy`.
const COLUMNS: [[(usize, u32, u32); 2]; 8] = [
    [(0, 0, 0), (2, 0, 0)],
    [(0, 1, 0), (2, 0, 0)],
    [(0, 0, 1), (2, 0, 0)],
    [(1, 0, 0), (2, 0, 0)],
    [(1, 1, 0), (2, 0, 0)],
    [(1, 0, 1), (2, 0, 0)],
    [(0, 2, 0), (1, 1, 1)],
    [(0, 1, 1), (1, 0, 2)],
];

/// `Σ w g_a g_b x^ex y^ey` from the moments (`p` = 0: `Ix²`, 1: `Ix Iy`,
/// 2: `Iy²`), pixel-unit gradients.
fn spatial(m: &Moments, p: usize, ex: u32, ey: u32) -> f64 {
    let h = &m.high.spatial[p];
    match (ex, ey) {
        (0, 0) => m.spatial[p][0],
        (1, 0) => m.spatial[p][1],
        (0, 1) => m.spatial[p][2],
        (2, 0) => m.spatial[p][3],
        (1, 1) => m.spatial[p][4],
        (0, 2) => m.spatial[p][5],
        (3, 0) => h[0],
        (2, 1) => h[1],
        (1, 2) => h[2],
        (0, 3) => h[3],
        (4, 0) => h[4],
        (3, 1) => h[5],
        (2, 2) => h[6],
        (1, 3) => h[7],
        (0, 4) => h[8],
        _ => 0.0,
    }
}

/// `Σ w g_c It x^ex y^ey` from the moments.
fn temporal(m: &Moments, c: usize, ex: u32, ey: u32) -> f64 {
    match (ex, ey) {
        (0, 0) => m.temporal[c][0],
        (1, 0) => m.temporal[c][1],
        (0, 1) => m.temporal[c][2],
        (2, 0) => m.high.temporal[c][0],
        (1, 1) => m.high.temporal[c][1],
        (0, 2) => m.high.temporal[c][2],
        _ => 0.0,
    }
}

/// The 8×8 normal matrix and right-hand side (focal units) of the quadratic
/// model; the moments must come from [`accumulate_quadratic`].
pub fn normal_equations(m: &Moments, cam: &Intrinsics) -> (Matrix8, Vector8) {
    let f = [cam.fx, cam.fy];
    let pidx = [[0, 1], [1, 2]];
    let mut n = Matrix8::zeros();
    let mut rhs = Vector8::zeros();
    for a in 0..8 {
        for &(ca, xa, ya) in COLUMNS[a].iter().filter(|t| t.0 < 2) {
            rhs[a] -= f[ca] * temporal(m, ca, xa, ya);
            for b in a..8 {
                for &(cb, xb, yb) in COLUMNS[b].iter().filter(|t| t.0 < 2) {
                    n[(a, b)] += f[ca] * f[cb] * spatial(m, pidx[ca][cb], xa + xb, ya + yb);
                }
            }
        }
    }
    for a in 0..8 {
        for b in 0..a {
            n[(a, b)] = n[(b, a)];
        }
    }
    (n, rhs)
}

/// The column units of [`solve_equilibrated8`]: those of
/// [`crate::motion::affine::parameter_units`] plus `1/(r_x r)` and
/// `1/(r_y r)` for `q1, q2` (`r = max(r_x, r_y)`, half image size in focal
/// units): the conditioning with coordinates normalised to about `[−1, 1]`.
pub fn parameter_units8(cam: &Intrinsics) -> [f64; 8] {
    let (w, h) = cam.focal_size();
    let (rx, ry) = (0.5 * w, 0.5 * h);
    let r = rx.max(ry);
    [
        1.0,
        1.0 / rx,
        1.0 / ry,
        1.0,
        1.0 / rx,
        1.0 / ry,
        1.0 / (rx * r),
        1.0 / (ry * r),
    ]
}

/// [`crate::motion::affine::solve_equilibrated`] for the 8×8 system.
pub fn solve_equilibrated8(
    n: &Matrix8,
    rhs: &Vector8,
    units: [f64; 8],
) -> Result<([f64; 8], f64), Degeneracy> {
    crate::motion::affine::solve_equilibrated_impl!(n, rhs, units, 8)
}

impl Moments {
    /// Solves the quadratic-model normal equations (moments from
    /// [`accumulate_quadratic`]); `a1 … a6` in [`AffineFit::params`], `q1, q2`
    /// in [`AffineFit::quadratic`]. Fewer than `max(min_pixels, 8)` samples is
    /// [`Degeneracy::NoTexture`]; moments without [`Moments::high`] are
    /// [`Degeneracy::BadInput`].
    pub fn solve_quadratic(
        &self,
        cam: &Intrinsics,
        limits: SolveLimits,
    ) -> Result<AffineFit, Degeneracy> {
        let pixels_used = self.count;
        if pixels_used < limits.min_pixels.max(8) {
            return Err(Degeneracy::NoTexture { pixels_used });
        }
        if !self.high.present {
            return Err(Degeneracy::BadInput {
                reason: "quadratic fit of moments without the higher moments".into(),
            });
        }
        let (n, rhs) = normal_equations(self, cam);
        let (p, condition) = solve_equilibrated8(&n, &rhs, parameter_units8(cam))?;
        if condition.is_nan() || condition > limits.max_condition {
            return Err(Degeneracy::IllConditioned { condition });
        }
        if !p.iter().all(|v| v.is_finite()) {
            return Err(Degeneracy::NonFinite {
                what: "quadratic motion parameters",
            });
        }
        Ok(AffineFit {
            params: AffineParams([p[0], p[1], p[2], p[3], p[4], p[5]]),
            pixels_used,
            condition,
            quadratic: Some([p[6], p[7]]),
            normal: n,
            scale: None,
        })
    }
}

/// Plain least squares of the quadratic planar model over the whole
/// derivative grid (the counterpart of
/// [`crate::motion::affine::affine_ls`]); `xs` is a reused buffer. Returns a
/// displacement per frame.
pub fn quadratic_ls(
    d: &Derivatives,
    cam: &Intrinsics,
    threshold: f64,
    limits: SolveLimits,
    xs: &mut Vec<f32>,
) -> Result<AffineFit, Degeneracy> {
    column_positions(d, cam, xs);
    let mo = accumulate_quadratic(d, cam, threshold, Roi::full(d), xs, &UnitWeights);
    mo.solve_quadratic(cam, limits)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::motion::affine::{accumulate, affine_ls};

    const LIM: SolveLimits = SolveLimits {
        min_pixels: 8,
        max_condition: 1e7,
    };

    /// Derivatives satisfying the constraint exactly for the quadratic
    /// motion `(a, q)`, gradients of varied direction.
    fn exact(cam: &Intrinsics, a: [f64; 6], q: [f64; 2]) -> Derivatives {
        let mut d = Derivatives {
            width: 43,
            height: 31,
            cell: 2,
            ..Default::default()
        };
        let p = AffineParams(a);
        for j in 0..d.height {
            for i in 0..d.width {
                let ang = (i * 7 + j * 13) as f64 * 0.37;
                let (gx, gy) = (10.0 * ang.cos(), 10.0 * ang.sin());
                let f = cam.to_focal(d.position(i, j));
                let (u, v) = quadratic_flow_at(&p, q, f);
                d.ix.push(gx as f32);
                d.iy.push(gy as f32);
                d.it.push((-(gx * cam.fx * u + gy * cam.fy * v)) as f32);
            }
        }
        d
    }

    #[test]
    fn exact_quadratic_constraints_are_recovered_and_affine_is_biased() {
        let cam = Intrinsics::new(45, 33, 60.0, 55.0, 21.0, 17.0).unwrap();
        let a = [0.01, 0.003, -0.002, -0.008, 0.001, 0.004];
        let q = [0.02, -0.03];
        let d = exact(&cam, a, q);
        let fit = quadratic_ls(&d, &cam, 1.0, LIM, &mut Vec::new()).unwrap();
        for (k, (got, want)) in fit.params.0.iter().zip(a).enumerate() {
            assert!((got - want).abs() < 2e-6, "a{} = {got} vs {want}", k + 1);
        }
        let fq = fit.quadratic.unwrap();
        assert!(
            (fq[0] - q[0]).abs() < 2e-5 && (fq[1] - q[1]).abs() < 2e-5,
            "{fq:?}"
        );
        assert!(
            fit.condition >= 1.0 && fit.condition < 1e4,
            "{}",
            fit.condition
        );
        // The affine fit of the same samples absorbs q2 <y²> into a4.
        let aff = affine_ls(&d, &cam, 1.0, LIM, &mut Vec::new()).unwrap();
        assert!((aff.params.0[3] - a[3]).abs() > 1e-4, "{:?}", aff.params);
    }

    #[test]
    fn affine_moments_refuse_the_quadratic_solve_and_few_pixels_are_no_texture() {
        let cam = Intrinsics::new(45, 33, 60.0, 55.0, 21.0, 17.0).unwrap();
        let d = exact(&cam, [0.01, 0.0, 0.0, 0.0, 0.0, 0.0], [0.0; 2]);
        let mut xs = Vec::new();
        column_positions(&d, &cam, &mut xs);
        let mo = accumulate(&d, &cam, 1.0, Roi::full(&d), &xs, &UnitWeights);
        assert!(matches!(
            mo.solve_quadratic(&cam, LIM),
            Err(Degeneracy::BadInput { .. })
        ));
        let mut d7 = d.clone();
        for k in 7..d7.len() {
            d7.ix[k] = 0.0;
            d7.iy[k] = 0.0;
        }
        assert_eq!(
            quadratic_ls(&d7, &cam, 1.0, LIM, &mut xs),
            Err(Degeneracy::NoTexture { pixels_used: 7 })
        );
        // One gradient direction only: refused, never NaN.
        let mut ds = d.clone();
        ds.iy.iter_mut().for_each(|v| *v = 0.0);
        ds.ix.iter_mut().for_each(|v| *v = 10.0);
        match quadratic_ls(&ds, &cam, 1.0, LIM, &mut xs) {
            Err(Degeneracy::IllConditioned { condition }) => assert!(!condition.is_nan()),
            other => panic!("expected IllConditioned, got {other:?}"),
        }
    }

    #[test]
    fn planar_parameters_match_the_flow_of_eq_10() {
        // Eq. 10 with 1/Z from Eq. 12 equals the quadratic model exactly.
        let (t, r, z0, g) = ([0.1, -0.2, 0.3], [0.01, -0.02, 0.005], 1.5, [0.2, -0.7]);
        let (a, q) = planar_parameters(t, r, z0, g);
        for (x, y) in [(0.1, -0.2), (-0.3, 0.15), (0.0, 0.0), (0.25, 0.2)] {
            let iz = (1.0 - g[0] * x - g[1] * y) / z0;
            let u = iz * (-t[0] + x * t[2]) + r[0] * x * y - r[1] * (1.0 + x * x) + r[2] * y;
            let v = iz * (-t[1] + y * t[2]) + r[0] * (1.0 + y * y) - r[1] * x * y - r[2] * x;
            let (mu, mv) = quadratic_flow_at(&a, q, FocalPoint::new(x, y));
            assert!((u - mu).abs() < 1e-12 && (v - mv).abs() < 1e-12);
        }
    }
}
