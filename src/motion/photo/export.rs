//! Exporting the photo test set (`dynservo photos --out DIR`): every pair as
//! two 8-bit gray PNGs and one `truth.json` with the intrinsics, the true
//! `a1 … a6`, the motion as a pixel homography and the robust estimator's
//! answer, so that other estimators (`benches/ecc_compare.py`, OpenCV's
//! `findTransformECC`) run on exactly the same pairs.

use super::{accuracy, Accuracy, PhotoPair};
use crate::motion::io::write_png_gray;
use crate::motion::{Estimator, EstimatorConfig, Method, MotionModel};
use crate::observation::{AffineParams, Degeneracy, PanTilt};
use std::path::Path;

/// The robust estimator as the photo test set runs it: the default
/// `[estimator]` with `method = "robust"`, and `model = "quadratic"` on the
/// homography pairs (the planar model whose `a1 … a6` are the first-order
/// part that the truth is; the affine model absorbs the quadratic terms).
#[derive(Debug, Clone)]
pub struct PhotoEvaluator {
    affine: Estimator,
    quadratic: Estimator,
}

/// The robust estimator's answer on one pair.
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluated {
    /// The model fitted.
    pub model: MotionModel,
    /// `a1 … a6` per frame, or the typed outcome.
    pub params: Result<AffineParams, Degeneracy>,
    /// Accuracy against the truth (when there is an estimate).
    pub accuracy: Option<Accuracy>,
    /// The sign-count FOE's direction error, degrees (when it has one and
    /// the true FOE exists).
    pub sign_count_foe_deg: Option<f64>,
    /// The predicted standard deviation of the flow, pixels.
    pub flow_sd_px: Option<f64>,
}

impl PhotoEvaluator {
    /// Evaluators for camera `k` with the default robust configuration
    /// changed by `tweak`.
    pub fn new(
        k: crate::camera::Intrinsics,
        tweak: impl Fn(&mut EstimatorConfig),
    ) -> Result<Self, String> {
        let mut cfg = EstimatorConfig {
            method: Method::Robust,
            ..EstimatorConfig::default()
        };
        tweak(&mut cfg);
        let quad = EstimatorConfig {
            model: MotionModel::Quadratic,
            ..cfg.clone()
        };
        Ok(Self {
            affine: Estimator::new(k, cfg).map_err(|e| e.to_string())?,
            quadratic: Estimator::new(k, quad).map_err(|e| e.to_string())?,
        })
    }

    /// Runs the robust estimator on `p` (one frame interval).
    pub fn evaluate(&mut self, p: &PhotoPair) -> Evaluated {
        let (est, model) = if p.motion.is_homography() {
            (&mut self.quadratic, MotionModel::Quadratic)
        } else {
            (&mut self.affine, MotionModel::Affine)
        };
        let r = est.estimate(&p.f0, &p.f1, 1.0, PanTilt::ZERO);
        let true_foe = super::affine_foe(&p.truth);
        let sc = r.as_ref().ok().and_then(|e| e.foe);
        let params = r.and_then(|e| {
            e.affine.ok_or(Degeneracy::NonFinite {
                what: "affine parameters",
            })
        });
        Evaluated {
            model,
            accuracy: params.as_ref().ok().map(|a| accuracy(a, &p.truth)),
            params,
            sign_count_foe_deg: match (sc, true_foe) {
                (Some(f), Some(t)) => Some(super::direction_error_deg(f.foe, t)),
                _ => None,
            },
            flow_sd_px: est.robust_flow_sd_px(),
        }
    }
}

/// A file-name-safe form of a pair's name.
pub fn file_stem(p: &PhotoPair) -> String {
    p.name()
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

fn json_num(v: f64) -> serde_json::Value {
    serde_json::Number::from_f64(v).map_or(serde_json::Value::Null, serde_json::Value::Number)
}

/// Writes the pairs of `sets` (one list per image size) under `dir`
/// (`WxH/STEM_0.png`, `WxH/STEM_1.png`, `truth.json`); the robust
/// estimator's answers are evaluated and stored alongside. Returns them in
/// pair order.
pub fn export_set(dir: &Path, sets: &[Vec<PhotoPair>]) -> Result<Vec<Evaluated>, String> {
    let mut pairs = Vec::new();
    let mut out = Vec::new();
    for set in sets {
        let Some(first) = set.first() else { continue };
        let k = first.cam;
        let sub = format!("{}x{}", k.width, k.height);
        std::fs::create_dir_all(dir.join(&sub))
            .map_err(|e| format!("{}: cannot create: {e}", dir.join(&sub).display()))?;
        let mut ev = PhotoEvaluator::new(k, |_| {})?;
        for p in set {
            let stem = file_stem(p);
            let files = [format!("{sub}/{stem}_0.png"), format!("{sub}/{stem}_1.png")];
            for (f, img) in files.iter().zip([&p.f0, &p.f1]) {
                write_png_gray(&dir.join(f), img).map_err(|e| e.to_string())?;
            }
            let e = ev.evaluate(p);
            let (est, degeneracy) = match &e.params {
                Ok(a) => (a.0.map(json_num).to_vec(), None),
                Err(d) => (Vec::new(), Some(d.code())),
            };
            pairs.push(serde_json::json!({
                "name": p.name(),
                "photo": p.photo,
                "motion": p.motion_name,
                "homography_motion": p.motion.is_homography(),
                "width": k.width,
                "height": k.height,
                "fx": k.fx, "fy": k.fy, "cx": k.cx, "cy": k.cy,
                "frame0": files[0],
                "frame1": files[1],
                "truth": p.truth.0.to_vec(),
                "pixel_homography": p.motion.pixel_homography(&k).to_vec(),
                "robust": {
                    "model": if e.model == MotionModel::Quadratic { "quadratic" } else { "affine" },
                    "params": est,
                    "degeneracy": degeneracy,
                    "flow_sd_px": e.flow_sd_px.map(json_num),
                },
            }));
            out.push(e);
        }
    }
    let doc = serde_json::json!({
        "about": "dynservo photo test set: frame1(M(p)) = frame0(p); truth = a1..a6 of Eq. 11 \
                  (focal units per frame, centred on the principal point; for a homography \
                  its first-order part there); pixel_homography maps frame-0 pixel positions \
                  (pixel centres at i + 0.5) to frame 1",
        "pairs": pairs,
    });
    let text = serde_json::to_string_pretty(&doc).map_err(|e| e.to_string())?;
    std::fs::write(dir.join("truth.json"), text)
        .map_err(|e| format!("{}: cannot write: {e}", dir.join("truth.json").display()))?;
    Ok(out)
}
