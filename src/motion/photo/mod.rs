//! Test pairs from real photographs (issue 13, part 4): gray photographs
//! bundled in `assets/photos/` (scikit-image's sample images, CC0 / public
//! domain, see `assets/photos/README.md`), seen by a camera of the
//! project's intrinsics through a known planar motion.
//!
//! A photograph is a flat scene: output pixel `q` of a camera `k` sees the
//! source at `c_src + s · F(q)` (`F` = focal coordinates of `k`, `s` = source
//! pixels per focal unit). Frame 1 sees the scene moved by a planar motion
//! `M` (an affine map, Eq. 11 integrated over one frame, or a homography):
//! `f1(q) = f0-scene(M⁻¹(q))`. Each output pixel integrates the scene over a
//! tent footprint of ±1 output pixel (anti-aliasing: the source has 1.2–2.2
//! source pixels per output pixel), sampled on 4 × 4 sub-positions, each a
//! bicubic (Keys, a = −1/2) interpolation of the source; both frames are
//! quantised to 8 bits like a camera's. Because the footprint is applied in
//! output coordinates after the motion, the pair is exactly the image of the
//! moved scene and the ground truth is exact: for an affine `M` its
//! `a1 … a6` (focal units per frame, centred on the principal point); for a
//! homography `x' = (A x + t)/(1 + g·x)` its first-order part at the
//! principal point, `(a1, a4) = t`, `[[a2, a3], [a5, a6]] = A − I − t gᵀ`
//! (the `a1 … a6` of the quadratic model of [`crate::motion::quadratic`]).

use crate::camera::{FocalPoint, Intrinsics, PixelPoint};
use crate::image::GrayImage;
use crate::observation::AffineParams;

mod cases;
mod eval;
mod export;
#[cfg(test)]
mod tests;

pub use cases::{
    crop, motion_specs, photo_pair, photo_test_set, sky_pair, test_camera, MotionSpec, PhotoPair,
};
pub use eval::{accuracy, affine_foe, direction_error_deg, outside_image, Accuracy};
pub use export::{export_set, file_stem, Evaluated, PhotoEvaluator};

/// The bundled photographs: name and PNG bytes (gray, 400 × 300).
pub const PHOTOS: [(&str, &[u8]); 5] = [
    (
        "camera",
        include_bytes!("../../../assets/photos/camera.png").as_slice(),
    ),
    (
        "astronaut",
        include_bytes!("../../../assets/photos/astronaut.png").as_slice(),
    ),
    (
        "coffee",
        include_bytes!("../../../assets/photos/coffee.png").as_slice(),
    ),
    (
        "chelsea",
        include_bytes!("../../../assets/photos/chelsea.png").as_slice(),
    ),
    (
        "rocket",
        include_bytes!("../../../assets/photos/rocket.png").as_slice(),
    ),
];

/// Decodes the bundled photograph `name`.
pub fn photo(name: &str) -> Result<GrayImage, String> {
    let (_, bytes) = PHOTOS
        .iter()
        .find(|(n, _)| *n == name)
        .ok_or_else(|| format!("no bundled photograph named {name:?}"))?;
    crate::motion::io::decode_gray(bytes).map_err(|e| format!("photograph {name}: {e}"))
}

/// A planar motion in focal units of the output camera, per frame:
/// `x' = (A x + t)/(1 + g·x)` with `t = (a1, a4)`,
/// `A = I + [[a2, a3], [a5, a6]]` (`g = 0`: the affine motion of Eq. 11).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarMotion {
    /// `a1 … a6` of the numerator (the affine motion when `g = 0`).
    pub affine: AffineParams,
    /// The projective row `g = (g1, g2)`, focal units⁻¹.
    pub g: [f64; 2],
}

impl PlanarMotion {
    /// The affine motion `a` (focal units per frame).
    pub fn affine(a: AffineParams) -> Self {
        Self {
            affine: a,
            g: [0.0, 0.0],
        }
    }

    /// Whether the motion is a homography (`g ≠ 0`).
    pub fn is_homography(&self) -> bool {
        self.g != [0.0, 0.0]
    }

    /// Where `p` moves to.
    pub fn apply(&self, p: FocalPoint) -> FocalPoint {
        let a = self.affine.0;
        let den = 1.0 + self.g[0] * p.x + self.g[1] * p.y;
        FocalPoint::new(
            (a[0] + (1.0 + a[1]) * p.x + a[2] * p.y) / den,
            (a[3] + a[4] * p.x + (1.0 + a[5]) * p.y) / den,
        )
    }

    /// The point that moves to `q` (`None` when the map is singular there):
    /// `(A − q gᵀ) p = q − t`.
    pub fn inverse(&self, q: FocalPoint) -> Option<FocalPoint> {
        let a = self.affine.0;
        let (g1, g2) = (self.g[0], self.g[1]);
        let (m11, m12) = (1.0 + a[1] - q.x * g1, a[2] - q.x * g2);
        let (m21, m22) = (a[4] - q.y * g1, 1.0 + a[5] - q.y * g2);
        let det = m11 * m22 - m12 * m21;
        if det.is_nan() || det.abs() <= 1e-12 {
            return None;
        }
        let (bx, by) = (q.x - a[0], q.y - a[3]);
        Some(FocalPoint::new(
            (m22 * bx - m12 * by) / det,
            (-m21 * bx + m11 * by) / det,
        ))
    }

    /// The ground truth `a1 … a6`: the first-order part of the displacement
    /// `M(x) − x` at the principal point (`t`, `A − I − t gᵀ`).
    pub fn first_order(&self) -> AffineParams {
        let a = self.affine.0;
        let [g1, g2] = self.g;
        AffineParams([
            a[0],
            a[1] - a[0] * g1,
            a[2] - a[0] * g2,
            a[3],
            a[4] - a[3] * g1,
            a[5] - a[3] * g2,
        ])
    }

    /// The 3 × 3 homography in the pixel coordinates of `k` (pixel centres
    /// at `i + 0.5`), row-major, normalised to `h33 = 1`: `K H_f K⁻¹`.
    pub fn pixel_homography(&self, k: &Intrinsics) -> [[f64; 3]; 3] {
        let a = self.affine.0;
        let hf = [
            [1.0 + a[1], a[2], a[0]],
            [a[4], 1.0 + a[5], a[3]],
            [self.g[0], self.g[1], 1.0],
        ];
        let kk = [[k.fx, 0.0, k.cx], [0.0, k.fy, k.cy], [0.0, 0.0, 1.0]];
        let ki = [
            [1.0 / k.fx, 0.0, -k.cx / k.fx],
            [0.0, 1.0 / k.fy, -k.cy / k.fy],
            [0.0, 0.0, 1.0],
        ];
        let mul = |x: &[[f64; 3]; 3], y: &[[f64; 3]; 3]| {
            let mut r = [[0.0; 3]; 3];
            for (i, ri) in r.iter_mut().enumerate() {
                for (j, rij) in ri.iter_mut().enumerate() {
                    *rij = (0..3).map(|m| x[i][m] * y[m][j]).sum();
                }
            }
            r
        };
        let h = mul(&mul(&kk, &hf), &ki);
        let s = h[2][2];
        h.map(|r| r.map(|v| v / s))
    }
}

/// Keys' cubic convolution weight (a = −1/2) at distance `t`.
#[inline]
fn keys(t: f64) -> f64 {
    let t = t.abs();
    if t < 1.0 {
        (1.5 * t - 2.5) * t * t + 1.0
    } else if t < 2.0 {
        ((-0.5 * t + 2.5) * t - 4.0) * t + 2.0
    } else {
        0.0
    }
}

/// Bicubic interpolation of `src` at continuous pixel position `(u, v)`
/// (pixel centres at `i + 0.5`; borders clamped).
pub fn bicubic(src: &GrayImage, u: f64, v: f64) -> f64 {
    let (x, y) = (u - 0.5, v - 0.5);
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = (x - x0, y - y0);
    let wx = [keys(1.0 + fx), keys(fx), keys(1.0 - fx), keys(2.0 - fx)];
    let wy = [keys(1.0 + fy), keys(fy), keys(1.0 - fy), keys(2.0 - fy)];
    let clamp = |c: f64, n: usize| (c.max(0.0) as usize).min(n - 1);
    let mut acc = 0.0;
    for (dj, wyj) in wy.iter().enumerate() {
        let j = clamp(y0 - 1.0 + dj as f64, src.height);
        let row = src.row(j);
        let mut r = 0.0;
        for (di, wxi) in wx.iter().enumerate() {
            r += wxi * row[clamp(x0 - 1.0 + di as f64, src.width)] as f64;
        }
        acc += wyj * r;
    }
    acc
}

/// Sub-positions per output pixel and axis of the tent footprint.
const SUB: usize = 4;

/// How a camera sees a photograph: source pixels per focal unit and the
/// source position of the principal point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhotoView {
    /// Source pixels per focal unit.
    pub src_per_focal: f64,
    /// Source position (continuous pixels) of the principal point.
    pub centre: PixelPoint,
}

impl PhotoView {
    /// The view of camera `k` centred on the source, as large as fits with
    /// a margin of `margin_px` output pixels for the motion and the
    /// footprint.
    pub fn fit(src: &GrayImage, k: &Intrinsics, margin_px: f64) -> Self {
        let s = ((src.width as f64 / 2.0) / (k.width as f64 / 2.0 + margin_px))
            .min((src.height as f64 / 2.0) / (k.height as f64 / 2.0 + margin_px));
        Self {
            src_per_focal: s * k.fx,
            centre: PixelPoint {
                u: src.width as f64 / 2.0,
                v: src.height as f64 / 2.0,
            },
        }
    }
}

/// Renders the photograph `src` seen by `k` through `view`, the scene moved
/// by `motion` (frame 1) or not (frame 0), into `out` (8-bit quantised).
/// `None` when the motion is singular somewhere in the image.
pub fn render_photo(
    src: &GrayImage,
    k: &Intrinsics,
    view: &PhotoView,
    motion: Option<&PlanarMotion>,
    out: &mut GrayImage,
) -> Option<()> {
    out.reset(k.width, k.height);
    // Tent weights of the sub-positions over [−1, 1] output pixels.
    let offs: [f64; SUB] = std::array::from_fn(|s| -1.0 + (2 * s + 1) as f64 / SUB as f64);
    let w: [f64; SUB] = offs.map(|o| 1.0 - o.abs());
    let wsum: f64 = w.iter().sum::<f64>().powi(2);
    for j in 0..k.height {
        for i in 0..k.width {
            let mut acc = 0.0;
            for (sy, wy) in offs.iter().zip(&w) {
                for (sx, wx) in offs.iter().zip(&w) {
                    let q = k.to_focal(PixelPoint {
                        u: i as f64 + 0.5 + sx,
                        v: j as f64 + 0.5 + sy,
                    });
                    let p = match motion {
                        Some(m) => m.inverse(q)?,
                        None => q,
                    };
                    let u = view.centre.u + view.src_per_focal * p.x;
                    let v = view.centre.v + view.src_per_focal * p.y;
                    acc += wx * wy * bicubic(src, u, v);
                }
            }
            out.data[j * k.width + i] = (acc / wsum).round().clamp(0.0, 255.0) as f32;
        }
    }
    Some(())
}
