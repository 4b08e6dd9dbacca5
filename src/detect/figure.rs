//! The off-axis detection figure (docs/figures/detect-offaxis.png): the
//! rendered floor pair with the translation tilted off the optical axis,
//! detected once with the FOE assumed at the image centre (left) and once
//! against the estimated FOE (right). Each panel is the second frame
//! darkened, the pixels labelled moving in white (as Fig. 16 shades them),
//! the outline of the true box mask in mid-gray, a square around the true
//! FOE and a cross (white on black) at the FOE the detector used.

use crate::detect::sweep::{default_scene_renderer, render_pair, PairSpec};
use crate::detect::{Background, DetectionConfig, Detector};
use crate::image::GrayImage;
use crate::motion::{Estimator, EstimatorConfig};
use crate::observation::PanTilt;

/// Gap between the two panels, pixels (before scaling).
const GAP: usize = 4;

/// The two-panel figure at `tilt_deg` (see the module documentation),
/// each pixel repeated `scale × scale` times.
pub fn offaxis_figure(
    tilt_deg: f64,
    cfg: &DetectionConfig,
    est: &EstimatorConfig,
    scale: usize,
) -> Result<GrayImage, String> {
    let (scene, mut r) = default_scene_renderer()?;
    let k = *r.intrinsics();
    let spec = PairSpec {
        tilt_deg,
        ..Default::default()
    };
    let p = render_pair(&mut r, &scene, &spec).map_err(|e| e.to_string())?;
    let mut estimator = Estimator::new(k, est.clone()).map_err(|e| e.to_string())?;
    let mut det = Detector::new(k, cfg.clone()).map_err(|e| e.to_string())?;
    let e = estimator
        .estimate(&p.f0, &p.f1, spec.frame_interval, PanTilt::ZERO)
        .map_err(|e| e.to_string())?;
    let estimated = Background::from_estimate(&e, est.method, PanTilt::ZERO, cfg.foe.max_distance)
        .map_err(|e| e.to_string())?;
    let (w, h) = (k.width, k.height);
    let mut out = GrayImage::new(2 * w + GAP, h);
    out.data.iter_mut().for_each(|v| *v = 255.0);
    let truth = k.to_pixel(crate::camera::FocalPoint::new(
        tilt_deg.to_radians().tan(),
        0.0,
    ));
    for (panel, bg) in [Background::CENTRE, estimated].iter().enumerate() {
        let s = det
            .detect_background(estimator.derivatives(), spec.frame_interval, bg)
            .map_err(|e| e.to_string())?;
        let x0 = panel * (w + GAP);
        for v in 0..h {
            for u in 0..w {
                let i = v * w + u;
                let gt = p.gt_mask[i] != 0;
                let edge = gt
                    && [(0, 1), (2, 1), (1, 0), (1, 2)].iter().any(|&(du, dv)| {
                        let (uu, vv) = ((u + du).wrapping_sub(1), (v + dv).wrapping_sub(1));
                        uu >= w || vv >= h || p.gt_mask[vv * w + uu] == 0
                    });
                let g = if det.labels()[i] == 1 {
                    255.0
                } else if edge {
                    140.0
                } else {
                    p.f1.data[i] * 0.45
                };
                out.set(x0 + u, v, g);
            }
        }
        let used = k.to_pixel(crate::camera::FocalPoint::new(s.foe[0], s.foe[1]));
        square(&mut out, x0, w, truth.u, truth.v, 7);
        cross(&mut out, x0, w, used.u, used.v, 255.0, 5);
    }
    let s = scale.max(1);
    let mut big = GrayImage::new(out.width * s, out.height * s);
    for v in 0..big.height {
        for u in 0..big.width {
            big.set(u, v, out.get(u / s, v / s));
        }
    }
    Ok(big)
}

/// Draws a `+` of half-size `r` at `(u, v)` (pixels of a panel starting at
/// column `x0`, `w` wide): three pixels wide in black with a one-pixel
/// core in `g`, so that it shows on any background; clipped to the panel.
fn cross(img: &mut GrayImage, x0: usize, w: usize, u: f64, v: f64, g: f32, r: i64) {
    let (cu, cv) = (u.floor() as i64, v.floor() as i64);
    let mut put = |pu: i64, pv: i64, val: f32| {
        if pu >= 0 && (pu as usize) < w && pv >= 0 && (pv as usize) < img.height {
            img.set(x0 + pu as usize, pv as usize, val);
        }
    };
    for d in -r - 1..=r + 1 {
        for t in -1..=1 {
            put(cu + d, cv + t, 0.0);
            put(cu + t, cv + d, 0.0);
        }
    }
    for d in -r..=r {
        put(cu + d, cv, g);
        put(cu, cv + d, g);
    }
}

/// Draws the outline of a square of half-side `r` at `(u, v)`, two pixels
/// wide (black inside, white outside), clipped to the panel.
fn square(img: &mut GrayImage, x0: usize, w: usize, u: f64, v: f64, r: i64) {
    let (cu, cv) = (u.floor() as i64, v.floor() as i64);
    let mut put = |pu: i64, pv: i64, val: f32| {
        if pu >= 0 && (pu as usize) < w && pv >= 0 && (pv as usize) < img.height {
            img.set(x0 + pu as usize, pv as usize, val);
        }
    };
    for (rr, val) in [(r + 1, 255.0), (r, 0.0)] {
        for d in -rr..=rr {
            put(cu + d, cv - rr, val);
            put(cu + d, cv + rr, val);
            put(cu - rr, cv + d, val);
            put(cu + rr, cv + d, val);
        }
    }
}
