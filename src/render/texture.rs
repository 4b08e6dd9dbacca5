//! Procedural textures baked into mipmapped tiles, sampled trilinearly.
//!
//! A texture is tileable value noise (smoothstep-interpolated random lattice
//! values, several octaves each twice as coarse, amplitude ×`gain` per octave
//! — 1.5 by default — so that every scale carries gradient), normalised to
//! [-1, 1]. It is baked
//! once at renderer creation into a power-of-two tile with a full box-filtered
//! mip chain; per-pixel sampling is trilinear (bilinear in the two mip levels
//! around the pixel's footprint), which removes texture aliasing — the
//! estimators differentiate the image, so aliasing would be error.
//!
//! Texels are stored as signed 16-bit fractions of [`TEXEL_ONE`] (steps of
//! 3·10⁻⁵, far below the 8-bit output and the sensor noise), each packed
//! with its right neighbour in one 32-bit word, so that a bilinear lookup is
//! two 32-bit loads. With AVX2 the texel pairs of
//! [`MipTexture::sample_lanes`] are fetched by 32-bit gathers (bit-identical
//! to the portable loads; checked by the SIMD parity tests,
//! `src/simd_tests.rs`). The choice is made once per texture, at bake time.
//!
//! Texture coordinates are in level-0 texels; one texel is a quarter of the
//! finest feature size ([`TEXELS_PER_FEATURE`]), so the finest octave's
//! lattice spacing is 4 texels.

use crate::scene::rng::mix;

/// The 16-bit texel value of 1.0 (texels are quantised to steps of
/// 1/32767: far below the renderer's noise and the 8-bit output).
pub const TEXEL_ONE: f32 = 32767.0;

/// Quantises a texel in [-1, 1].
#[inline]
fn quantise(v: f32) -> u16 {
    ((v.clamp(-1.0, 1.0) * TEXEL_ONE).round() as i16) as u16
}

/// The two texels of a pair.
#[inline(always)]
fn unpack(p: u32) -> (f32, f32) {
    const INV: f32 = 1.0 / TEXEL_ONE;
    (
        (p as u16 as i16) as f32 * INV,
        ((p >> 16) as u16 as i16) as f32 * INV,
    )
}

/// Points per call of [`MipTexture::sample_lanes`].
pub const LANES: usize = 8;

/// Level-0 texels per finest-feature length.
pub const TEXELS_PER_FEATURE: f64 = 4.0;

/// A tileable square texture with its mip chain.
#[derive(Debug, Clone)]
pub struct MipTexture {
    /// Level-0 side in texels (a power of two).
    pub size: u32,
    /// All levels, level 0 first, each `side²` texel pairs row-major: texel
    /// `(x, y)` (low 16 bits) and its right neighbour `(x + 1, y)` (high 16
    /// bits, wrapping) as signed 16-bit fractions of [`TEXEL_ONE`], so that
    /// a bilinear lookup needs two 32-bit loads instead of four.
    data: Vec<u32>,
    /// Start of each level in `data`.
    offsets: Vec<usize>,
    /// Highest level index.
    max_level: u32,
    /// Gather with AVX2 (`crate::simd::avx2()` at bake time).
    avx2: bool,
}

#[inline]
fn smooth(t: f32) -> f32 {
    t * t * (3.0 - 2.0 * t)
}

impl MipTexture {
    /// Bakes `octaves` of value noise into a `size × size` tile (`size` a
    /// power of two, at least `8 · 2^(octaves-1)`), with its mip chain.
    #[cfg(test)]
    pub fn bake(size: u32, octaves: u32, seed: u64) -> MipTexture {
        Self::bake_with_gain(size, octaves, 1.5, seed)
    }

    /// Like [`MipTexture::bake`] with amplitude ratio `gain` between each
    /// octave and the next finer one (`bake` uses 1.5).
    pub fn bake_with_gain(size: u32, octaves: u32, gain: f32, seed: u64) -> MipTexture {
        let n = size as usize;
        let mut base = vec![0.0f32; n * n];
        let mut amp = 1.0f32;
        for oct in 0..octaves {
            let spacing = (4u32 << oct).min(size);
            let cells = (size / spacing).max(1);
            let lattice: Vec<f32> = (0..cells * cells)
                .map(|i| {
                    let h = mix(seed ^ mix(((oct as u64) << 40) ^ i as u64));
                    (h >> 40) as f32 / (1u64 << 24) as f32 * 2.0 - 1.0
                })
                .collect();
            let inv = 1.0 / spacing as f32;
            for j in 0..n {
                let fy = (j as f32 + 0.5) * inv;
                let cy = fy.floor();
                let ty = smooth(fy - cy);
                let y0 = (cy as u32) % cells;
                let y1 = (y0 + 1) % cells;
                for i in 0..n {
                    let fx = (i as f32 + 0.5) * inv;
                    let cx = fx.floor();
                    let tx = smooth(fx - cx);
                    let x0 = (cx as u32) % cells;
                    let x1 = (x0 + 1) % cells;
                    let l = |x: u32, y: u32| lattice[(y * cells + x) as usize];
                    let a = l(x0, y0) + (l(x1, y0) - l(x0, y0)) * tx;
                    let b = l(x0, y1) + (l(x1, y1) - l(x0, y1)) * tx;
                    base[j * n + i] += amp * (a + (b - a) * ty);
                }
            }
            amp *= gain;
        }
        let mean = base.iter().map(|&v| v as f64).sum::<f64>() / base.len() as f64;
        let max = base
            .iter()
            .map(|&v| (v as f64 - mean).abs())
            .fold(1e-12, f64::max);
        for v in &mut base {
            *v = ((*v as f64 - mean) / max) as f32;
        }
        // Mip chain by 2×2 box filtering (exact for a power-of-two tile).
        let mut data = base;
        let mut offsets = vec![0usize];
        let mut side = n;
        let mut start = 0usize;
        while side > 1 {
            let half = side / 2;
            let next = data.len();
            for j in 0..half {
                for i in 0..half {
                    let p = |x: usize, y: usize| data[start + y * side + x];
                    let v = 0.25
                        * (p(2 * i, 2 * j)
                            + p(2 * i + 1, 2 * j)
                            + p(2 * i, 2 * j + 1)
                            + p(2 * i + 1, 2 * j + 1));
                    data.push(v);
                }
            }
            offsets.push(next);
            start = next;
            side = half;
        }
        let max_level = (offsets.len() - 1) as u32;
        let mut pairs = Vec::with_capacity(data.len());
        let mut side = n;
        for &start in &offsets {
            for j in 0..side {
                let row = &data[start + j * side..start + (j + 1) * side];
                pairs.extend((0..side).map(|i| {
                    quantise(row[i]) as u32 | (quantise(row[(i + 1) % side]) as u32) << 16
                }));
            }
            side = (side / 2).max(1);
        }
        let data = pairs;
        MipTexture {
            size,
            data,
            offsets,
            max_level,
            avx2: crate::simd::avx2(),
        }
    }

    /// Precomputes the two mip levels and blend weight for level of detail
    /// `lod` (log2 of the pixel footprint in level-0 texels; ≤ 0 magnifies).
    #[inline]
    pub fn levels(&self, lod: f32) -> Levels {
        let top = self.max_level as f32;
        let (l0, f) = if lod.is_nan() || lod <= 0.0 {
            (0, 0.0)
        } else if lod >= top {
            (self.max_level, 0.0)
        } else {
            let l = lod as u32;
            (l, lod - l as f32)
        };
        let l1 = (l0 + 1).min(self.max_level);
        let lv = |l: u32| Level {
            offset: self.offsets[l as usize],
            mask: (self.size >> l) as i32 - 1,
            shift: (self.size >> l).trailing_zeros(),
            scale: 1.0 / (1u32 << l) as f32,
        };
        Levels {
            a: lv(l0),
            b: lv(l1),
            f,
        }
    }

    /// Bilinear sample of one level at level-0 texel coordinates (wrapping).
    #[inline(always)]
    fn bilinear(&self, lv: &Level, u: f32, v: f32) -> f32 {
        let x = u * lv.scale - 0.5;
        let y = v * lv.scale - 0.5;
        let (ix, tx) = floor_frac(x);
        let (iy, ty) = floor_frac(y);
        let x0 = (ix & lv.mask) as usize;
        let y0 = (iy & lv.mask) as usize;
        let y1 = ((iy + 1) & lv.mask) as usize;
        let side2 = 1usize << (2 * lv.shift);
        let d = &self.data[lv.offset..lv.offset + side2];
        let (r0, r1) = (y0 << lv.shift, y1 << lv.shift);
        let m = side2 - 1;
        // Indices are masked into the level, so the checks below never fail
        // (and the optimiser can drop them).
        let ((a, b), (c, e)) = (unpack(d[(r0 + x0) & m]), unpack(d[(r1 + x0) & m]));
        let top = a + (b - a) * tx;
        let bot = c + (e - c) * tx;
        top + (bot - top) * ty
    }

    /// Trilinear sample at level-0 texel coordinates `(u, v)` with levels
    /// from [`MipTexture::levels`].
    #[inline(always)]
    pub fn sample(&self, lv: &Levels, u: f32, v: f32) -> f32 {
        let a = self.bilinear(&lv.a, u, v);
        if lv.f == 0.0 {
            return a;
        }
        let b = self.bilinear(&lv.b, u, v);
        a + (b - a) * lv.f
    }

    /// Bilinear samples of one level at [`LANES`] points (the coordinate
    /// arithmetic vectorises; identical results to [`MipTexture::sample`]'s
    /// per-point bilinear lookup).
    #[inline(always)]
    fn bilinear_lanes(&self, lv: &Level, u: &[f32; LANES], v: &[f32; LANES]) -> [f32; LANES] {
        let side2 = 1usize << (2 * lv.shift);
        let m = (side2 - 1) as u32;
        // Exactly `m + 1` texels: the masked indices below need no checks.
        let d = &self.data[lv.offset..lv.offset + side2][..m as usize + 1];
        let mut i0 = [0u32; LANES];
        let mut i1 = [0u32; LANES];
        let mut tx = [0f32; LANES];
        let mut ty = [0f32; LANES];
        for k in 0..LANES {
            let x = u[k] * lv.scale - 0.5;
            let y = v[k] * lv.scale - 0.5;
            let (ix, fx) = floor_frac_lane(x);
            let (iy, fy) = floor_frac_lane(y);
            tx[k] = fx;
            ty[k] = fy;
            let x0 = (ix & lv.mask) as u32;
            let y0 = (iy & lv.mask) as u32;
            let y1 = ((iy + 1) & lv.mask) as u32;
            let (r0, r1) = (y0 << lv.shift, y1 << lv.shift);
            i0[k] = (r0 + x0) & m;
            i1[k] = (r1 + x0) & m;
        }
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: AVX2 is available (`simd::avx2()` at bake time); every index is
            // masked into `d` (`i0[k], i1[k] <= m`, and `d` has `m + 1` pairs).
            return unsafe { bilerp_gather(d, &i0, &i1, &tx, &ty) };
        }
        let mut t = [[0f32; 4]; LANES];
        for k in 0..LANES {
            // Indices are masked into the level: the checks never fail.
            let ((a, b), (c, e)) = (unpack(d[i0[k] as usize]), unpack(d[i1[k] as usize]));
            t[k] = [a, b, c, e];
        }
        let mut out = [0f32; LANES];
        for k in 0..LANES {
            let [a, b, c, e] = t[k];
            let top = a + (b - a) * tx[k];
            let bot = c + (e - c) * tx[k];
            out[k] = top + (bot - top) * ty[k];
        }
        out
    }

    /// Trilinear samples at [`LANES`] points (same results as
    /// [`MipTexture::sample`] point by point).
    #[inline(always)]
    pub fn sample_lanes(&self, lv: &Levels, u: &[f32; LANES], v: &[f32; LANES]) -> [f32; LANES] {
        let a = self.bilinear_lanes(&lv.a, u, v);
        if lv.f == 0.0 {
            return a;
        }
        let b = self.bilinear_lanes(&lv.b, u, v);
        let mut out = [0f32; LANES];
        for k in 0..LANES {
            out[k] = a[k] + (b[k] - a[k]) * lv.f;
        }
        out
    }

    /// Trilinear sample with level of detail `lod`.
    #[cfg(test)]
    pub fn sample_lod(&self, u: f32, v: f32, lod: f32) -> f32 {
        self.sample(&self.levels(lod), u, v)
    }

    /// The level-0 texel at integer coordinates (wrapping).
    #[cfg(test)]
    pub fn texel(&self, i: i64, j: i64) -> f32 {
        let m = self.size as i64 - 1;
        unpack(self.data[((j & m) * self.size as i64 + (i & m)) as usize]).0
    }
}

/// The bilinear blend of [`MipTexture::bilinear_lanes`] with the texel
/// pairs fetched by AVX2 gathers: same operations in the same order (no
/// FMA), so bit-identical to the portable loads and [`unpack`] (checked by
/// `src/simd_tests.rs`).
///
/// # Safety
/// The CPU must support AVX2 and every index in `i0` and `i1` must be below `d.len()`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn bilerp_gather(
    d: &[u32],
    i0: &[u32; LANES],
    i1: &[u32; LANES],
    tx: &[f32; LANES],
    ty: &[f32; LANES],
) -> [f32; LANES] {
    use std::arch::x86_64::*;
    // Each pair is one 32-bit element: 2 gathers of 8 pairs fetch the 32
    // texels, unpacked (sign-extended 16-bit halves) as `unpack` does.
    let base = d.as_ptr() as *const i32;
    // SAFETY: the caller guarantees the indices are in `d`, so every gathered
    // pair is inside the slice (indices < 2³¹: levels are ≤ 2²⁰ pairs).
    unsafe {
        let g0 =
            _mm256_i32gather_epi32::<4>(base, _mm256_loadu_si256(i0.as_ptr() as *const __m256i));
        let g1 =
            _mm256_i32gather_epi32::<4>(base, _mm256_loadu_si256(i1.as_ptr() as *const __m256i));
        let inv = _mm256_set1_ps(1.0 / TEXEL_ONE);
        let lo = |g: __m256i| {
            _mm256_mul_ps(
                _mm256_cvtepi32_ps(_mm256_srai_epi32::<16>(_mm256_slli_epi32::<16>(g))),
                inv,
            )
        };
        let hi = |g: __m256i| _mm256_mul_ps(_mm256_cvtepi32_ps(_mm256_srai_epi32::<16>(g)), inv);
        let (a, b, c, e) = (lo(g0), hi(g0), lo(g1), hi(g1));
        let tx = _mm256_loadu_ps(tx.as_ptr());
        let ty = _mm256_loadu_ps(ty.as_ptr());
        let top = _mm256_add_ps(a, _mm256_mul_ps(_mm256_sub_ps(b, a), tx));
        let bot = _mm256_add_ps(c, _mm256_mul_ps(_mm256_sub_ps(e, c), tx));
        let out = _mm256_add_ps(top, _mm256_mul_ps(_mm256_sub_ps(bot, top), ty));
        let mut r = [0f32; LANES];
        _mm256_storeu_ps(r.as_mut_ptr(), out);
        r
    }
}

/// One mip level's addressing.
#[derive(Debug, Clone, Copy, Default)]
pub struct Level {
    offset: usize,
    mask: i32,
    shift: u32,
    scale: f32,
}

/// The two mip levels of a trilinear lookup and the blend weight between them.
#[derive(Debug, Clone, Copy, Default)]
pub struct Levels {
    a: Level,
    b: Level,
    f: f32,
}

/// `(floor(x), x − floor(x))` without a libm call. Like
/// [`floor_frac_lane`], `x` is first clamped to ±4·10⁶ texels (a NaN
/// becomes finite): a pixel centre just outside a triangle seen edge-on
/// extrapolates its texture coordinates arbitrarily far (the camera on
/// the floor plane looking along it), where the saturating `as i32` and the
/// `− 1` below overflowed (a panic with overflow checks, a wrapped index
/// without). Within the clamp the result is unchanged.
#[inline(always)]
fn floor_frac(x: f32) -> (i32, f32) {
    // Not `clamp`: a NaN input must become a finite value here.
    #[allow(clippy::manual_clamp)]
    let x = x.max(-FLOOR_FRAC_LIMIT).min(FLOOR_FRAC_LIMIT);
    let i = x as i32;
    let i = i - ((x < i as f32) as i32);
    (i, x - i as f32)
}

/// Texel coordinates beyond ± this are clamped before the bilinear lookup
/// (10 km of floor at the default texel size; exact below 2²²).
const FLOOR_FRAC_LIMIT: f32 = 4.0e6;

/// `(floor(x), x − floor(x))` by the round-to-nearest trick, branch-free
/// and vectorisable: exact for |x| < 2²² texels (10 km of floor at the
/// default texel size); larger or NaN inputs give some index, which the
/// caller masks into the level anyway.
#[inline(always)]
fn floor_frac_lane(x: f32) -> (i32, f32) {
    const MAGIC: f32 = 12_582_912.0; // 1.5 · 2²³
                                     // Not `clamp`: a NaN input must become a finite value here.
    #[allow(clippy::manual_clamp)]
    let x = x.max(-FLOOR_FRAC_LIMIT).min(FLOOR_FRAC_LIMIT);
    let t = x + MAGIC;
    let r = (t.to_bits() as i32).wrapping_sub(0x4B40_0000);
    let i = r - ((t - MAGIC > x) as i32);
    (i, x - i as f32)
}

/// Fast approximate `log2(x)` for `x > 0` (error below 0.01), used for the
/// level of detail.
#[inline(always)]
pub fn fast_log2(x: f32) -> f32 {
    let bits = x.to_bits();
    let e = ((bits >> 23) & 0xFF) as i32 - 127;
    let m = f32::from_bits((bits & 0x007F_FFFF) | 0x3F80_0000);
    e as f32 + (-0.344_848_43 * m + 2.024_665_8) * m - 1.674_877_6
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn baked_noise_is_normalised_tileable_and_filtered() {
        let t = MipTexture::bake(64, 3, 5);
        let n = 64 * 64;
        let mean: f32 = (0..n).map(|k| t.texel(k % 64, k / 64)).sum::<f32>() / n as f32;
        assert!(mean.abs() < 1e-4);
        let max = (0..n)
            .map(|k| t.texel(k % 64, k / 64).abs())
            .fold(0.0, f32::max);
        assert!((max - 1.0).abs() < 1e-5);
        // Wrapping: the seam is no rougher than the interior.
        let seam = (0..64)
            .map(|j| (t.texel(63, j) - t.texel(64, j)).abs())
            .fold(0.0, f32::max);
        let inner = (0..64)
            .map(|j| (t.texel(31, j) - t.texel(32, j)).abs())
            .fold(0.0, f32::max);
        assert!(seam < 2.0 * inner + 0.05, "seam {seam} inner {inner}");
        // The top of the mip chain is the mean; trilinear at lod 0 = bilinear at texel centre.
        assert!(t.sample_lod(3.0, 7.0, 100.0).abs() < 1e-4);
        assert!((t.sample_lod(3.5, 7.5, 0.0) - t.texel(3, 7)).abs() < 1e-6);
        assert!((t.sample_lod(-60.5, 7.5, -1.0) - t.texel(3, 7)).abs() < 1e-6);
        // Level 1 at its texel centre is the 2×2 mean of level 0 (each level
        // quantised to 16 bits on its own: within two steps).
        let m = 0.25 * (t.texel(2, 6) + t.texel(3, 6) + t.texel(2, 7) + t.texel(3, 7));
        assert!((t.sample_lod(3.0, 7.0, 1.0) - m).abs() <= 2.0 / TEXEL_ONE);
        // Same seed, same texture; different seed, different texture.
        assert_eq!(MipTexture::bake(64, 3, 5).texel(10, 10), t.texel(10, 10));
        assert_ne!(MipTexture::bake(64, 3, 6).texel(10, 10), t.texel(10, 10));
    }

    /// Regression (property tests, issue 14): the scalar lookup of an edge
    /// pixel panicked on texture coordinates beyond ±2³¹ texels
    /// (`attempt to subtract with overflow` in `floor_frac`), as extrapolated
    /// by a camera on the floor plane looking along it.
    #[test]
    fn far_texture_coordinates_are_clamped_like_the_lanes() {
        for x in [
            -3.0e9f32,
            3.0e9,
            f32::MAX,
            f32::MIN,
            -2.2e9,
            f32::NAN,
            1e7,
            -4.5e6,
        ] {
            let (i, f) = floor_frac(x);
            assert!((0.0..1.0).contains(&f), "{x}: frac {f}");
            assert_eq!((i, f), floor_frac_lane(x), "{x}");
        }
        for x in [-3.7f32, -0.0, 0.25, 1234.5, -3_999_999.5] {
            assert_eq!(floor_frac(x), (x.floor() as i32, x - x.floor()), "{x}");
        }
        let t = MipTexture::bake(64, 3, 5);
        let lv = t.levels(0.7);
        let u = [
            -3.0e9f32,
            3.0e9,
            f32::MAX,
            f32::MIN,
            f32::NAN,
            1e7,
            -4.5e6,
            2.5,
        ];
        let lanes = t.sample_lanes(&lv, &u, &u);
        for k in 0..LANES {
            let a = t.sample(&lv, u[k], u[k]);
            assert!(a.is_finite() && a.abs() <= 1.0 + 1e-6, "{}: {a}", u[k]);
            assert_eq!(a.to_bits(), lanes[k].to_bits(), "{}", u[k]);
        }
    }

    #[test]
    fn fast_log2_is_accurate() {
        for k in 1..2000 {
            let x = k as f32 * 0.0137;
            assert!((fast_log2(x) - x.log2()).abs() < 0.01, "{x}");
        }
    }
}
