//! Spatio-temporal derivatives `Ix, Iy, It` from two frames (§6.2, after
//! Horn, *Robot Vision*, §12.6).
//!
//! # Stencil
//!
//! For a cell of `n × n × 2` samples (`n` = [`crate::motion::EstimatorConfig::cell`];
//! the report's cell is 4 × 4 × 2, Horn's cube is 2 × 2 × 2), the derivative
//! sample `(i, j)` uses pixels `i..i+n` × `j..j+n` of both frames `E⁰, E¹`:
//!
//! ```text
//! Ix(i,j) = Σ_{t=0,1} Σ_{r<n}  [Eᵗ(i+n−1, j+r) − Eᵗ(i, j+r)] / (2 n (n−1))
//! Iy(i,j) = Σ_{t=0,1} Σ_{c<n}  [Eᵗ(i+c, j+n−1) − Eᵗ(i+c, j)] / (2 n (n−1))
//! It(i,j) = Σ_{c<n} Σ_{r<n}    [E¹(i+c, j+r) − E⁰(i+c, j+r)] / n²
//! ```
//!
//! i.e. each derivative is the mean of all the first differences inside the
//! cell along its axis (for `n = 2` this is exactly Horn's estimate). All three
//! therefore sit at the same point: the centre of the cell, continuous pixel
//! position `(i + n/2, j + n/2)` (a pixel *corner* for even `n`), half-way
//! between the two frames in time. The grid is dense (stride 1) and has
//! `(W − n + 1) × (H − n + 1)` samples.
//!
//! # Units
//!
//! Stored values are in gray levels per pixel (`Ix`, `Iy`) and gray levels per
//! frame (`It`). Focal-length units follow from the chain rule with the
//! intrinsics: `∂I/∂x = fx · Ix`, `∂I/∂y = fy · Iy` (see
//! [`Derivatives::gradient_focal`]); the estimators do this conversion.

use crate::camera::{Intrinsics, PixelPoint};
use crate::image::GrayImage;

/// Derivatives of the last frame pair on the dense cell grid described in the
/// module documentation.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Derivatives {
    /// Number of samples per row, `W − n + 1`.
    pub width: usize,
    /// Number of rows, `H − n + 1`.
    pub height: usize,
    /// Cell size `n` (pixels per side).
    pub cell: usize,
    /// `∂I/∂u`, gray levels per pixel, row-major.
    pub ix: Vec<f32>,
    /// `∂I/∂v`, gray levels per pixel, row-major.
    pub iy: Vec<f32>,
    /// `∂I/∂t`, gray levels per frame, row-major.
    pub it: Vec<f32>,
}

impl Derivatives {
    /// Offset of the sample position from the sample index: `n/2` pixels.
    pub fn offset(&self) -> f64 {
        self.cell as f64 / 2.0
    }

    /// Continuous pixel position of sample `(i, j)`: `(i + n/2, j + n/2)`.
    pub fn position(&self, i: usize, j: usize) -> PixelPoint {
        PixelPoint {
            u: i as f64 + self.offset(),
            v: j as f64 + self.offset(),
        }
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.width * self.height
    }

    /// Whether the grid is empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Spatial gradient of sample `k` in gray levels per focal-length unit,
    /// `(fx · Ix, fy · Iy)`.
    pub fn gradient_focal(&self, k: usize, cam: &Intrinsics) -> (f64, f64) {
        (cam.fx * self.ix[k] as f64, cam.fy * self.iy[k] as f64)
    }
}

/// Reusable row buffers for [`compute_derivatives`].
#[derive(Debug, Clone, Default)]
pub struct DerivativeScratch {
    vsum: Vec<f32>,
    vdiff: Vec<f32>,
    hdiff: Vec<f32>,
}

/// Computes the derivatives of the pair `(f0, f1)` with an `n × n × 2` cell
/// (`cell = n ≥ 2`) into `out`, reusing its buffers and `scratch`.
///
/// Returns `false` (leaving `out` empty) when the frames differ in size or
/// are smaller than the cell; callers turn that into
/// [`crate::observation::Degeneracy::BadInput`].
pub fn compute_derivatives(
    f0: &GrayImage,
    f1: &GrayImage,
    cell: usize,
    scratch: &mut DerivativeScratch,
    out: &mut Derivatives,
) -> bool {
    let (w, h) = (f0.width, f0.height);
    out.cell = cell;
    if cell < 2
        || f1.width != w
        || f1.height != h
        || w < cell
        || h < cell
        || f0.data.len() != w * h
        || f1.data.len() != w * h
    {
        out.ix.clear();
        out.iy.clear();
        out.it.clear();
        out.width = 0;
        out.height = 0;
        return false;
    }
    #[cfg(target_arch = "x86_64")]
    if crate::simd::avx2() {
        // SAFETY: `simd::avx2()` is true only if the CPU supports AVX2.
        unsafe { derivatives_avx2(f0, f1, cell, scratch, out) };
        return true;
    }
    derivatives_impl(f0, f1, cell, scratch, out);
    true
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn derivatives_avx2(
    f0: &GrayImage,
    f1: &GrayImage,
    n: usize,
    scratch: &mut DerivativeScratch,
    out: &mut Derivatives,
) {
    derivatives_impl(f0, f1, n, scratch, out)
}

/// Horizontal box sum of `n` taps: `o[i] = Σ_{c<n} v[i + c]`.
#[inline(always)]
fn box_row(v: &[f32], n: usize, o: &mut [f32]) {
    let dw = o.len();
    if n == 4 {
        let it4 = o
            .iter_mut()
            .zip(&v[..dw])
            .zip(&v[1..1 + dw])
            .zip(&v[2..2 + dw])
            .zip(&v[3..3 + dw]);
        for ((((o, a), b), c), e) in it4 {
            *o = (a + b) + (c + e);
        }
    } else {
        o.copy_from_slice(&v[..dw]);
        for c in 1..n {
            for (o, x) in o.iter_mut().zip(&v[c..c + dw]) {
                *o += x;
            }
        }
    }
}

/// The stencil of the module documentation, one output row at a time from
/// three row buffers (so everything stays in cache): the vertical sums of
/// `E⁰ + E¹` and `E¹ − E⁰` over the cell's rows, and the difference of
/// `E⁰ + E¹` between its last and first rows.
#[inline(always)]
fn derivatives_impl(
    f0: &GrayImage,
    f1: &GrayImage,
    n: usize,
    scratch: &mut DerivativeScratch,
    out: &mut Derivatives,
) {
    let (w, h) = (f0.width, f0.height);
    let (dw, dh) = (w - n + 1, h - n + 1);
    let gs = 1.0 / (2.0 * n as f32 * (n as f32 - 1.0));
    let ts = 1.0 / (n * n) as f32;
    out.width = dw;
    out.height = dh;
    // Every sample of the outputs and of the row buffers is written below:
    // resizing without clearing saves a pass over each.
    out.ix.resize(dw * dh, 0.0);
    out.iy.resize(dw * dh, 0.0);
    out.it.resize(dw * dh, 0.0);
    let (vs, vd, hd) = (&mut scratch.vsum, &mut scratch.vdiff, &mut scratch.hdiff);
    vs.resize(w, 0.0);
    vd.resize(w, 0.0);
    hd.resize(w, 0.0);
    #[inline(always)]
    fn row_of(img: &GrayImage, w: usize, r: usize) -> &[f32] {
        &img.data[r * w..(r + 1) * w]
    }
    for j in 0..dh {
        let row = |img, r: usize| row_of(img, w, j + r);
        {
            let (a, b) = (row(f0, 0), row(f1, 0));
            for (((s, d), x), y) in vs.iter_mut().zip(vd.iter_mut()).zip(a).zip(b) {
                *s = x + y;
                *d = y - x;
            }
        }
        for r in 1..n {
            let (a, b) = (row(f0, r), row(f1, r));
            for (((s, d), x), y) in vs.iter_mut().zip(vd.iter_mut()).zip(a).zip(b) {
                *s += x + y;
                *d += y - x;
            }
        }
        {
            let (a0, b0, a1, b1) = (row(f0, 0), row(f1, 0), row(f0, n - 1), row(f1, n - 1));
            for ((((o, p), q), r), s) in hd.iter_mut().zip(a0).zip(b0).zip(a1).zip(b1) {
                *o = (r + s) - (p + q);
            }
        }
        let o = j * dw..(j + 1) * dw;
        let oix = &mut out.ix[o.clone()];
        for ((o, a), b) in oix.iter_mut().zip(&vs[..dw]).zip(&vs[n - 1..n - 1 + dw]) {
            *o = (b - a) * gs;
        }
        let oit = &mut out.it[o.clone()];
        box_row(vd, n, oit);
        oit.iter_mut().for_each(|v| *v *= ts);
        let oiy = &mut out.iy[o];
        box_row(hd, n, oiy);
        oiy.iter_mut().for_each(|v| *v *= gs);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ramp(w: usize, h: usize, f: impl Fn(f64, f64) -> f64) -> GrayImage {
        let mut img = GrayImage::new(w, h);
        for j in 0..h {
            for i in 0..w {
                img.set(i, j, f(i as f64 + 0.5, j as f64 + 0.5) as f32);
            }
        }
        img
    }

    #[test]
    fn linear_ramps_give_exact_derivatives_for_each_cell() {
        // I(u, v, t) = 3u − 2v + 5t: every cell must return (3, −2, 5).
        let f0 = ramp(12, 9, |u, v| 3.0 * u - 2.0 * v + 50.0);
        let f1 = ramp(12, 9, |u, v| 3.0 * u - 2.0 * v + 55.0);
        let mut d = Derivatives::default();
        let mut s = DerivativeScratch::default();
        for n in [2, 3, 4] {
            assert!(compute_derivatives(&f0, &f1, n, &mut s, &mut d));
            assert_eq!((d.width, d.height), (12 - n + 1, 9 - n + 1));
            for k in 0..d.len() {
                assert!((d.ix[k] - 3.0).abs() < 1e-4);
                assert!((d.iy[k] + 2.0).abs() < 1e-4);
                assert!((d.it[k] - 5.0).abs() < 1e-4);
            }
        }
    }

    #[test]
    fn derivatives_sit_at_the_cell_centre() {
        // A quadratic in u: Ix of the cell equals the exact derivative at
        // u = i + n/2 (mean of the differences of a quadratic is exact at the
        // midpoint), which pins the documented position.
        let f = |u: f64, _v: f64| 0.05 * u * u;
        let f0 = ramp(16, 6, f);
        let mut d = Derivatives::default();
        let mut s = DerivativeScratch::default();
        assert!(compute_derivatives(&f0, &f0, 4, &mut s, &mut d));
        for i in 0..d.width {
            let u = d.position(i, 0).u;
            assert!((d.ix[i] as f64 - 0.1 * u).abs() < 1e-4, "i={i}");
        }
    }

    #[test]
    fn bad_sizes_are_refused() {
        let mut d = Derivatives::default();
        let mut s = DerivativeScratch::default();
        assert!(!compute_derivatives(
            &GrayImage::new(8, 8),
            &GrayImage::new(8, 7),
            4,
            &mut s,
            &mut d
        ));
        assert!(!compute_derivatives(
            &GrayImage::new(3, 8),
            &GrayImage::new(3, 8),
            4,
            &mut s,
            &mut d
        ));
        assert!(d.is_empty());
    }
}
