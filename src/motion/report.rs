//! `dynservo estimate`: the estimators on a user's own pair of frames.

use crate::camera::Intrinsics;
use crate::image::GrayImage;
use crate::motion::io::{read_gray, InputError};
use crate::motion::{Estimator, EstimatorConfig, Method};
use crate::observation::{Degeneracy, PanTilt};
use std::fmt;
use std::path::Path;

/// What `dynservo estimate` prints (`--json`: this object, keys as named).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct EstimateReport {
    /// Sign-count FOE `[x, y]` in focal units (null when degenerate).
    pub foe: Option<[f64; 2]>,
    /// `[a1, …, a6]`, focal units per frame (null for `--method foe` or when
    /// degenerate).
    pub affine: Option<[f64; 6]>,
    /// `1/τc = (a2 + a6)/2` per frame (Eq. 17), null without affine.
    pub inv_tau: Option<f64>,
    /// Samples used by the chosen method.
    pub pixels_used: usize,
    /// `"ok"` or a [`crate::observation::Degeneracy::code`] of a numerical
    /// outcome on valid frames (never `bad_input`: bad frames are errors).
    pub status: String,
    /// Condition number of the normal equations (affine methods).
    pub condition: Option<f64>,
    /// Whether the FOE lies outside the image (only its direction is known).
    pub foe_outside: Option<bool>,
    /// The method used (`foe`, `affine`, `robust`).
    pub method: Method,
    /// Human-readable explanation of a non-ok status.
    pub message: Option<String>,
}

impl fmt::Display for EstimateReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "method:      {}", self.method.name())?;
        writeln!(f, "status:      {}", self.status)?;
        if let Some(m) = &self.message {
            writeln!(f, "reason:      {m}")?;
        }
        match self.foe {
            Some([x, y]) => {
                let out = if self.foe_outside == Some(true) {
                    " (outside: direction only)"
                } else {
                    ""
                };
                writeln!(f, "FOE:         ({x:+.5}, {y:+.5}) focal units{out}")?
            }
            None => writeln!(f, "FOE:         -")?,
        }
        match self.affine {
            Some(a) => {
                writeln!(
                    f,
                    "a1..a6:      {:+.4e} {:+.4e} {:+.4e} {:+.4e} {:+.4e} {:+.4e} (per frame)",
                    a[0], a[1], a[2], a[3], a[4], a[5]
                )?;
            }
            None => writeln!(f, "a1..a6:      -")?,
        }
        match self.inv_tau {
            Some(v) => writeln!(f, "1/tau_c:     {v:+.4e} per frame")?,
            None => writeln!(f, "1/tau_c:     -")?,
        }
        writeln!(f, "pixels used: {}", self.pixels_used)?;
        match self.condition {
            Some(c) => write!(f, "condition:   {c:.3e}"),
            None => write!(f, "condition:   -"),
        }
    }
}

/// Smallest width and height of a frame that the estimator accepts with
/// configuration `cfg`: its 5 × 5 smoothing stencil and its `cell × cell`
/// derivative cell must fit (the check [`Estimator::estimate`] makes; frames
/// below it are bad input, never a status).
pub fn min_frame_side(cfg: &EstimatorConfig) -> usize {
    cfg.cell.max(5)
}

/// Reads two frames (PNG/PGM/PPM, gray or colour) for the estimator with
/// configuration `cfg` and checks that they can form a pair: each readable
/// and decodable, at least [`min_frame_side`] pixels on each side, and of the
/// same size. Every failure is an [`InputError`] naming the file (both files
/// when their sizes differ).
pub fn read_pair(
    p0: &Path,
    p1: &Path,
    cfg: &EstimatorConfig,
) -> Result<(GrayImage, GrayImage), InputError> {
    let f0 = read_gray(p0)?;
    let f1 = read_gray(p1)?;
    check_frames((p0, &f0), (p1, &f1), cfg)?;
    Ok((f0, f1))
}

/// The checks [`read_pair`] makes on two decoded frames (read from `p0`,
/// `p1`, named in the errors): each at least [`min_frame_side`] pixels on
/// each side, and both of the same size.
pub fn check_frames(
    (p0, f0): (&Path, &GrayImage),
    (p1, f1): (&Path, &GrayImage),
    cfg: &EstimatorConfig,
) -> Result<(), InputError> {
    let min = min_frame_side(cfg);
    for (p, f) in [(p0, f0), (p1, f1)] {
        if f.width < min || f.height < min {
            return Err(InputError::new(
                p,
                format!(
                    "image is {}×{}, too small for the estimator (minimum {min}×{min} pixels)",
                    f.width, f.height
                ),
            ));
        }
    }
    if (f0.width, f0.height) != (f1.width, f1.height) {
        return Err(InputError::new(
            p1,
            format!(
                "size {}×{} differs from {} ({}×{}): the frames of a pair must have the same size",
                f1.width,
                f1.height,
                p0.display(),
                f0.width,
                f0.height
            ),
        ));
    }
    Ok(())
}

/// Reads two frames (PNG/PGM/PPM, gray or colour) and estimates with the
/// default configuration and `method`, one frame per time unit. Without
/// intrinsics the principal point is the image centre and the horizontal
/// field of view 35°. Bad input (unreadable or undecodable files, frames
/// smaller than `min_frame_side`, mismatched sizes, intrinsics that are
/// invalid or of another size) is an [`InputError`] naming the file; a
/// numerical outcome on valid frames (no texture, ill-conditioned, FOE at
/// infinity, …) is reported in `status`.
pub fn estimate_files(
    p0: &Path,
    p1: &Path,
    intrinsics: Option<Intrinsics>,
    method: Method,
) -> Result<EstimateReport, InputError> {
    let cfg = EstimatorConfig {
        method,
        ..EstimatorConfig::default()
    };
    let (f0, f1) = read_pair(p0, p1, &cfg)?;
    estimate_frames((p0, &f0), (p1, &f1), intrinsics, &cfg)
}

/// Estimates on a pair of frames read by [`read_pair`] from the files
/// `p0`, `p1` (used in messages) with configuration `cfg`, one frame per time
/// unit; see [`estimate_files`] for what is an error and what a status.
pub fn estimate_frames(
    (p0, f0): (&Path, &GrayImage),
    (p1, f1): (&Path, &GrayImage),
    intrinsics: Option<Intrinsics>,
    cfg: &EstimatorConfig,
) -> Result<EstimateReport, InputError> {
    let cam = match intrinsics {
        Some(k) => {
            if (k.width, k.height) != (f0.width, f0.height) {
                return Err(InputError::new(
                    p0,
                    format!(
                        "image is {}×{} but the intrinsics are for {}×{}",
                        f0.width, f0.height, k.width, k.height
                    ),
                ));
            }
            k
        }
        None => Intrinsics::from_hfov(f0.width, f0.height, 35f64.to_radians())
            .map_err(|e| InputError::new(p0, e.to_string()))?,
    };
    let mut est = Estimator::new(cam, cfg.clone())
        .map_err(|e| InputError::new(p0, format!("cannot estimate on this image: {e}")))?;
    let mut rep = EstimateReport {
        foe: None,
        affine: None,
        inv_tau: None,
        pixels_used: 0,
        status: "ok".into(),
        condition: None,
        foe_outside: None,
        method: cfg.method,
        message: None,
    };
    match est.estimate(f0, f1, 1.0, PanTilt::ZERO) {
        Ok(e) => {
            rep.foe = e.foe.map(|f| [f.foe.x, f.foe.y]);
            rep.foe_outside = e.foe.map(|f| f.outside);
            rep.affine = e.affine.map(|a| a.0);
            rep.inv_tau = e.affine.map(|a| a.inv_tau());
            rep.pixels_used = e.pixels_used;
            rep.condition = e.condition;
        }
        // The frames were checked by `read_pair`; should the estimator still
        // find them unusable, that is bad input, not a numerical outcome.
        Err(Degeneracy::BadInput { reason }) => {
            return Err(InputError::new(
                p0,
                format!("with {}: {reason}", p1.display()),
            ))
        }
        Err(d) => {
            if let Degeneracy::NoTexture { pixels_used } = d {
                rep.pixels_used = pixels_used;
            }
            if let Degeneracy::IllConditioned { condition } = d {
                rep.condition = Some(condition);
            }
            rep.status = d.code().to_string();
            rep.message = Some(d.to_string());
        }
    }
    Ok(rep)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::motion::io::write_png_gray;
    use crate::motion::synth::{affine_pair, PairOptions, Texture};
    use crate::observation::AffineParams;

    #[test]
    fn estimate_files_reports_json_keys_and_errors() {
        let cam = Intrinsics::from_hfov(96, 64, 35f64.to_radians()).unwrap();
        let a = AffineParams([0.002, 0.0, 0.0, -0.001, 0.0, 0.0]);
        let opt = PairOptions {
            quantize: true,
            ..Default::default()
        };
        let (f0, f1) = affine_pair(&cam, &Texture::standard(5), &a, &opt).unwrap();
        let dir = std::env::temp_dir();
        let (p0, p1) = (
            dir.join(format!("dynservo-est-{}-0.png", std::process::id())),
            dir.join(format!("dynservo-est-{}-1.png", std::process::id())),
        );
        write_png_gray(&p0, &f0).unwrap();
        write_png_gray(&p1, &f1).unwrap();
        let r = estimate_files(&p0, &p1, None, Method::Affine).unwrap();
        assert_eq!(r.status, "ok");
        let af = r.affine.unwrap();
        assert!(
            (af[0] - 0.002).abs() < 0.0005 && (af[3] + 0.001).abs() < 0.0005,
            "{af:?}"
        );
        let json = serde_json::to_value(&r).unwrap();
        for key in [
            "foe",
            "affine",
            "inv_tau",
            "pixels_used",
            "status",
            "condition",
        ] {
            assert!(json.get(key).is_some(), "missing {key}");
        }
        assert!(r.to_string().contains("pixels used"));
        let rf = estimate_files(&p0, &p1, None, Method::Foe).unwrap();
        assert!(rf.foe.is_some() && rf.affine.is_none());
        // Mismatched sizes and a missing file name the file.
        let small = crate::image::GrayImage::new(10, 10);
        write_png_gray(&p1, &small).unwrap();
        let e = estimate_files(&p0, &p1, None, Method::Affine).unwrap_err();
        assert!(e.path == p1 && e.message.contains("differs"), "{e}");
        let e = estimate_files(Path::new("/no/such.pgm"), &p1, None, Method::Affine).unwrap_err();
        assert!(e.to_string().contains("/no/such.pgm"));
        std::fs::remove_file(&p0).ok();
        std::fs::remove_file(&p1).ok();
    }

    fn tmp(name: &str) -> std::path::PathBuf {
        std::env::temp_dir().join(format!("dynservo-est-{}-{name}", std::process::id()))
    }

    #[test]
    fn frames_below_the_minimum_are_bad_input_naming_the_file() {
        let cfg = EstimatorConfig::default();
        let min = min_frame_side(&cfg);
        assert_eq!(min, 5);
        let (p0, p1) = (tmp("small0.png"), tmp("small1.png"));
        for (w, h) in [(1, 1), (min - 1, 40), (40, min - 1)] {
            let img = crate::image::GrayImage::new(w, h);
            write_png_gray(&p0, &img).unwrap();
            write_png_gray(&p1, &img).unwrap();
            let e = estimate_files(&p0, &p1, None, Method::Affine).unwrap_err();
            assert_eq!(e.path, p0, "{e}");
            assert!(
                e.message.contains("too small") && e.message.contains("minimum 5×5"),
                "{e}"
            );
        }
        // Only the second frame too small: that file is named.
        write_png_gray(&p0, &crate::image::GrayImage::new(16, 16)).unwrap();
        write_png_gray(&p1, &crate::image::GrayImage::new(2, 2)).unwrap();
        let e = estimate_files(&p0, &p1, None, Method::Affine).unwrap_err();
        assert_eq!(e.path, p1, "{e}");
        // At the minimum the estimator runs: a uniform pair is a numerical
        // outcome (no texture), never bad input, for every method.
        let img = crate::image::GrayImage::new(min, min);
        write_png_gray(&p0, &img).unwrap();
        write_png_gray(&p1, &img).unwrap();
        for m in [Method::Foe, Method::Affine, Method::Robust] {
            let r = estimate_files(&p0, &p1, None, m).unwrap();
            assert_eq!(r.status, "no_texture", "{m:?}: {r:?}");
            assert!(r.message.is_some());
        }
        std::fs::remove_file(&p0).ok();
        std::fs::remove_file(&p1).ok();
    }

    #[test]
    fn undecodable_files_and_foreign_intrinsics_are_bad_input() {
        let (p0, p1) = (tmp("bad0.png"), tmp("bad1.pgm"));
        write_png_gray(&p0, &crate::image::GrayImage::new(16, 12)).unwrap();
        std::fs::write(&p1, b"P5 16 12 255\n\x00").unwrap();
        let e = estimate_files(&p0, &p1, None, Method::Affine).unwrap_err();
        assert!(e.path == p1 && e.message.contains("truncated"), "{e}");
        std::fs::write(&p1, b"not an image").unwrap();
        let e = estimate_files(&p0, &p1, None, Method::Affine).unwrap_err();
        assert!(e.path == p1 && e.message.contains("unsupported"), "{e}");
        write_png_gray(&p1, &crate::image::GrayImage::new(16, 12)).unwrap();
        let k = Intrinsics::from_hfov(32, 24, 0.6).unwrap();
        let e = estimate_files(&p0, &p1, Some(k), Method::Affine).unwrap_err();
        assert!(e.path == p0 && e.message.contains("intrinsics"), "{e}");
        std::fs::remove_file(&p0).ok();
        std::fs::remove_file(&p1).ok();
    }
}
