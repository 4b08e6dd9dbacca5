//! `dynservo estimate`: the estimators on a user's own pair of frames.

use crate::camera::Intrinsics;
use crate::motion::io::{read_gray, InputError};
use crate::motion::{Estimator, EstimatorConfig, Method};
use crate::observation::PanTilt;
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
    /// `"ok"` or a [`crate::observation::Degeneracy::code`].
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
        writeln!(f, "method:      {:?}", self.method)?;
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

/// Reads two frames (PNG/PGM/PPM, gray or colour) and estimates with the
/// default configuration and `method`, one frame per time unit. Without
/// intrinsics the principal point is the image centre and the horizontal
/// field of view 35°. File problems (unreadable, unsupported, mismatched
/// sizes, intrinsics of another size) are [`InputError`]s naming the file;
/// numerical degeneracies are reported in `status`.
pub fn estimate_files(
    p0: &Path,
    p1: &Path,
    intrinsics: Option<Intrinsics>,
    method: Method,
) -> Result<EstimateReport, InputError> {
    let f0 = read_gray(p0)?;
    let f1 = read_gray(p1)?;
    if (f0.width, f0.height) != (f1.width, f1.height) {
        return Err(InputError::new(
            p1,
            format!(
                "size {}×{} differs from {} ({}×{})",
                f1.width,
                f1.height,
                p0.display(),
                f0.width,
                f0.height
            ),
        ));
    }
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
    let cfg = EstimatorConfig {
        method,
        ..EstimatorConfig::default()
    };
    let mut est = Estimator::new(cam, cfg).map_err(|e| InputError::new(p0, e.to_string()))?;
    let mut rep = EstimateReport {
        foe: None,
        affine: None,
        inv_tau: None,
        pixels_used: 0,
        status: "ok".into(),
        condition: None,
        foe_outside: None,
        method,
        message: None,
    };
    match est.estimate(&f0, &f1, 1.0, PanTilt::ZERO) {
        Ok(e) => {
            rep.foe = e.foe.map(|f| [f.foe.x, f.foe.y]);
            rep.foe_outside = e.foe.map(|f| f.outside);
            rep.affine = e.affine.map(|a| a.0);
            rep.inv_tau = e.affine.map(|a| a.inv_tau());
            rep.pixels_used = e.pixels_used;
            rep.condition = e.condition;
        }
        Err(d) => {
            if let crate::observation::Degeneracy::NoTexture { pixels_used } = d {
                rep.pixels_used = pixels_used;
            }
            if let crate::observation::Degeneracy::IllConditioned { condition } = d {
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
}
