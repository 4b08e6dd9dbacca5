//! Affine motion by least squares (§5.3): the six parameters of Eq. 11,
//! centred on the principal point, from the motion constraint
//! `Ix u + Iy v + It = 0` at every derivative sample whose gradient magnitude
//! exceeds the threshold.
//!
//! With focal-unit gradient `g = (fx Ix, fy Iy)` and focal position `(x, y)`
//! of the sample, each sample gives one row `φ·a = −It` with
//! `φ = (gx, gx x, gx y, gy, gy x, gy y)`. The 6×6 normal equations
//! `(Σ w φφᵀ) a = −Σ w φ It` are accumulated as moments (per row in `f32`
//! lanes, across rows in `f64`) and solved after Jacobi equilibration
//! (`D N D` with `D = diag(N)^{-1/2}`); the reported condition number is the
//! 2-norm condition of the normal matrix with image coordinates normalised to
//! `[−1, 1]` (see [`solve_equilibrated`]). The result is a displacement per frame in focal
//! units; [`crate::motion::Estimator`] divides by the frame interval.
//!
//! The same accumulation, with a weight per sample, is the inner step of the
//! robust estimator ([`crate::motion::robust`]).

use crate::camera::Intrinsics;
use crate::motion::derivatives::Derivatives;
use crate::observation::{AffineParams, Degeneracy};
use nalgebra::{Matrix6, Vector6};

/// A rectangle of derivative samples `[i0, i1) × [j0, j1)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Roi {
    /// First column.
    pub i0: usize,
    /// One past the last column.
    pub i1: usize,
    /// First row.
    pub j0: usize,
    /// One past the last row.
    pub j1: usize,
}

impl Roi {
    /// The whole derivative grid.
    pub fn full(d: &Derivatives) -> Self {
        Roi {
            i0: 0,
            i1: d.width,
            j0: 0,
            j1: d.height,
        }
    }

    /// The grid shrunk by `m` samples on every side (possibly empty).
    pub fn inset(d: &Derivatives, m: usize) -> Self {
        let i0 = m.min(d.width);
        let j0 = m.min(d.height);
        Roi {
            i0,
            i1: d.width.saturating_sub(m).max(i0),
            j0,
            j1: d.height.saturating_sub(m).max(j0),
        }
    }
}

/// Result of an affine fit: the parameters as a displacement per frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AffineFit {
    /// `a1 … a6` of Eq. 11 in focal units per frame.
    pub params: AffineParams,
    /// Samples that entered the fit (above threshold, non-zero weight).
    pub pixels_used: usize,
    /// Condition number of the equilibrated normal matrix.
    pub condition: f64,
    /// `[q1, q2]` of the quadratic planar model (focal units⁻¹ per frame;
    /// see `crate::motion::quadratic`); `None` for the affine model.
    pub quadratic: Option<[f64; 2]>,
    /// The (weighted) normal matrix `N` of the last solve in focal units,
    /// `a1 … a6` then `q1, q2` (the quadratic model; identity rows and
    /// columns for the affine one). Kept as is, inverted only when the
    /// covariance is asked for ([`AffineFit::covariance`]): the robust
    /// estimator solves ~30 times per pair.
    pub normal: nalgebra::SMatrix<f64, 8, 8>,
    /// The residual scale `σ̂` of the fit, gray levels per frame: the robust
    /// scale (1.4826 · MAD) of the Tukey IRLS, or the RMS residual of plain
    /// least squares; `None` when the method did not compute it.
    pub scale: Option<f64>,
}

impl AffineFit {
    /// `N⁻¹` restricted to `a1 … a6` (for the quadratic model, the marginal
    /// of the 8 × 8 inverse), focal units² per frame² per (gray level per
    /// frame)²: the parameter covariance for unit residual variance.
    pub fn normal_inverse(&self) -> Matrix6<f64> {
        normal_inverse(&self.normal)
            .fixed_view::<6, 6>(0, 0)
            .into_owned()
    }

    /// The covariance `σ̂² N⁻¹` of `a1 … a6` (focal units² per frame²),
    /// when the residual scale is known.
    pub fn covariance(&self) -> Option<Matrix6<f64>> {
        self.scale.map(|s| self.normal_inverse() * (s * s))
    }
}

/// The 6 × 6 normal matrix of the affine model in the 8 × 8 layout of
/// [`AffineFit::normal`] (identity for `q1, q2`).
pub fn padded_normal(n: &Matrix6<f64>) -> nalgebra::SMatrix<f64, 8, 8> {
    let mut m = nalgebra::SMatrix::<f64, 8, 8>::identity();
    m.fixed_view_mut::<6, 6>(0, 0).copy_from(n);
    m
}

/// Limits that turn a fit into a [`Degeneracy`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolveLimits {
    /// Fewer samples than this is [`Degeneracy::NoTexture`] (at least 6).
    pub min_pixels: usize,
    /// A larger condition number (see `solve_equilibrated`) is
    /// [`Degeneracy::IllConditioned`].
    pub max_condition: f64,
}

/// Accumulated moments of the weighted normal equations.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Moments {
    /// `Σ w Ix² m`, `Σ w Ix Iy m`, `Σ w Iy² m` for the monomials
    /// `m = (1, x, y, x², xy, y²)` (pixel-unit gradients, focal positions).
    pub spatial: [[f64; 6]; 3],
    /// `Σ w Ix It m`, `Σ w Iy It m` for `m = (1, x, y)`.
    pub temporal: [[f64; 3]; 2],
    /// Number of samples with non-zero weight.
    pub count: usize,
    /// The higher moments the quadratic model needs (zero and not
    /// `present` after [`accumulate`]).
    pub high: HighMoments,
}

/// Moments of the quadratic planar model beyond those of the affine one.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct HighMoments {
    /// `Σ w Ix² m`, `Σ w Ix Iy m`, `Σ w Iy² m` for the monomials
    /// `m = (x³, x²y, xy², y³, x⁴, x³y, x²y², xy³, y⁴)`.
    pub spatial: [[f64; 9]; 3],
    /// `Σ w Ix It m`, `Σ w Iy It m` for `m = (x², xy, y²)`.
    pub temporal: [[f64; 3]; 2],
    /// Whether these were accumulated ([`accumulate_quadratic`]).
    pub present: bool,
}

/// The weight of a sample within one row, given its focal `x` and its
/// derivatives (pixel units). Called for every sample; the result is used
/// only when the gradient passes the threshold.
pub trait RowWeight: Copy {
    /// True when every weight is 1 (lets the SIMD kernel skip the calls).
    const UNIT: bool = false;
    /// Weight of the sample (≥ 0).
    fn weight(&self, x: f32, ix: f32, iy: f32, it: f32) -> f32;
    /// When the weight is Tukey's biweight of an affine or quadratic residual,
    /// `w = max(1 − u², 0)²` with
    /// `u = (ix (cu + (su + tu x) x) + iy (cv + sv x) + it) · inv_c`,
    /// its coefficients `[cu, su, tu, cv, sv, inv_c]` (`tu = 0` for the
    /// affine model), so that the SIMD kernel can evaluate it in the same
    /// operation order as [`RowWeight::weight`].
    fn tukey_coefficients(&self) -> Option<[f32; 6]> {
        None
    }
}

/// Per-row weight factories: [`SampleWeights::row`] is called once per row
/// with the row index and its focal `y`.
pub trait SampleWeights {
    /// The per-row weight function.
    type Row: RowWeight;
    /// The weight function of row `j` (focal ordinate `y`).
    fn row(&self, j: usize, y: f64) -> Self::Row;
}

/// Weight 1 for every sample (plain least squares).
#[derive(Debug, Clone, Copy, Default)]
pub struct UnitWeights;

impl RowWeight for UnitWeights {
    const UNIT: bool = true;
    #[inline(always)]
    fn weight(&self, _x: f32, _ix: f32, _iy: f32, _it: f32) -> f32 {
        1.0
    }
}

impl SampleWeights for UnitWeights {
    type Row = UnitWeights;
    fn row(&self, _j: usize, _y: f64) -> UnitWeights {
        UnitWeights
    }
}

const LANES: usize = 8;

/// Per-row sums, in the order xx·(1,x,x²), xy·(1,x,x²), yy·(1,x,x²),
/// xt·(1,x), yt·(1,x), count; then, for the quadratic model only,
/// xx·(x³,x⁴), xy·(x³,x⁴), yy·(x³,x⁴), xt·x², yt·x².
type RowSums = [f32; 22];

/// `LANES` floats operated on element-wise (the compiler maps this onto
/// SIMD registers).
#[derive(Clone, Copy)]
struct V([f32; LANES]);

#[allow(clippy::needless_range_loop)] // fixed-size lane loops, kept explicit for vectorisation
impl V {
    #[inline(always)]
    fn zero() -> V {
        V([0.0; LANES])
    }
    #[inline(always)]
    fn load(s: &[f32]) -> V {
        let mut v = [0.0; LANES];
        v.copy_from_slice(&s[..LANES]);
        V(v)
    }
    #[inline(always)]
    fn mul(self, o: V) -> V {
        let mut r = self.0;
        for l in 0..LANES {
            r[l] *= o.0[l];
        }
        V(r)
    }
    #[inline(always)]
    fn add(self, o: V) -> V {
        let mut r = self.0;
        for l in 0..LANES {
            r[l] += o.0[l];
        }
        V(r)
    }
    #[inline(always)]
    fn sum(self) -> f32 {
        self.0.iter().sum()
    }
}

/// Row kernel: sums over one row of samples, in `LANES` independent lanes
/// written as element-wise operations so that the compiler vectorises them.
#[inline(always)]
fn row_sums<W: RowWeight, const Q: bool>(
    ix: &[f32],
    iy: &[f32],
    it: &[f32],
    xs: &[f32],
    thr2: f32,
    rw: W,
) -> RowSums {
    let n = ix.len().min(iy.len()).min(it.len()).min(xs.len());
    let mut acc = [V::zero(); 22];
    let full = n / LANES * LANES;
    let mut k = 0;
    while k < full {
        let (gx, gy, gt, x) = (
            V::load(&ix[k..]),
            V::load(&iy[k..]),
            V::load(&it[k..]),
            V::load(&xs[k..]),
        );
        let mut m = [0f32; LANES];
        let mut one = [0f32; LANES];
        for l in 0..LANES {
            let w = rw.weight(x.0[l], gx.0[l], gy.0[l], gt.0[l]);
            m[l] = if gx.0[l] * gx.0[l] + gy.0[l] * gy.0[l] > thr2 {
                w
            } else {
                0.0
            };
            one[l] = if m[l] > 0.0 { 1.0 } else { 0.0 };
        }
        let m = V(m);
        let x2 = x.mul(x);
        let mgx = m.mul(gx);
        let mgy = m.mul(gy);
        let p = [
            mgx.mul(gx),
            mgx.mul(gy),
            mgy.mul(gy),
            mgx.mul(gt),
            mgy.mul(gt),
        ];
        for q in 0..3 {
            acc[3 * q] = acc[3 * q].add(p[q]);
            acc[3 * q + 1] = acc[3 * q + 1].add(p[q].mul(x));
            acc[3 * q + 2] = acc[3 * q + 2].add(p[q].mul(x2));
        }
        for q in 0..2 {
            acc[9 + 2 * q] = acc[9 + 2 * q].add(p[3 + q]);
            acc[10 + 2 * q] = acc[10 + 2 * q].add(p[3 + q].mul(x));
        }
        acc[13] = acc[13].add(V(one));
        if Q {
            let x3 = x2.mul(x);
            let x4 = x2.mul(x2);
            for q in 0..3 {
                acc[14 + 2 * q] = acc[14 + 2 * q].add(p[q].mul(x3));
                acc[15 + 2 * q] = acc[15 + 2 * q].add(p[q].mul(x4));
            }
            for q in 0..2 {
                acc[20 + q] = acc[20 + q].add(p[3 + q].mul(x2));
            }
        }
        k += LANES;
    }
    let mut out = [0f32; 22];
    for (o, a) in out.iter_mut().zip(acc.iter()) {
        *o = a.sum();
    }
    row_tail::<W, Q>(&mut out, ix, iy, it, xs, thr2, &rw, full, n);
    out
}

/// [`row_sums`] with AVX2 intrinsics: the same operations in the same order
/// (8 lanes, multiply then add, lanes summed in order), hence bit-identical
/// (checked by the SIMD parity tests, `src/simd_tests.rs`).
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn row_sums_avx2<W: RowWeight, const Q: bool>(
    ix: &[f32],
    iy: &[f32],
    it: &[f32],
    xs: &[f32],
    thr2: f32,
    rw: W,
) -> RowSums {
    use std::arch::x86_64::*;
    let n = ix.len().min(iy.len()).min(it.len()).min(xs.len());
    let full = n / LANES * LANES;
    let mut out = [0f32; 22];
    // SAFETY: every load reads lanes k..k+8 with k + 8 ≤ full ≤ n of each
    // slice; AVX2 is available (caller's contract).
    unsafe {
        let mut acc = [_mm256_setzero_ps(); 22];
        let thr = _mm256_set1_ps(thr2);
        let one = _mm256_set1_ps(1.0);
        let zero = _mm256_setzero_ps();
        let tukey = rw.tukey_coefficients();
        let mut k = 0;
        while k < full {
            let gx = _mm256_loadu_ps(ix.as_ptr().add(k));
            let gy = _mm256_loadu_ps(iy.as_ptr().add(k));
            let gt = _mm256_loadu_ps(it.as_ptr().add(k));
            let x = _mm256_loadu_ps(xs.as_ptr().add(k));
            let w = if W::UNIT {
                one
            } else if let Some([cu, su, tu, cv, sv, ic]) = tukey {
                let slope = _mm256_add_ps(_mm256_set1_ps(su), _mm256_mul_ps(_mm256_set1_ps(tu), x));
                let du = _mm256_add_ps(_mm256_set1_ps(cu), _mm256_mul_ps(slope, x));
                let dv = _mm256_add_ps(_mm256_set1_ps(cv), _mm256_mul_ps(_mm256_set1_ps(sv), x));
                let r = _mm256_add_ps(
                    _mm256_add_ps(_mm256_mul_ps(gx, du), _mm256_mul_ps(gy, dv)),
                    gt,
                );
                let u = _mm256_mul_ps(r, _mm256_set1_ps(ic));
                let t = _mm256_max_ps(_mm256_sub_ps(one, _mm256_mul_ps(u, u)), zero);
                _mm256_mul_ps(t, t)
            } else {
                let mut wl = [0f32; LANES];
                for (l, o) in wl.iter_mut().enumerate() {
                    *o = rw.weight(xs[k + l], ix[k + l], iy[k + l], it[k + l]);
                }
                _mm256_loadu_ps(wl.as_ptr())
            };
            let g2 = _mm256_add_ps(_mm256_mul_ps(gx, gx), _mm256_mul_ps(gy, gy));
            let m = _mm256_and_ps(_mm256_cmp_ps::<_CMP_GT_OQ>(g2, thr), w);
            let cnt = _mm256_and_ps(_mm256_cmp_ps::<_CMP_GT_OQ>(m, zero), one);
            let x2 = _mm256_mul_ps(x, x);
            let mgx = _mm256_mul_ps(m, gx);
            let mgy = _mm256_mul_ps(m, gy);
            let p = [
                _mm256_mul_ps(mgx, gx),
                _mm256_mul_ps(mgx, gy),
                _mm256_mul_ps(mgy, gy),
                _mm256_mul_ps(mgx, gt),
                _mm256_mul_ps(mgy, gt),
            ];
            for q in 0..3 {
                acc[3 * q] = _mm256_add_ps(acc[3 * q], p[q]);
                acc[3 * q + 1] = _mm256_add_ps(acc[3 * q + 1], _mm256_mul_ps(p[q], x));
                acc[3 * q + 2] = _mm256_add_ps(acc[3 * q + 2], _mm256_mul_ps(p[q], x2));
            }
            for q in 0..2 {
                acc[9 + 2 * q] = _mm256_add_ps(acc[9 + 2 * q], p[3 + q]);
                acc[10 + 2 * q] = _mm256_add_ps(acc[10 + 2 * q], _mm256_mul_ps(p[3 + q], x));
            }
            acc[13] = _mm256_add_ps(acc[13], cnt);
            if Q {
                let x3 = _mm256_mul_ps(x2, x);
                let x4 = _mm256_mul_ps(x2, x2);
                for q in 0..3 {
                    acc[14 + 2 * q] = _mm256_add_ps(acc[14 + 2 * q], _mm256_mul_ps(p[q], x3));
                    acc[15 + 2 * q] = _mm256_add_ps(acc[15 + 2 * q], _mm256_mul_ps(p[q], x4));
                }
                for q in 0..2 {
                    acc[20 + q] = _mm256_add_ps(acc[20 + q], _mm256_mul_ps(p[3 + q], x2));
                }
            }
            k += LANES;
        }
        for (o, a) in out.iter_mut().zip(acc.iter()) {
            let mut lanes = [0f32; LANES];
            _mm256_storeu_ps(lanes.as_mut_ptr(), *a);
            *o = lanes.iter().sum();
        }
    }
    row_tail::<W, Q>(&mut out, ix, iy, it, xs, thr2, &rw, full, n);
    out
}

/// The samples `full..n` that do not fill a lane group, added to `out`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn row_tail<W: RowWeight, const Q: bool>(
    out: &mut RowSums,
    ix: &[f32],
    iy: &[f32],
    it: &[f32],
    xs: &[f32],
    thr2: f32,
    rw: &W,
    full: usize,
    n: usize,
) {
    for k in full..n {
        let (gx, gy, gt, x) = (ix[k], iy[k], it[k], xs[k]);
        let w = rw.weight(x, gx, gy, gt);
        let m = if gx * gx + gy * gy > thr2 { w } else { 0.0 };
        let (mgx, mgy) = (m * gx, m * gy);
        let p = [mgx * gx, mgx * gy, mgy * gy, mgx * gt, mgy * gt];
        for q in 0..3 {
            out[3 * q] += p[q];
            out[3 * q + 1] += p[q] * x;
            out[3 * q + 2] += p[q] * (x * x);
        }
        for q in 0..2 {
            out[9 + 2 * q] += p[3 + q];
            out[10 + 2 * q] += p[3 + q] * x;
        }
        out[13] += if m > 0.0 { 1.0 } else { 0.0 };
        if Q {
            let x2 = x * x;
            let (x3, x4) = (x2 * x, x2 * x2);
            for q in 0..3 {
                out[14 + 2 * q] += p[q] * x3;
                out[15 + 2 * q] += p[q] * x4;
            }
            for q in 0..2 {
                out[20 + q] += p[3 + q] * x2;
            }
        }
    }
}

/// Fills `xs` with the focal `x` of every column of the derivative grid.
pub fn column_positions(d: &Derivatives, cam: &Intrinsics, xs: &mut Vec<f32>) {
    xs.clear();
    let off = d.offset();
    xs.extend((0..d.width).map(|i| ((i as f64 + off - cam.cx) / cam.fx) as f32));
}

/// Accumulates the moments over `roi`; `xs` must come from
/// [`column_positions`]. Samples whose gradient magnitude exceeds
/// `threshold` (gray levels per pixel) enter with the weight given by
/// `weights`.
pub fn accumulate<S: SampleWeights>(
    d: &Derivatives,
    cam: &Intrinsics,
    threshold: f64,
    roi: Roi,
    xs: &[f32],
    weights: &S,
) -> Moments {
    #[cfg(target_arch = "x86_64")]
    if crate::simd::avx2() {
        // SAFETY: `simd::avx2()` is true only if the CPU supports AVX2.
        return unsafe { accumulate_avx2(d, cam, threshold, roi, xs, weights) };
    }
    accumulate_impl::<S, false, false>(d, cam, threshold, roi, xs, weights)
}

/// [`accumulate`] for the quadratic planar model: also fills
/// [`Moments::high`] (spatial moments of degree 3 and 4, temporal ones of
/// degree 2), about 40% more work per sample.
pub fn accumulate_quadratic<S: SampleWeights>(
    d: &Derivatives,
    cam: &Intrinsics,
    threshold: f64,
    roi: Roi,
    xs: &[f32],
    weights: &S,
) -> Moments {
    #[cfg(target_arch = "x86_64")]
    if crate::simd::avx2() {
        // SAFETY: `simd::avx2()` is true only if the CPU supports AVX2.
        return unsafe { accumulate_quadratic_avx2(d, cam, threshold, roi, xs, weights) };
    }
    accumulate_impl::<S, false, true>(d, cam, threshold, roi, xs, weights)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn accumulate_quadratic_avx2<S: SampleWeights>(
    d: &Derivatives,
    cam: &Intrinsics,
    threshold: f64,
    roi: Roi,
    xs: &[f32],
    weights: &S,
) -> Moments {
    accumulate_impl::<S, true, true>(d, cam, threshold, roi, xs, weights)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn accumulate_avx2<S: SampleWeights>(
    d: &Derivatives,
    cam: &Intrinsics,
    threshold: f64,
    roi: Roi,
    xs: &[f32],
    weights: &S,
) -> Moments {
    accumulate_impl::<S, true, false>(d, cam, threshold, roi, xs, weights)
}

#[inline(always)]
fn accumulate_impl<S: SampleWeights, const AVX2: bool, const Q: bool>(
    d: &Derivatives,
    cam: &Intrinsics,
    threshold: f64,
    roi: Roi,
    xs: &[f32],
    weights: &S,
) -> Moments {
    let mut mo = Moments::default();
    let thr2 = (threshold * threshold) as f32;
    let (i0, i1) = (roi.i0.min(d.width), roi.i1.min(d.width));
    let (j0, j1) = (roi.j0.min(d.height), roi.j1.min(d.height));
    if i0 >= i1 || j0 >= j1 || xs.len() < d.width {
        return mo;
    }
    let off = d.offset();
    let mut count = 0f64;
    for j in j0..j1 {
        let y = (j as f64 + off - cam.cy) / cam.fy;
        let base = j * d.width;
        let r = base + i0..base + i1;
        let (rx, ry, rt, rxs) = (&d.ix[r.clone()], &d.iy[r.clone()], &d.it[r], &xs[i0..i1]);
        let rw = weights.row(j, y);
        #[cfg(target_arch = "x86_64")]
        // SAFETY: AVX2 is only true when called from `accumulate_avx2`.
        let s = if AVX2 {
            unsafe { row_sums_avx2::<_, Q>(rx, ry, rt, rxs, thr2, rw) }
        } else {
            row_sums::<_, Q>(rx, ry, rt, rxs, thr2, rw)
        };
        #[cfg(not(target_arch = "x86_64"))]
        let s = row_sums::<_, Q>(rx, ry, rt, rxs, thr2, rw);
        let s: [f64; 22] = s.map(|v| v as f64);
        for p in 0..3 {
            let (s0, s1, s2) = (s[3 * p], s[3 * p + 1], s[3 * p + 2]);
            let m = &mut mo.spatial[p];
            m[0] += s0;
            m[1] += s1;
            m[2] += y * s0;
            m[3] += s2;
            m[4] += y * s1;
            m[5] += y * y * s0;
        }
        for q in 0..2 {
            let (s0, s1) = (s[9 + 2 * q], s[10 + 2 * q]);
            let t = &mut mo.temporal[q];
            t[0] += s0;
            t[1] += s1;
            t[2] += y * s0;
        }
        count += s[13];
        if Q {
            let (y2, y3) = (y * y, y * y * y);
            for p in 0..3 {
                let (s0, s1, s2) = (s[3 * p], s[3 * p + 1], s[3 * p + 2]);
                let (s3, s4) = (s[14 + 2 * p], s[15 + 2 * p]);
                let m = &mut mo.high.spatial[p];
                // x³, x²y, xy², y³, x⁴, x³y, x²y², xy³, y⁴
                m[0] += s3;
                m[1] += y * s2;
                m[2] += y2 * s1;
                m[3] += y3 * s0;
                m[4] += s4;
                m[5] += y * s3;
                m[6] += y2 * s2;
                m[7] += y3 * s1;
                m[8] += y2 * y2 * s0;
            }
            for q in 0..2 {
                let (s0, s1, s2) = (s[9 + 2 * q], s[10 + 2 * q], s[20 + q]);
                let t = &mut mo.high.temporal[q];
                // x², xy, y²
                t[0] += s2;
                t[1] += y * s1;
                t[2] += y2 * s0;
            }
        }
    }
    mo.count = count.round() as usize;
    mo.high.present = Q;
    mo
}

/// Index of the monomial `m_a m_b` for `m = (1, x, y)` in `(1, x, y, x², xy, y²)`.
const MONO: [[usize; 3]; 3] = [[0, 1, 2], [1, 3, 4], [2, 4, 5]];

impl Moments {
    /// The normal matrix `N = Σ w φφᵀ` and right-hand side `−Σ w φ It` in
    /// focal units.
    pub fn normal_equations(&self, cam: &Intrinsics) -> (Matrix6<f64>, Vector6<f64>) {
        let (fx, fy) = (cam.fx, cam.fy);
        let scale = [fx * fx, fx * fy, fy * fy];
        let mut n = Matrix6::zeros();
        for a in 0..3 {
            for b in 0..3 {
                let k = MONO[a][b];
                n[(a, b)] = scale[0] * self.spatial[0][k];
                n[(a, 3 + b)] = scale[1] * self.spatial[1][k];
                n[(3 + a, b)] = scale[1] * self.spatial[1][k];
                n[(3 + a, 3 + b)] = scale[2] * self.spatial[2][k];
            }
        }
        let mut rhs = Vector6::zeros();
        for a in 0..3 {
            rhs[a] = -fx * self.temporal[0][a];
            rhs[3 + a] = -fy * self.temporal[1][a];
        }
        (n, rhs)
    }

    /// Solves the normal equations (see the module documentation).
    pub fn solve(&self, cam: &Intrinsics, limits: SolveLimits) -> Result<AffineFit, Degeneracy> {
        let pixels_used = self.count;
        if pixels_used < limits.min_pixels.max(6) {
            return Err(Degeneracy::NoTexture { pixels_used });
        }
        let (n, rhs) = self.normal_equations(cam);
        let (params, condition) = solve_equilibrated(&n, &rhs, parameter_units(cam))?;
        if condition.is_nan() || condition > limits.max_condition {
            return Err(Degeneracy::IllConditioned { condition });
        }
        let params = AffineParams(params);
        if !params.is_finite() {
            return Err(Degeneracy::NonFinite {
                what: "affine parameters",
            });
        }
        Ok(AffineFit {
            params,
            pixels_used,
            condition,
            quadratic: None,
            normal: padded_normal(&n),
            scale: None,
        })
    }
}

/// The body of [`solve_equilibrated`] for a fixed size (6 for the affine
/// model, 8 for the quadratic one): one source for both solvers without the
/// trait bounds a `const N` generic would need for `SymmetricEigen`.
macro_rules! solve_equilibrated_impl {
    ($n:expr, $rhs:expr, $units:expr, $dim:literal) => {{
        type M = nalgebra::SMatrix<f64, $dim, $dim>;
        type V = nalgebra::SVector<f64, $dim>;
        let (n, rhs, units): (&M, &V, [f64; $dim]) = ($n, $rhs, $units);
        if !n.iter().chain(rhs.iter()).all(|v| v.is_finite()) {
            return Err(Degeneracy::NonFinite {
                what: "normal equations",
            });
        }
        let mut dscale = V::zeros();
        for k in 0..$dim {
            let v = n[(k, k)];
            if v.is_nan() || v <= 0.0 {
                return Err(Degeneracy::IllConditioned {
                    condition: f64::INFINITY,
                });
            }
            dscale[k] = 1.0 / v.sqrt();
        }
        let s = M::from_fn(|a, b| n[(a, b)] * units[a] * units[b]);
        let eig = nalgebra::SymmetricEigen::new(s);
        let lmax = eig.eigenvalues.max();
        let lmin = eig.eigenvalues.min();
        let condition = if lmin > 0.0 && lmax.is_finite() {
            lmax / lmin
        } else {
            f64::INFINITY
        };
        if !condition.is_finite() {
            return Err(Degeneracy::IllConditioned { condition });
        }
        let c = M::from_fn(|a, b| n[(a, b)] * dscale[a] * dscale[b]);
        let z = match c.cholesky() {
            Some(ch) => ch.solve(&rhs.component_mul(&dscale)),
            None => {
                return Err(Degeneracy::IllConditioned {
                    condition: f64::INFINITY,
                })
            }
        };
        let a = z.component_mul(&dscale);
        Ok((std::array::from_fn(|i| a[i]), condition))
    }};
}
pub(crate) use solve_equilibrated_impl;

/// Solves `N a = rhs` for symmetric positive semi-definite `N` after Jacobi
/// equilibration. The returned condition number is the 2-norm condition of
/// `S N S` with `S = diag(units)`: with `units = (1, 1/r_x, 1/r_y, 1, 1/r_x,
/// 1/r_y)` (`r` the half image size in focal units) this is the conditioning of the problem
/// with image coordinates normalised to `[−1, 1]`, which is large when one
/// gradient direction is missing (vertical stripes) or the samples cover a
/// line. `+∞` when singular.
pub fn solve_equilibrated(
    n: &Matrix6<f64>,
    rhs: &Vector6<f64>,
    units: [f64; 6],
) -> Result<([f64; 6], f64), Degeneracy> {
    solve_equilibrated_impl!(n, rhs, units, 6)
}

/// The column units of [`solve_equilibrated`] for a camera: the inverse half
/// image width and height in focal units on the `x` and `y` columns.
pub fn parameter_units(cam: &Intrinsics) -> [f64; 6] {
    let (w, h) = cam.focal_size();
    let (rx, ry) = (0.5 * w, 0.5 * h);
    [1.0, 1.0 / rx, 1.0 / ry, 1.0, 1.0 / rx, 1.0 / ry]
}

/// `N⁻¹` of a symmetric positive definite normal matrix, through Jacobi
/// equilibration (as [`solve_equilibrated`]); zeros when it is not
/// positive definite (the solvers refuse such a matrix before).
pub fn normal_inverse<const D: usize>(
    n: &nalgebra::SMatrix<f64, D, D>,
) -> nalgebra::SMatrix<f64, D, D> {
    let d =
        nalgebra::SVector::<f64, D>::from_fn(|k, _| 1.0 / n[(k, k)].max(f64::MIN_POSITIVE).sqrt());
    let c = nalgebra::SMatrix::<f64, D, D>::from_fn(|a, b| n[(a, b)] * d[a] * d[b]);
    match c.cholesky() {
        Some(ch) => {
            let ci = ch.inverse();
            nalgebra::SMatrix::<f64, D, D>::from_fn(|a, b| ci[(a, b)] * d[a] * d[b])
        }
        None => nalgebra::SMatrix::<f64, D, D>::zeros(),
    }
}

/// The RMS residual `sqrt(Σ r² / (n − p))` of a fit over the samples of
/// `d` above `threshold`, `r = Ix u + Iy v + It` with `(u, v)` the fitted
/// flow (affine, or quadratic with `q`) in pixels per frame: the residual
/// scale of plain least squares, gray levels per frame. `xs` from
/// [`column_positions`].
pub fn residual_scale(
    d: &Derivatives,
    cam: &Intrinsics,
    threshold: f64,
    xs: &[f32],
    fit: &AffineFit,
) -> Option<f64> {
    let thr2 = (threshold * threshold) as f32;
    let a = &fit.params.0;
    let q = fit.quadratic.unwrap_or([0.0; 2]);
    let off = d.offset();
    let (mut sum, mut n) = (0f64, 0usize);
    for j in 0..d.height {
        let y = (j as f64 + off - cam.cy) / cam.fy;
        let base = j * d.width;
        for (i, &x) in xs.iter().enumerate().take(d.width) {
            let s = base + i;
            let (gx, gy) = (d.ix[s], d.iy[s]);
            if gx * gx + gy * gy > thr2 {
                let x = x as f64;
                let r = q[0] * x + q[1] * y;
                let u = a[0] + a[1] * x + a[2] * y + x * r;
                let v = a[3] + a[4] * x + a[5] * y + y * r;
                let res = gx as f64 * cam.fx * u + gy as f64 * cam.fy * v + d.it[s] as f64;
                sum += res * res;
                n += 1;
            }
        }
    }
    let p = if fit.quadratic.is_some() { 8 } else { 6 };
    (n > p)
        .then(|| (sum / (n - p) as f64).sqrt())
        .filter(|s| s.is_finite())
}

/// Plain least squares of §5.3 over the whole derivative grid: every sample
/// with `|∇I| > threshold` (gray levels per pixel) has weight 1. `xs` is a
/// reused buffer. Returns a displacement per frame.
pub fn affine_ls(
    d: &Derivatives,
    cam: &Intrinsics,
    threshold: f64,
    limits: SolveLimits,
    xs: &mut Vec<f32>,
) -> Result<AffineFit, Degeneracy> {
    column_positions(d, cam, xs);
    let mo = accumulate(d, cam, threshold, Roi::full(d), xs, &UnitWeights);
    mo.solve(cam, limits)
}

/// Plain least squares of §5.3 (affine, or quadratic with
/// [`super::MotionModel::Quadratic`]) as a registered [`super::PairMethod`].
#[derive(Debug, Clone, Copy)]
pub struct PlainLeastSquares;

impl super::PairMethod for PlainLeastSquares {
    const NAME: &'static str = "affine";
    const DELIVERS: crate::observation::ObservationKind =
        crate::observation::ObservationKind::AffineWithRotation;

    fn fit(ctx: &mut super::PairContext<'_>) -> Result<super::Fitted, Degeneracy> {
        let (d, k, cfg) = (ctx.deriv, ctx.cam, ctx.cfg);
        let (thr, lim) = (cfg.gradient_threshold, cfg.limits());
        let mut fit = if cfg.model == super::MotionModel::Quadratic {
            super::quadratic::quadratic_ls(d, k, thr, lim, ctx.xs)?
        } else {
            affine_ls(d, k, thr, lim, ctx.xs)?
        };
        if cfg.filter.enabled {
            // Only the filter reads the covariance: the pass is skipped otherwise.
            fit.scale = residual_scale(d, k, thr, ctx.xs, &fit);
        }
        Ok(super::Fitted::Affine(fit))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const LIM: SolveLimits = SolveLimits {
        min_pixels: 6,
        max_condition: 1e6,
    };

    /// Derivatives that satisfy the constraint exactly for `a`, with
    /// gradients of varied direction.
    fn exact(cam: &Intrinsics, a: [f64; 6]) -> Derivatives {
        let mut d = Derivatives {
            width: 40,
            height: 30,
            cell: 2,
            ..Default::default()
        };
        let p = AffineParams(a);
        for j in 0..d.height {
            for i in 0..d.width {
                let ang = (i * 7 + j * 13) as f64 * 0.37;
                let (gx, gy) = (10.0 * ang.cos(), 10.0 * ang.sin());
                let q = cam.to_focal(d.position(i, j));
                let (u, v) = p.flow_at(q);
                d.ix.push(gx as f32);
                d.iy.push(gy as f32);
                d.it.push((-(gx * cam.fx * u + gy * cam.fy * v)) as f32);
            }
        }
        d
    }

    #[test]
    fn an_empty_region_of_interest_accumulates_nothing() {
        let cam = Intrinsics::new(41, 31, 60.0, 55.0, 20.0, 16.0).unwrap();
        let d = exact(&cam, [0.01, 0.003, -0.002, -0.008, 0.001, 0.004]);
        let mut xs = Vec::new();
        column_positions(&d, &cam, &mut xs);
        // Empty (or inverted) in one direction only, and in both.
        for (i0, i1, j0, j1) in [
            (30, 10, 0, 30),
            (0, 40, 20, 5),
            (7, 7, 3, 3),
            (50, 60, 0, 30),
        ] {
            let roi = Roi { i0, i1, j0, j1 };
            let mo = accumulate(&d, &cam, 1.0, roi, &xs, &UnitWeights);
            assert_eq!(mo, Moments::default(), "{roi:?}");
        }
        let full = accumulate(&d, &cam, 1.0, Roi::full(&d), &xs, &UnitWeights);
        assert_ne!(full, Moments::default());
    }

    #[test]
    fn exact_constraints_are_recovered() {
        let cam = Intrinsics::new(41, 31, 60.0, 55.0, 20.0, 16.0).unwrap();
        let a = [0.01, 0.003, -0.002, -0.008, 0.001, 0.004];
        let d = exact(&cam, a);
        let fit = affine_ls(&d, &cam, 1.0, LIM, &mut Vec::new()).unwrap();
        assert_eq!(fit.pixels_used, 40 * 30);
        for (k, (got, want)) in fit.params.0.iter().zip(a).enumerate() {
            assert!((got - want).abs() < 1e-6, "a{} = {got}", k + 1);
        }
        assert!(
            fit.condition >= 1.0 && fit.condition < 1e3,
            "condition {}",
            fit.condition
        );
    }

    #[test]
    fn the_residual_scale_and_covariance_follow_the_noise() {
        let cam = Intrinsics::new(41, 31, 60.0, 55.0, 20.0, 16.0).unwrap();
        let a = [0.01, 0.003, -0.002, -0.008, 0.001, 0.004];
        let mut d = exact(&cam, a);
        let mut xs = Vec::new();
        let fit = affine_ls(&d, &cam, 1.0, LIM, &mut xs).unwrap();
        assert!(residual_scale(&d, &cam, 1.0, &xs, &fit).unwrap() < 1e-3);
        // Temporal noise of standard deviation 0.5 gray level (a fixed
        // pseudo-random sequence of ±0.5): σ̂ ≈ 0.5.
        let mut k = 12345u64;
        for v in d.it.iter_mut() {
            k = k.wrapping_mul(6364136223846793005).wrapping_add(1);
            *v += if (k >> 33) & 1 == 0 { 0.5 } else { -0.5 };
        }
        let mut fit = affine_ls(&d, &cam, 1.0, LIM, &mut xs).unwrap();
        assert_eq!(fit.covariance(), None);
        let s = residual_scale(&d, &cam, 1.0, &xs, &fit).unwrap();
        assert!((s - 0.5).abs() < 0.02, "σ̂ = {s}");
        fit.scale = Some(s);
        let c = fit.covariance().unwrap();
        // N⁻¹ N = I, and every variance positive.
        let (n, _) =
            accumulate(&d, &cam, 1.0, Roi::full(&d), &xs, &UnitWeights).normal_equations(&cam);
        let id = fit.normal_inverse() * n;
        assert!((id - Matrix6::identity()).abs().max() < 1e-6);
        assert!((0..6).all(|i| c[(i, i)] > 0.0));
        // The error of a1 is within a few standard deviations.
        let e = (fit.params.a1() - a[0]).abs();
        assert!(e < 5.0 * c[(0, 0)].sqrt(), "{e} vs σ {}", c[(0, 0)].sqrt());
    }

    #[test]
    fn fewer_than_six_pixels_is_no_texture() {
        let cam = Intrinsics::new(41, 31, 60.0, 55.0, 20.0, 16.0).unwrap();
        let mut d = exact(&cam, [0.01, 0.0, 0.0, 0.0, 0.0, 0.0]);
        // Keep only five textured samples.
        for k in 5..d.len() {
            d.ix[k] = 0.0;
            d.iy[k] = 0.0;
        }
        let r = affine_ls(&d, &cam, 1.0, LIM, &mut Vec::new());
        assert_eq!(r, Err(Degeneracy::NoTexture { pixels_used: 5 }));
    }

    #[test]
    fn one_gradient_direction_is_ill_conditioned() {
        // Only horizontal gradients: v is unobservable.
        let cam = Intrinsics::new(41, 31, 60.0, 55.0, 20.0, 16.0).unwrap();
        let mut d = exact(&cam, [0.01, 0.0, 0.0, 0.0, 0.0, 0.0]);
        d.iy.iter_mut().for_each(|v| *v = 0.0);
        d.ix.iter_mut().for_each(|v| *v = 10.0);
        match affine_ls(&d, &cam, 1.0, LIM, &mut Vec::new()) {
            Err(Degeneracy::IllConditioned { condition }) => assert!(!condition.is_nan()),
            other => panic!("expected IllConditioned, got {other:?}"),
        }
        // Nearly one direction: finite but huge condition, still refused.
        for (k, v) in d.iy.iter_mut().enumerate() {
            *v = if k % 2 == 0 { 1e-4 } else { -1e-4 };
        }
        match affine_ls(&d, &cam, 1.0, LIM, &mut Vec::new()) {
            Err(Degeneracy::IllConditioned { condition }) => assert!(condition > 1e6),
            other => panic!("expected IllConditioned, got {other:?}"),
        }
    }
}
