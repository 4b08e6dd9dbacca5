//! Gaussian pyramid for the coarse-to-fine robust estimator.
//!
//! Level `l + 1` is level `l` smoothed with the report's kernel and averaged
//! over 2×2 blocks, so that pixel `(i, j)` of level `l + 1` covers pixels
//! `2i..2i+2 × 2j..2j+2` of level `l`: continuous coordinates simply halve,
//! `u_{l+1} = u_l / 2`, and the intrinsics of level `l` are `fx/2^l`,
//! `fy/2^l`, `cx/2^l`, `cy/2^l` (focal-unit quantities are level-independent).

use crate::camera::Intrinsics;
use crate::image::GrayImage;
use crate::motion::smooth::Smoother;

/// Intrinsics of pyramid level `level` (0 = full resolution).
pub fn level_intrinsics(cam: &Intrinsics, level: usize) -> Intrinsics {
    let s = 0.5f64.powi(level as i32);
    Intrinsics {
        width: cam.width >> level,
        height: cam.height >> level,
        fx: cam.fx * s,
        fy: cam.fy * s,
        cx: cam.cx * s,
        cy: cam.cy * s,
    }
}

/// Smooths `src` and averages 2×2 blocks into `out` (size `⌊W/2⌋ × ⌊H/2⌋`).
pub fn downsample_into(
    src: &GrayImage,
    smoother: &mut Smoother,
    smoothed: &mut GrayImage,
    out: &mut GrayImage,
) {
    smoother.smooth(src, smoothed);
    let (w, h) = (src.width / 2, src.height / 2);
    // Every sample is written below.
    out.resize_for_overwrite(w, h);
    let sw = src.width;
    for j in 0..h {
        let r0 = &smoothed.data[2 * j * sw..(2 * j + 1) * sw];
        let r1 = &smoothed.data[(2 * j + 1) * sw..(2 * j + 2) * sw];
        let o = &mut out.data[j * w..(j + 1) * w];
        for (i, oi) in o.iter_mut().enumerate() {
            *oi = 0.25 * (r0[2 * i] + r0[2 * i + 1] + r1[2 * i] + r1[2 * i + 1]);
        }
    }
}

/// A pyramid of reused images above a base image (level 0) that it does not
/// copy: level `l ≥ 1` is stored, level 0 is the caller's base, passed again
/// to [`Pyramid::level`].
#[derive(Debug, Clone, Default)]
pub struct Pyramid {
    /// Levels 1, 2, … (index `l − 1`).
    levels: Vec<GrayImage>,
    used: usize,
    smoother: Smoother,
    smoothed: GrayImage,
}

impl Pyramid {
    /// Builds `n_levels` levels (at least 1, level 0 being `base` itself)
    /// from `base`, reusing buffers.
    pub fn build(&mut self, base: &GrayImage, n_levels: usize) {
        let n = n_levels.max(1);
        while self.levels.len() < n - 1 {
            self.levels.push(GrayImage::default());
        }
        for l in 1..n {
            let (lo, hi) = self.levels.split_at_mut(l - 1);
            let below = if l == 1 { base } else { &lo[l - 2] };
            downsample_into(below, &mut self.smoother, &mut self.smoothed, &mut hi[0]);
        }
        self.used = n;
    }

    /// Number of levels built.
    #[cfg(test)]
    pub fn len(&self) -> usize {
        self.used
    }

    /// Level `l` (0 = full resolution: `base`, the image the pyramid was
    /// last built from).
    pub fn level<'a>(&'a self, base: &'a GrayImage, l: usize) -> &'a GrayImage {
        if l == 0 {
            base
        } else {
            &self.levels[l - 1]
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn levels_halve_and_preserve_linear_ramps() {
        let mut base = GrayImage::new(40, 24);
        for j in 0..24 {
            for i in 0..40 {
                base.set(i, j, (i as f32 + 0.5) * 2.0 + (j as f32 + 0.5));
            }
        }
        let mut p = Pyramid::default();
        p.build(&base, 3);
        assert_eq!(p.len(), 3);
        let l2 = p.level(&base, 2);
        assert_eq!((l2.width, l2.height), (10, 6));
        // Away from the border a ramp in u is preserved with u_2 = u / 4.
        let v = l2.get(4, 3) as f64;
        let want = (4.5 * 4.0) * 2.0 + 3.5 * 4.0;
        assert!((v - want).abs() < 1e-3, "{v} vs {want}");
        let k = level_intrinsics(&Intrinsics::new(40, 24, 80.0, 80.0, 20.0, 12.0).unwrap(), 2);
        assert_eq!((k.width, k.fx, k.cx), (10, 20.0, 5.0));
    }
}
