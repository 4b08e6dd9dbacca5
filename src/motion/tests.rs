//! Accuracy, robustness and bad-input tests of the whole estimator on
//! synthetic pairs (182×128, the report's camera, displacements ≤ 1 px,
//! Gaussian noise σ = 1 gray level), plus an ignored timing run.

use super::synth::{affine_pair, translation_motion, MovingSquare, PairOptions, Texture};
use super::*;
use crate::camera::{FocalPoint, PixelPoint};

fn cam() -> Intrinsics {
    Intrinsics::report_default()
}

fn noisy(seed: u64) -> PairOptions {
    PairOptions {
        noise_sigma: 1.0,
        noise_seed: seed,
        square: None,
        quantize: false,
    }
}

fn estimator(method: Method) -> Estimator {
    Estimator::new(
        cam(),
        EstimatorConfig {
            method,
            ..Default::default()
        },
    )
    .unwrap()
}

/// Largest displacement in pixels of a per-frame motion over the image corners.
fn max_disp_px(k: &Intrinsics, a: &AffineParams) -> f64 {
    let (x0, x1, y0, y1) = k.focal_bounds();
    [(x0, y0), (x1, y0), (x0, y1), (x1, y1)]
        .iter()
        .map(|&(x, y)| {
            let (u, v) = a.flow_at(FocalPoint::new(x, y));
            (k.fx * u).hypot(k.fy * v)
        })
        .fold(0.0, f64::max)
}

/// The motions of the accuracy tests (focal units per frame).
fn motions(k: &Intrinsics) -> Vec<AffineParams> {
    let f = k.fx;
    let m = vec![
        AffineParams([0.6 / f, 0.0, 0.0, -0.4 / f, 0.0, 0.0]),
        AffineParams([0.3 / f, 0.004, 0.0, 0.2 / f, 0.0, 0.004]),
        AffineParams([-0.5 / f, 0.002, 0.0015, 0.3 / f, -0.0015, 0.0025]),
        AffineParams([0.1 / f, -0.002, 0.003, -0.5 / f, 0.001, 0.001]),
    ];
    for a in &m {
        assert!(max_disp_px(k, a) <= 1.0, "test motion too large: {a:?}");
    }
    m
}

/// Errors normalised by the tolerances: ≤ 1 means within.
fn tolerance_ratio(est: &AffineParams, truth: &AffineParams) -> (f64, f64) {
    let t = truth.0;
    let e = est.0;
    let tol_t = 0.03 * t[0].hypot(t[3]) + 5e-5;
    let big = [t[1], t[2], t[4], t[5]]
        .iter()
        .fold(0.0f64, |m, v| m.max(v.abs()));
    let tol_l = 0.05 * big + 1e-4;
    let rt = [0, 3]
        .iter()
        .map(|&k| (e[k] - t[k]).abs() / tol_t)
        .fold(0.0, f64::max);
    let rl = [1, 2, 4, 5]
        .iter()
        .map(|&k| (e[k] - t[k]).abs() / tol_l)
        .fold(0.0, f64::max);
    (rt, rl)
}

fn affine_of(e: &Estimate) -> AffineParams {
    match e.observation {
        Observation::Affine(o) => o.params,
        _ => panic!("expected an affine observation"),
    }
}

#[test]
fn plain_least_squares_reaches_fifteen_percent_on_a1_a4() {
    let k = cam();
    let mut est = estimator(Method::Affine);
    let mut worst: f64 = 0.0;
    for (n, a) in motions(&k).iter().enumerate() {
        let (f0, f1) =
            affine_pair(&k, &Texture::standard(10 + n as u64), a, &noisy(n as u64)).unwrap();
        let e = est.estimate(&f0, &f1, 1.0, PanTilt::ZERO).unwrap();
        let p = affine_of(&e);
        let mag = a.a1().hypot(a.a4());
        for idx in [0, 3] {
            let rel = (p.0[idx] - a.0[idx]).abs() / mag;
            worst = worst.max(rel);
        }
        assert!(e.pixels_used > 5000, "pixels used {}", e.pixels_used);
        assert!(e.condition.unwrap() < 100.0, "condition {:?}", e.condition);
    }
    eprintln!("plain LS worst |Δa1|,|Δa4| / |(a1,a4)| = {worst:.4}");
    assert!(worst < 0.15, "plain LS error {worst}");
}

#[test]
fn robust_multiresolution_meets_the_tolerances() {
    let k = cam();
    let mut est = estimator(Method::Robust);
    for (n, a) in motions(&k).iter().enumerate() {
        let (f0, f1) = affine_pair(
            &k,
            &Texture::standard(20 + n as u64),
            a,
            &noisy(100 + n as u64),
        )
        .unwrap();
        let e = est.estimate(&f0, &f1, 1.0, PanTilt::ZERO).unwrap();
        let (rt, rl) = tolerance_ratio(&affine_of(&e), a);
        eprintln!("robust motion {n}: error/tolerance a1,a4 {rt:.3}, a2,a3,a5,a6 {rl:.3}");
        assert!(
            rt <= 1.0 && rl <= 1.0,
            "motion {n}: {rt} {rl} ({:?} vs {a:?})",
            affine_of(&e)
        );
        let w = est.inlier_weights().unwrap();
        assert_eq!(
            (w.width, w.height),
            (est.derivatives().width, est.derivatives().height)
        );
    }
}

#[test]
fn rates_divide_by_the_frame_interval() {
    let k = cam();
    let a = motions(&k)[1];
    let (f0, f1) = affine_pair(&k, &Texture::standard(3), &a, &noisy(3)).unwrap();
    let mut est = estimator(Method::Affine);
    let e1 = affine_of(&est.estimate(&f0, &f1, 1.0, PanTilt::ZERO).unwrap());
    let rot = PanTilt::new(0.01, -0.02);
    let e = est.estimate(&f0, &f1, 0.25, rot).unwrap();
    match e.observation {
        Observation::Affine(o) => {
            assert_eq!(o.rotation_during, rot);
            for kk in 0..6 {
                assert!((o.params.0[kk] - 4.0 * e1.0[kk]).abs() < 1e-9);
            }
        }
        _ => panic!(),
    }
}

/// A pair with a square covering 10% of the image moving on its own.
fn square_pair(k: &Intrinsics, a: &AffineParams, seed: u64) -> (GrayImage, GrayImage) {
    let side = (0.1 * (k.width * k.height) as f64).sqrt();
    let sq = MovingSquare {
        centre: PixelPoint {
            u: 0.62 * k.width as f64,
            v: 0.45 * k.height as f64,
        },
        side,
        displacement: (-1.0, 0.8),
        texture: Texture::standard(seed + 1000),
    };
    let opt = PairOptions {
        square: Some(sq),
        ..noisy(seed)
    };
    affine_pair(k, &Texture::standard(seed), a, &opt).unwrap()
}

#[test]
fn robust_ignores_an_independently_moving_square_and_plain_ls_does_not() {
    let k = cam();
    let mut robust = estimator(Method::Robust);
    let mut plain = estimator(Method::Affine);
    let mut plain_missed = 0;
    for (n, a) in motions(&k).iter().enumerate() {
        let (f0, f1) = square_pair(&k, a, 40 + n as u64);
        let er = robust.estimate(&f0, &f1, 1.0, PanTilt::ZERO).unwrap();
        let (rt, rl) = tolerance_ratio(&affine_of(&er), a);
        let ep = plain.estimate(&f0, &f1, 1.0, PanTilt::ZERO).unwrap();
        let (pt, pl) = tolerance_ratio(&affine_of(&ep), a);
        eprintln!("square motion {n}: robust {rt:.3} {rl:.3}, plain {pt:.3} {pl:.3}");
        assert!(
            rt <= 1.0 && rl <= 1.0,
            "robust missed with the square: {rt} {rl}"
        );
        if pt > 1.0 || pl > 1.0 {
            plain_missed += 1;
        }
        // The square is mostly rejected: mean weight inside it is low.
        let w = robust.inlier_weights().unwrap();
        let d = robust.derivatives();
        let (cu, cv, h) = (
            0.62 * k.width as f64,
            0.45 * k.height as f64,
            0.5 * (2329.6f64).sqrt() - 3.0,
        );
        let (mut s_in, mut n_in, mut s_out, mut n_out) = (0.0, 0, 0.0, 0);
        for j in 0..d.height {
            for i in 0..d.width {
                let p = d.position(i, j);
                let g = d.ix[j * d.width + i].hypot(d.iy[j * d.width + i]) as f64;
                if g <= 2.0 {
                    continue;
                }
                let wv = w.get(i, j) as f64;
                if (p.u - cu).abs() < h && (p.v - cv).abs() < h {
                    s_in += wv;
                    n_in += 1;
                } else if (p.u - cu).abs() > h + 6.0 || (p.v - cv).abs() > h + 6.0 {
                    s_out += wv;
                    n_out += 1;
                }
            }
        }
        let (m_in, m_out) = (s_in / n_in as f64, s_out / n_out.max(1) as f64);
        assert!(
            m_in < 0.4 && m_out > 0.7,
            "mean weights inside {m_in}, outside {m_out}"
        );
    }
    assert_eq!(
        plain_missed,
        motions(&k).len(),
        "plain LS should miss the tolerances on every motion"
    );
}

/// FOE test pair: translation towards a fronto-parallel plane with FOE `f`,
/// scaled so that the largest displacement is 0.9 px.
fn foe_pair(k: &Intrinsics, f: FocalPoint, seed: u64) -> (GrayImage, GrayImage) {
    let unit = translation_motion(f.x, f.y, 1.0);
    let s = 0.9 / max_disp_px(k, &unit);
    let a = translation_motion(s * f.x, s * f.y, s);
    affine_pair(k, &Texture::standard(seed), &a, &noisy(seed)).unwrap()
}

fn foe_of(e: &Estimate) -> FoeObservation {
    match e.observation {
        Observation::Foe(f) => f,
        _ => panic!("expected an FOE observation"),
    }
}

const INSIDE: [(f64, f64); 5] = [
    (0.25, 0.0),
    (-0.3, 0.2),
    (0.2, -0.3),
    (-0.15, -0.25),
    (0.35, 0.3),
];
/// Outside FOEs in units of the half image size: just outside to far.
const OUTSIDE: [(f64, f64); 6] = [
    (1.5, 0.0),
    (0.0, -2.0),
    (-0.9, 0.6),
    (0.8, 0.8),
    (4.0, 0.0),
    (-0.7, -1.2),
];

/// Results of a FOE configuration: centre error (RMS and worst over eight
/// textures), worst inside error (all fractions of the image width), whether
/// every inside FOE pointed the right way, worst outside angle (degrees) and
/// how many outside FOEs were flagged.
///
/// The centre error is a texture effect, not noise: a normal-flow sign
/// disagrees with the flow's with probability Φ/π (Appendix 1), and which
/// samples disagree depends on the texture's gradient layout; over eight
/// textures it ranges from 0.1% to 1.6% of the width.
fn foe_accuracy(cfg: FoeConfig) -> ((f64, f64), f64, bool, f64, usize) {
    let k = cam();
    let (w, h) = k.focal_size();
    let mut est = Estimator::new(
        k,
        EstimatorConfig {
            method: Method::Foe,
            foe: cfg,
            ..Default::default()
        },
    )
    .unwrap();
    let mut run = |truth: FocalPoint, seed: u64| {
        let (f0, f1) = foe_pair(&k, truth, seed);
        foe_of(&est.estimate(&f0, &f1, 1.0, PanTilt::ZERO).unwrap())
    };
    let errs: Vec<f64> = (1..=8)
        .map(|seed| run(FocalPoint::new(0.0, 0.0), seed).foe.norm() / w)
        .collect();
    let rms = (errs.iter().map(|e| e * e).sum::<f64>() / errs.len() as f64).sqrt();
    let centre = (rms, errs.iter().fold(0.0f64, |m, &e| m.max(e)));
    let (mut inside, mut right_way) = (0.0f64, true);
    for (n, &(fx, fy)) in INSIDE.iter().enumerate() {
        let truth = FocalPoint::new(fx * w, fy * h);
        let f = run(truth, 50 + n as u64);
        inside = inside.max((f.foe.x - truth.x).hypot(f.foe.y - truth.y) / w);
        right_way &= f.foe.x * truth.x + f.foe.y * truth.y > 0.0;
    }
    let (mut angle, mut flagged) = (0.0f64, 0);
    for (n, &(fx, fy)) in OUTSIDE.iter().enumerate() {
        let truth = FocalPoint::new(fx * w / 2.0, fy * h / 2.0);
        let f = run(truth, 70 + n as u64);
        let a = (f.foe.y.atan2(f.foe.x) - truth.y.atan2(truth.x)).abs();
        angle = angle.max(a.min(std::f64::consts::TAU - a).to_degrees());
        flagged += f.outside as usize;
    }
    (centre, inside, right_way, angle, flagged)
}

#[test]
fn sign_count_foe_default_meets_the_pinned_accuracy() {
    let (centre, inside, right_way, angle, flagged) = foe_accuracy(FoeConfig::default());
    eprintln!("FOE default: centre rms/max {:.4}/{:.4} W, inside {inside:.3} W, right way {right_way}, outside angle {angle:.1}°, flagged {flagged}/6", centre.0, centre.1);
    assert!(
        centre.0 < 0.01 && centre.1 < 0.02,
        "centre error {centre:?} of width"
    );
    assert!(right_way, "an inside FOE pointed the wrong way");
    assert!(inside < 0.25, "inside error {inside} of width");
    assert!(angle < 20.0, "outside direction off by {angle}°");
    // Pinned (measured 0 of 6): the sign fractions' bias towards ½
    // (Appendix 1) keeps them off the 3% border, so the default never
    // declares these outside FOEs outside; only their direction (`angle`)
    // is right. Update this pin if the outside detection changes.
    assert_eq!(flagged, 0, "outside FOEs flagged outside");
}

#[test]
fn sign_count_foe_options_measured() {
    // The report's uniform formula and the axis-cone option: pinned at
    // what they reach on the same pairs.
    let report = FoeConfig {
        spatial_quantile: false,
        ..Default::default()
    };
    let cone = FoeConfig {
        axis_cone_deg: 30.0,
        ..Default::default()
    };
    // Limits: centre RMS, centre worst, inside worst (fractions of the
    // width), outside angle (degrees), outside FOEs flagged (of 6).
    // Measured: report formula 0.0082, 0.016, 0.156, 9.4°, 0 flagged; cone
    // 30° 0.0072, 0.016, 0.036, 7.4°, 3 flagged (its sign fractions are
    // less biased towards ½, so some reach the border).
    for (name, cfg, lim, flags) in [
        ("report formula", report, (0.01, 0.02, 0.25, 20.0), 0..=0),
        ("cone 30°", cone, (0.01, 0.02, 0.08, 15.0), 3..=6),
    ] {
        let (centre, inside, right_way, angle, flagged) = foe_accuracy(cfg);
        eprintln!("FOE {name}: centre rms/max {:.4}/{:.4} W, inside {inside:.3} W, right way {right_way}, outside angle {angle:.1}°, flagged {flagged}/6", centre.0, centre.1);
        assert!(
            centre.0 < lim.0 && centre.1 < lim.1 && inside < lim.2 && right_way && angle < lim.3,
            "{name}"
        );
        assert!(
            flags.contains(&flagged),
            "{name}: {flagged} of 6 outside FOEs flagged, expected {flags:?}"
        );
    }
}

#[test]
fn bad_input_is_typed_never_nan() {
    let k = cam();
    let mut est = estimator(Method::Affine);
    let ok = GrayImage::new(k.width, k.height);
    // Different sizes.
    let r = est.estimate(
        &ok,
        &GrayImage::new(k.width, k.height - 1),
        1.0,
        PanTilt::ZERO,
    );
    assert!(matches!(r, Err(Degeneracy::BadInput { .. })), "{r:?}");
    // Smaller than the stencil.
    let tiny_k = Intrinsics::from_hfov(3, 3, 0.6).unwrap();
    let mut tiny = Estimator::new(tiny_k, EstimatorConfig::default()).unwrap();
    let r = tiny.estimate(
        &GrayImage::new(3, 3),
        &GrayImage::new(3, 3),
        1.0,
        PanTilt::ZERO,
    );
    assert!(matches!(r, Err(Degeneracy::BadInput { .. })), "{r:?}");
    // Uniform and saturated.
    for v in [0.0, 77.0, 255.0] {
        let mut u = GrayImage::new(k.width, k.height);
        u.data.iter_mut().for_each(|p| *p = v);
        for m in [Method::Foe, Method::Affine, Method::Robust] {
            let mut e = estimator(m);
            let r = e.estimate(&u, &u, 1.0, PanTilt::ZERO);
            assert!(
                matches!(r, Err(Degeneracy::NoTexture { pixels_used: 0 })),
                "{m:?} {v}: {r:?}"
            );
        }
    }
    // Non-finite pixels.
    let (f0, mut f1) = affine_pair(
        &k,
        &Texture::standard(1),
        &AffineParams::default(),
        &noisy(1),
    )
    .unwrap();
    for bad in [f32::NAN, f32::INFINITY] {
        f1.data[500] = bad;
        let r = est.estimate(&f0, &f1, 1.0, PanTilt::ZERO);
        assert!(matches!(r, Err(Degeneracy::BadInput { .. })), "{r:?}");
    }
    // Non-positive frame interval.
    let r = est.estimate(&f0, &f0, 0.0, PanTilt::ZERO);
    assert!(matches!(r, Err(Degeneracy::BadInput { .. })), "{r:?}");
    // Bad configuration.
    let cfg = EstimatorConfig {
        gradient_threshold: f64::NAN,
        ..Default::default()
    };
    assert_eq!(
        Estimator::new(k, cfg).unwrap_err().field,
        "gradient_threshold"
    );
    let cfg = EstimatorConfig {
        robust: RobustConfig {
            levels: 0,
            ..Default::default()
        },
        ..Default::default()
    };
    assert_eq!(Estimator::new(k, cfg).unwrap_err().field, "robust.levels");
}

#[test]
fn few_pixels_and_stripes_are_degenerate() {
    let k = cam();
    // A single small blob on a uniform background: a handful of textured
    // samples only (the cell sees it from several positions).
    let mut f0 = GrayImage::new(k.width, k.height);
    f0.data.iter_mut().for_each(|p| *p = 100.0);
    f0.set(90, 60, 250.0);
    let f1 = f0.clone();
    let cfg = EstimatorConfig {
        min_pixels: 40,
        ..Default::default()
    };
    for m in [Method::Affine, Method::Robust] {
        let mut est = Estimator::new(
            k,
            EstimatorConfig {
                method: m,
                ..cfg.clone()
            },
        )
        .unwrap();
        match est.estimate(&f0, &f1, 1.0, PanTilt::ZERO) {
            Err(Degeneracy::NoTexture { pixels_used }) => {
                assert!(pixels_used > 0 && pixels_used < 40, "{pixels_used}")
            }
            other => panic!("{m:?}: expected NoTexture, got {other:?}"),
        }
    }
    // Vertical stripes: only horizontal gradients, v is unobservable.
    let mut s0 = GrayImage::new(k.width, k.height);
    let mut s1 = GrayImage::new(k.width, k.height);
    for j in 0..k.height {
        for i in 0..k.width {
            let u = i as f64 + 0.5;
            s0.set(i, j, (128.0 + 60.0 * (u * 0.5).sin()) as f32);
            s1.set(i, j, (128.0 + 60.0 * ((u - 0.3) * 0.5).sin()) as f32);
        }
    }
    for m in [Method::Affine, Method::Robust] {
        let mut est = estimator(m);
        match est.estimate(&s0, &s1, 1.0, PanTilt::ZERO) {
            Err(Degeneracy::IllConditioned { condition }) => {
                assert!(!condition.is_nan() && condition > 1e4)
            }
            other => panic!("{m:?}: expected IllConditioned, got {other:?}"),
        }
    }
}

#[test]
fn normal_flow_arrows_point_along_the_motion() {
    let k = cam();
    let a = AffineParams([0.8 / k.fx, 0.0, 0.0, 0.0, 0.0, 0.0]);
    let (f0, f1) = affine_pair(&k, &Texture::standard(9), &a, &PairOptions::default()).unwrap();
    let mut est = estimator(Method::Affine);
    est.estimate(&f0, &f1, 1.0, PanTilt::ZERO).unwrap();
    let mut arrows = Vec::new();
    est.normal_flow_arrows(8, &mut arrows);
    assert!(arrows.len() > 100);
    let right = arrows.iter().filter(|(_, v)| v[0] > 0.0).count();
    assert!(
        right as f64 > 0.95 * arrows.len() as f64,
        "{right} of {}",
        arrows.len()
    );
    let cap = arrows.capacity();
    est.normal_flow_arrows(8, &mut arrows);
    assert_eq!(arrows.capacity(), cap);
}

#[test]
fn config_reads_from_toml_with_defaults_and_rejects_unknown_fields() {
    let cfg: EstimatorConfig = toml::from_str(
        "method = \"robust\"\ngradient_threshold = 3.0\n[robust]\nlevels = 2\n[foe]\naxis_cone_deg = 30.0\n",
    )
    .unwrap();
    assert_eq!(cfg.method, Method::Robust);
    assert_eq!(cfg.robust.levels, 2);
    assert_eq!(cfg.robust.tukey_c, RobustConfig::default().tukey_c);
    assert_eq!(cfg.foe.axis_cone_deg, 30.0);
    assert!(cfg.validate().is_ok());
    assert!(toml::from_str::<EstimatorConfig>("methd = \"foe\"\n").is_err());
    assert!(toml::from_str::<EstimatorConfig>("method = \"lucas\"\n").is_err());
    let bad = EstimatorConfig {
        foe: FoeConfig {
            border_fraction: 0.7,
            ..Default::default()
        },
        ..Default::default()
    };
    assert_eq!(bad.validate().unwrap_err().field, "foe.border_fraction");
}
