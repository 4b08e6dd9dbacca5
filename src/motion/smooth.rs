//! Pre-smoothing of §6.2: the report's separable 5-tap Gaussian (σ = 0.75).
//!
//! The kernel `[0.0223211, 0.229742, 0.495015, 0.229742, 0.0223211]` is applied
//! along rows then along columns. As printed it sums to 0.9991412, so we
//! divide it by that sum ([`KERNEL`]); this changes no motion estimate (they
//! are invariant to a global gain) but keeps gray levels, and therefore the
//! gradient threshold, in the input's units. Borders replicate the nearest pixel, so the
//! output has the input's size and a uniform image stays uniform. All passes
//! write into caller-owned buffers (no allocation once they have grown).

use crate::image::GrayImage;

/// The report's 5-tap Gaussian as printed in §6.2 (σ = 0.75; sums to 0.9991412).
pub const REPORT_KERNEL: [f32; 5] = [0.0223211, 0.229742, 0.495015, 0.229742, 0.0223211];

const REPORT_SUM: f32 = 0.999_141_2;

/// [`REPORT_KERNEL`] normalised to unit sum: the kernel actually applied.
pub const KERNEL: [f32; 5] = [
    REPORT_KERNEL[0] / REPORT_SUM,
    REPORT_KERNEL[1] / REPORT_SUM,
    REPORT_KERNEL[2] / REPORT_SUM,
    REPORT_KERNEL[3] / REPORT_SUM,
    REPORT_KERNEL[4] / REPORT_SUM,
];

/// Smooths `src` into `out` with the report's 5-tap kernel (`KERNEL`) along both axes, using `tmp` as
/// the intermediate (horizontal-pass) buffer. Both buffers are resized as
/// needed and reused. Images of any size ≥ 1×1 are accepted.
pub fn smooth_into(src: &GrayImage, tmp: &mut Vec<f32>, out: &mut GrayImage) {
    let (w, h) = (src.width, src.height);
    if w == 0 || h == 0 || src.data.len() != w * h {
        out.reset(w, h);
        tmp.clear();
        tmp.resize(w * h, 0.0);
        return;
    }
    // Both passes write every sample: no need to clear the buffers first.
    out.resize_for_overwrite(w, h);
    tmp.resize(w * h, 0.0);
    #[cfg(target_arch = "x86_64")]
    if crate::simd::avx2() {
        // SAFETY: `simd::avx2()` is true only if the CPU supports AVX2.
        unsafe { smooth_avx2(src, tmp, out) };
        return;
    }
    smooth_impl(src, tmp, out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn smooth_avx2(src: &GrayImage, tmp: &mut [f32], out: &mut GrayImage) {
    smooth_impl(src, tmp, out)
}

#[inline(always)]
fn smooth_impl(src: &GrayImage, tmp: &mut [f32], out: &mut GrayImage) {
    let (w, h) = (src.width, src.height);
    let [k2, k1, k0, _, _] = KERNEL;
    // Horizontal pass: interior by shifted slices, the two pixels at each end
    // with replicated borders.
    for (r, o) in src.data.chunks_exact(w).zip(tmp.chunks_exact_mut(w)) {
        if w > 4 {
            let m = w - 4;
            let taps = o[2..w - 2]
                .iter_mut()
                .zip(&r[..m])
                .zip(&r[1..1 + m])
                .zip(&r[2..2 + m])
                .zip(&r[3..3 + m])
                .zip(&r[4..4 + m]);
            for (((((o, a), b), c), d), e) in taps {
                *o = k0 * c + k1 * (b + d) + k2 * (a + e);
            }
        }
        let at = |i: isize| r[i.clamp(0, w as isize - 1) as usize];
        let ends = [0, 1, w.saturating_sub(2), w - 1];
        for &i in ends.iter().filter(|&&i| i < w && (i < 2 || i + 2 >= w)) {
            let ii = i as isize;
            o[i] = k0 * at(ii) + k1 * (at(ii - 1) + at(ii + 1)) + k2 * (at(ii - 2) + at(ii + 2));
        }
    }
    // Vertical pass, row-wise so that the inner loop runs over contiguous data.
    let row = |j: isize| {
        let jj = j.clamp(0, h as isize - 1) as usize;
        &tmp[jj * w..(jj + 1) * w]
    };
    for (j, o) in out.data.chunks_exact_mut(w).enumerate() {
        let jj = j as isize;
        let (rm2, rm1, r0, rp1, rp2) =
            (row(jj - 2), row(jj - 1), row(jj), row(jj + 1), row(jj + 2));
        let taps = o.iter_mut().zip(rm2).zip(rm1).zip(r0).zip(rp1).zip(rp2);
        for (((((o, a), b), c), d), e) in taps {
            *o = k0 * c + k1 * (b + d) + k2 * (a + e);
        }
    }
}

/// Holds the intermediate buffer of [`smooth_into`] so that repeated calls do
/// not allocate.
#[derive(Debug, Default, Clone)]
pub struct Smoother {
    tmp: Vec<f32>,
}

impl Smoother {
    /// A smoother with empty buffers (they grow on first use).
    pub fn new() -> Self {
        Self::default()
    }

    /// Smooths `src` into `out` (see [`smooth_into`]).
    pub fn smooth(&mut self, src: &GrayImage, out: &mut GrayImage) {
        smooth_into(src, &mut self.tmp, out);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kernel_is_normalised_and_symmetric() {
        let s: f32 = KERNEL.iter().sum();
        assert!((s - 1.0).abs() < 1e-6, "sum {s}");
        let r: f32 = REPORT_KERNEL.iter().sum();
        assert!((r - REPORT_SUM).abs() < 1e-6, "printed sum {r}");
        assert_eq!(KERNEL[0], KERNEL[4]);
        assert_eq!(KERNEL[1], KERNEL[3]);
        // The taps are a σ = 0.75 Gaussian integrated over each pixel
        // (centre tap = erf(0.5/(0.75√2)) = 0.4950), so the discrete standard
        // deviation is about √(0.75² + 1/12) = 0.804 (0.799 after truncation).
        let var: f32 = KERNEL
            .iter()
            .enumerate()
            .map(|(i, k)| k * ((i as f32 - 2.0).powi(2)))
            .sum();
        assert!(
            (var.sqrt() - (0.75f32.powi(2) + 1.0 / 12.0).sqrt()).abs() < 0.01,
            "sigma {}",
            var.sqrt()
        );
    }

    #[test]
    fn uniform_stays_uniform_and_impulse_spreads() {
        let mut img = GrayImage::new(9, 7);
        img.data.iter_mut().for_each(|v| *v = 100.0);
        let mut out = GrayImage::default();
        let mut sm = Smoother::new();
        sm.smooth(&img, &mut out);
        assert!(out.data.iter().all(|v| (v - 100.0).abs() < 1e-3));
        let mut imp = GrayImage::new(9, 7);
        imp.set(4, 3, 1.0);
        sm.smooth(&imp, &mut out);
        assert!((out.get(4, 3) - KERNEL[2] * KERNEL[2]).abs() < 1e-6);
        assert!((out.get(6, 3) - KERNEL[0] * KERNEL[2]).abs() < 1e-6);
        assert!((out.get(5, 4) - KERNEL[1] * KERNEL[1]).abs() < 1e-6);
        let total: f32 = out.data.iter().sum();
        assert!((total - 1.0).abs() < 1e-5);
        // Tiny images work too.
        sm.smooth(&GrayImage::new(1, 1), &mut out);
        assert_eq!((out.width, out.height), (1, 1));
    }
}
