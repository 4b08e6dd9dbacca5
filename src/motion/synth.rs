//! Synthetic frame pairs with known motion, for tests, benchmarks and other
//! modules: a seeded band-limited texture (a sum of plane waves, evaluated
//! exactly at any continuous position) and pairs warped by a known affine
//! motion (Eq. 11, focal units per frame) with optional seeded Gaussian noise
//! and an optional independently moving textured square.

use crate::camera::{FocalPoint, Intrinsics, PixelPoint};
use crate::image::GrayImage;
use crate::observation::AffineParams;

/// SplitMix64: a tiny deterministic generator (every random number in this
/// module comes from an explicit seed).
#[derive(Debug, Clone)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// A generator from a seed.
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[0, 1)`.
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Standard normal (Box–Muller).
    pub fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.uniform();
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

/// A band-limited texture: `mean + Σ a_k cos(k_k · p + φ_k)` over plane waves
/// with wavelengths in `[min_wavelength, max_wavelength]` pixels and uniformly
/// random directions, scaled so that its standard deviation is `contrast`.
#[derive(Debug, Clone, PartialEq)]
pub struct Texture {
    waves: Vec<[f64; 4]>,
    mean: f64,
}

impl Texture {
    /// A texture from a seed: `waves` plane waves (at least 1), wavelengths in
    /// pixels (clamped to at least 3 px, below Nyquist), standard deviation
    /// `contrast` gray levels around `mean`.
    pub fn new(
        seed: u64,
        waves: usize,
        min_wavelength: f64,
        max_wavelength: f64,
        mean: f64,
        contrast: f64,
    ) -> Self {
        let mut rng = SplitMix64::new(seed);
        let n = waves.max(1);
        let lmin = min_wavelength.max(3.0);
        let lmax = max_wavelength.max(lmin);
        // Each cosine of amplitude a has variance a²/2.
        let amp = contrast * (2.0 / n as f64).sqrt();
        let waves = (0..n)
            .map(|_| {
                // Log-uniform wavelength.
                let lambda = lmin * (lmax / lmin).powf(rng.uniform());
                let dir = std::f64::consts::TAU * rng.uniform();
                let kk = std::f64::consts::TAU / lambda;
                [
                    kk * dir.cos(),
                    kk * dir.sin(),
                    std::f64::consts::TAU * rng.uniform(),
                    amp,
                ]
            })
            .collect();
        Self { waves, mean }
    }

    /// The texture used by the module's tests: 48 waves, wavelengths 5–40 px,
    /// mean 128, standard deviation 40 gray levels.
    pub fn standard(seed: u64) -> Self {
        Self::new(seed, 48, 5.0, 40.0, 128.0, 40.0)
    }

    /// Intensity at a continuous pixel position.
    pub fn sample(&self, p: PixelPoint) -> f64 {
        self.mean
            + self
                .waves
                .iter()
                .map(|w| w[3] * (w[0] * p.u + w[1] * p.v + w[2]).cos())
                .sum::<f64>()
    }
}

/// An independently moving textured square.
#[derive(Debug, Clone, PartialEq)]
pub struct MovingSquare {
    /// Centre of the square in the first frame, pixels.
    pub centre: PixelPoint,
    /// Side length, pixels.
    pub side: f64,
    /// Translation of the square between the frames, pixels per frame.
    pub displacement: (f64, f64),
    /// Its own texture (moving with it).
    pub texture: Texture,
}

/// Options of [`affine_pair`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PairOptions {
    /// Standard deviation of the additive Gaussian noise, gray levels (0: none).
    pub noise_sigma: f64,
    /// Seed of the noise.
    pub noise_seed: u64,
    /// Optional independently moving square.
    pub square: Option<MovingSquare>,
    /// Clamp to [0, 255] and round to integers (like an 8-bit camera).
    pub quantize: bool,
}

/// Renders `tex` seen through the map `frame_to_texture` (pixel position in
/// the frame → position in the texture) into `out`.
pub fn render_into(
    tex: &Texture,
    out: &mut GrayImage,
    frame_to_texture: impl Fn(PixelPoint) -> PixelPoint,
) {
    for j in 0..out.height {
        for i in 0..out.width {
            let p = PixelPoint {
                u: i as f64 + 0.5,
                v: j as f64 + 0.5,
            };
            out.data[j * out.width + i] = tex.sample(frame_to_texture(p)) as f32;
        }
    }
}

/// The inverse of the per-frame affine motion at a frame-1 pixel position:
/// the frame-0 position that moves there, `p = M⁻¹(q)` with
/// `M(p) = p + d(p)`. `None` when `I + [[a2, a3], [a5, a6]]` is singular.
pub fn inverse_motion(cam: &Intrinsics, a: &AffineParams, q: PixelPoint) -> Option<PixelPoint> {
    let f = cam.to_focal(q);
    let p = a.0;
    let (m11, m12, m21, m22) = (1.0 + p[1], p[2], p[4], 1.0 + p[5]);
    let det = m11 * m22 - m12 * m21;
    if det.abs() < 1e-12 {
        return None;
    }
    let (bx, by) = (f.x - p[0], f.y - p[3]);
    let x = (m22 * bx - m12 * by) / det;
    let y = (-m21 * bx + m11 * by) / det;
    Some(cam.to_pixel(FocalPoint::new(x, y)))
}

/// A frame pair of size `cam` where the texture moves by the affine motion
/// `a` (focal units per frame): `f0(p) = T(p)`, `f1(M(p)) = T(p)`. Returns
/// `None` if the motion is singular.
pub fn affine_pair(
    cam: &Intrinsics,
    tex: &Texture,
    a: &AffineParams,
    opt: &PairOptions,
) -> Option<(GrayImage, GrayImage)> {
    let mut f0 = GrayImage::new(cam.width, cam.height);
    let mut f1 = GrayImage::new(cam.width, cam.height);
    inverse_motion(cam, a, PixelPoint::default())?;
    render_into(tex, &mut f0, |p| p);
    render_into(tex, &mut f1, |q| inverse_motion(cam, a, q).unwrap_or(q));
    if let Some(sq) = &opt.square {
        let h = sq.side / 2.0;
        let (dx, dy) = sq.displacement;
        let paint = |img: &mut GrayImage, cu: f64, cv: f64| {
            for j in 0..img.height {
                for i in 0..img.width {
                    let (u, v) = (i as f64 + 0.5, j as f64 + 0.5);
                    if (u - cu).abs() <= h && (v - cv).abs() <= h {
                        let t = PixelPoint {
                            u: u - cu,
                            v: v - cv,
                        };
                        img.data[j * img.width + i] = sq.texture.sample(t) as f32;
                    }
                }
            }
        };
        paint(&mut f0, sq.centre.u, sq.centre.v);
        paint(&mut f1, sq.centre.u + dx, sq.centre.v + dy);
    }
    let mut rng = SplitMix64::new(opt.noise_seed);
    for img in [&mut f0, &mut f1] {
        for v in img.data.iter_mut() {
            if opt.noise_sigma > 0.0 {
                *v += (opt.noise_sigma * rng.normal()) as f32;
            }
            if opt.quantize {
                *v = v.round().clamp(0.0, 255.0);
            }
        }
    }
    Some((f0, f1))
}

/// The affine motion (focal units per frame) of a camera translating with
/// `(U, V, W)/Z` towards a fronto-parallel plane (Eq. 13 with γ = 0, no
/// rotation): `a1 = −U/Z`, `a2 = a6 = W/Z`, `a4 = −V/Z`. Its FOE is
/// `(U/W, V/W)`.
pub fn translation_motion(u_over_z: f64, v_over_z: f64, w_over_z: f64) -> AffineParams {
    AffineParams([-u_over_z, w_over_z, 0.0, -v_over_z, 0.0, w_over_z])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn texture_is_deterministic_and_has_the_requested_contrast() {
        let t = Texture::standard(7);
        assert_eq!(t, Texture::standard(7));
        assert_ne!(t, Texture::standard(8));
        let cam = Intrinsics::report_default();
        let mut img = GrayImage::new(cam.width, cam.height);
        render_into(&t, &mut img, |p| p);
        let n = img.data.len() as f64;
        let mean = img.data.iter().map(|&v| v as f64).sum::<f64>() / n;
        let sd = (img
            .data
            .iter()
            .map(|&v| (v as f64 - mean).powi(2))
            .sum::<f64>()
            / n)
            .sqrt();
        assert!((mean - 128.0).abs() < 15.0, "mean {mean}");
        assert!((sd - 40.0).abs() < 12.0, "sd {sd}");
    }

    #[test]
    fn pair_follows_the_motion() {
        let cam = Intrinsics::report_default();
        let t = Texture::standard(1);
        let a = AffineParams([0.002, 0.003, -0.001, -0.001, 0.0005, 0.002]);
        let (f0, f1) = affine_pair(&cam, &t, &a, &PairOptions::default()).unwrap();
        // f1 at M(p) equals f0 at p.
        let p = PixelPoint { u: 60.5, v: 40.5 };
        let (u, v) = a.flow_at(cam.to_focal(p));
        let q = cam.to_pixel(FocalPoint::new(
            cam.to_focal(p).x + u,
            cam.to_focal(p).y + v,
        ));
        let back = inverse_motion(&cam, &a, q).unwrap();
        assert!((back.u - p.u).abs() < 1e-9 && (back.v - p.v).abs() < 1e-9);
        assert!((t.sample(p) - f0.get(60, 40) as f64).abs() < 1e-3);
        assert!(f0 != f1);
        let mut r1 = SplitMix64::new(3);
        let mut r2 = SplitMix64::new(3);
        assert_eq!(r1.next_u64(), r2.next_u64());
    }
}
