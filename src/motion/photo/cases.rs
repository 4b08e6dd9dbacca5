//! The photo test set: motions given in output pixels (translations ≤ 2 px,
//! divergences ≤ 2%, FOEs outside the image), every bundled photograph
//! under each, at any image size.

use super::{photo, render_photo, PhotoView, PlanarMotion, PHOTOS};
use crate::camera::Intrinsics;
use crate::image::GrayImage;
use crate::observation::AffineParams;

/// One motion of the test set, given in output pixels so that it means the
/// same at every image size.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionSpec {
    /// Short name.
    pub name: &'static str,
    /// Flow at the principal point `(a1, a4)`, output pixels per frame.
    pub translation_px: (f64, f64),
    /// `a2, a3, a5, a6` (per frame; divergence `a2 + a6`).
    pub linear: [f64; 4],
    /// Projective row `g` of a homography (`[0, 0]`: affine).
    pub g: [f64; 2],
}

impl MotionSpec {
    /// A camera translating towards a fronto-parallel plane with its FOE at
    /// `foe` (focal units) and the flow at the principal point `px` pixels
    /// long on a camera of focal length `f0` pixels: `a2 = a6 = W/Z`,
    /// `(a1, a4) = −W/Z · foe`.
    pub fn towards_foe(name: &'static str, foe: (f64, f64), px: f64, f0: f64) -> Self {
        let w = px / (f0 * foe.0.hypot(foe.1));
        Self {
            name,
            translation_px: (-w * foe.0 * f0, -w * foe.1 * f0),
            linear: [w, 0.0, 0.0, w],
            g: [0.0, 0.0],
        }
    }

    /// The planar motion on a camera of focal length `f0` pixels.
    pub fn motion(&self, f0: f64) -> PlanarMotion {
        let [a2, a3, a5, a6] = self.linear;
        PlanarMotion {
            affine: AffineParams([
                self.translation_px.0 / f0,
                a2,
                a3,
                self.translation_px.1 / f0,
                a5,
                a6,
            ]),
            g: self.g,
        }
    }
}

/// The motions of the test set for a camera of focal length `f0` pixels
/// (translations in its pixels): every one has `|a1|, |a4|` of at least
/// 0.5 px, translations ≤ 2 px, divergences ≤ 2%; the last three have their
/// FOE outside the image.
pub fn motion_specs(f0: f64) -> Vec<MotionSpec> {
    vec![
        MotionSpec {
            name: "shift-diverge",
            translation_px: (1.5, -1.0),
            linear: [0.01, 0.0, 0.0, 0.01],
            g: [0.0, 0.0],
        },
        MotionSpec {
            name: "rotate-shear",
            translation_px: (-1.0, 0.6),
            linear: [0.004, -0.012, 0.008, -0.002],
            g: [0.0, 0.0],
        },
        MotionSpec {
            name: "zoom-2pct",
            translation_px: (0.6, 0.8),
            linear: [0.02, 0.0, 0.0, 0.02],
            g: [0.0, 0.0],
        },
        MotionSpec {
            name: "homography",
            translation_px: (1.2, 0.9),
            linear: [0.012, 0.003, -0.002, 0.008],
            g: [0.02, -0.015],
        },
        MotionSpec::towards_foe("foe(-0.3,-0.7)", (-0.3, -0.7), 2.0, f0),
        MotionSpec::towards_foe("foe(0.8,0.3)", (0.8, 0.3), 1.8, f0),
        MotionSpec::towards_foe("foe(0.5,-0.45)", (0.5, -0.45), 1.8, f0),
    ]
}

/// One pair of the test set.
#[derive(Debug, Clone)]
pub struct PhotoPair {
    /// The photograph's name.
    pub photo: &'static str,
    /// The motion's name.
    pub motion_name: &'static str,
    /// The camera.
    pub cam: Intrinsics,
    /// The motion (focal units per frame).
    pub motion: PlanarMotion,
    /// The ground truth `a1 … a6` ([`PlanarMotion::first_order`]).
    pub truth: AffineParams,
    /// Frame 0.
    pub f0: GrayImage,
    /// Frame 1.
    pub f1: GrayImage,
}

impl PhotoPair {
    /// `photo/motion`, the pair's name.
    pub fn name(&self) -> String {
        format!("{}/{}", self.photo, self.motion_name)
    }
}

/// The camera of the test set at `width × height`: the project's 35°
/// horizontal field of view (the report's camera at 182 × 128).
pub fn test_camera(width: usize, height: usize) -> Result<Intrinsics, String> {
    Intrinsics::from_hfov(width, height, 35f64.to_radians()).map_err(|e| e.to_string())
}

/// Renders one pair of photograph `name` under `spec` for camera `k`.
pub fn photo_pair(
    name: &'static str,
    src: &GrayImage,
    spec: &MotionSpec,
    k: &Intrinsics,
) -> Result<PhotoPair, String> {
    let motion = spec.motion(k.fx);
    // Margin: the footprint, the motion at the corners (≤ 5 px at 320 × 240).
    let view = PhotoView::fit(src, k, 8.0);
    let (mut a, mut b) = (GrayImage::default(), GrayImage::default());
    render_photo(src, k, &view, None, &mut a).ok_or("singular view")?;
    render_photo(src, k, &view, Some(&motion), &mut b)
        .ok_or_else(|| format!("motion {} is singular", spec.name))?;
    Ok(PhotoPair {
        photo: name,
        motion_name: spec.name,
        cam: *k,
        motion,
        truth: motion.first_order(),
        f0: a,
        f1: b,
    })
}

/// The whole test set at `width × height`: every bundled photograph under
/// every motion of [`motion_specs`].
pub fn photo_test_set(width: usize, height: usize) -> Result<Vec<PhotoPair>, String> {
    let k = test_camera(width, height)?;
    let mut out = Vec::new();
    for (name, _) in PHOTOS {
        let src = photo(name)?;
        for spec in motion_specs(k.fx) {
            out.push(photo_pair(name, &src, &spec, &k)?);
        }
    }
    Ok(out)
}

/// A crop `w × h` at column `i0`, row `j0` of `src` (clamped to it).
pub fn crop(src: &GrayImage, i0: usize, j0: usize, w: usize, h: usize) -> GrayImage {
    let (i0, j0) = (i0.min(src.width - 1), j0.min(src.height - 1));
    let (w, h) = (w.min(src.width - i0), h.min(src.height - j0));
    let mut out = GrayImage::new(w, h);
    for j in 0..h {
        out.data[j * w..(j + 1) * w].copy_from_slice(&src.row(j0 + j)[i0..i0 + w]);
    }
    out
}

/// The nearly textureless sky of the `camera` photograph (its top-right
/// 120 × 84 source pixels: sky and the tips of two distant buildings), seen
/// by `k` under `spec`: today's robust estimate there is confidently wrong
/// (`a2 … a6` 16–37% off) unless its uncertainty is checked.
pub fn sky_pair(spec: &MotionSpec, k: &Intrinsics) -> Result<PhotoPair, String> {
    let sky = crop(&photo("camera")?, 280, 0, 120, 84);
    photo_pair("camera-sky", &sky, spec, k)
}
