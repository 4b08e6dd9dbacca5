//! SIMD parity: every kernel that has an AVX2 form (see `crate::simd`) run
//! both ways on real inputs — rendered frames of the default scene, seeded
//! random images, odd sizes — with the outputs compared bit for bit
//! (`f32::to_bits`, `f64::to_bits`, integers; compound results through
//! `{:?}`, whose float formatting round-trips exactly).
//!
//! On a CPU without AVX2 both runs take the portable kernels (the comparison
//! then holds trivially; [`both`] says so on stderr).

use crate::camera::{Intrinsics, Pose};
use crate::image::GrayImage;
use crate::motion::affine::{
    accumulate, accumulate_quadratic, affine_ls, column_positions, Moments, Roi, RowWeight,
    SampleWeights, SolveLimits, UnitWeights,
};
use crate::motion::derivatives::{compute_derivatives, DerivativeScratch, Derivatives};
use crate::motion::foe::{count_signs, foe_sign_count, FoeConfig, SignHistograms};
use crate::motion::quadratic::{quadratic_ls, MotionModel};
use crate::motion::robust::{tukey_weights, FitSettings, RobustConfig, RobustEstimator};
use crate::motion::smooth::smooth_into;
use crate::motion::synth::SplitMix64;
use crate::motion::warp::{warp_affine_into, warp_quadratic_into};
use crate::motion::{Estimator, EstimatorConfig, Method};
use crate::observation::{AffineParams, PanTilt};
use crate::render::texture::{MipTexture, LANES};
use crate::render::{Frame, Renderer};
use crate::scene::{default_camera_pose, Acquisition, Scene, SceneConfig};
use crate::simd::{avx2, cpu_has_avx2, with_level, Level};
use glam::{DQuat, DVec3};

/// `f` run with the portable kernels, then with the AVX2 ones.
fn both<R>(f: impl Fn() -> R) -> (R, R) {
    let p = with_level(Level::Portable, || {
        assert!(!avx2(), "portable level still selects AVX2");
        f()
    });
    let a = with_level(Level::Avx2, || {
        if cpu_has_avx2() {
            assert!(avx2(), "the AVX2 level does not select AVX2");
        } else {
            eprintln!("no AVX2 on this CPU: both runs are portable");
        }
        f()
    });
    (p, a)
}

/// Panics at the first sample whose bits differ (and says how many do).
fn same_f32(what: &str, p: &[f32], a: &[f32]) {
    assert_eq!(p.len(), a.len(), "{what}: lengths differ");
    let diff: Vec<usize> = (0..p.len())
        .filter(|&i| p[i].to_bits() != a[i].to_bits())
        .collect();
    if let Some(&i) = diff.first() {
        panic!(
            "{what}: {} of {} samples differ; first at {i}: portable {:e} ({:#010x}), AVX2 {:e} ({:#010x})",
            diff.len(),
            p.len(),
            p[i],
            p[i].to_bits(),
            a[i],
            a[i].to_bits()
        );
    }
}

fn same_f64(what: &str, p: &[f64], a: &[f64]) {
    assert_eq!(p.len(), a.len(), "{what}: lengths differ");
    for (i, (x, y)) in p.iter().zip(a).enumerate() {
        assert_eq!(
            x.to_bits(),
            y.to_bits(),
            "{what}: element {i} differs: portable {x:e}, AVX2 {y:e}"
        );
    }
}

fn same_image(what: &str, p: &GrayImage, a: &GrayImage) {
    assert_eq!(
        (p.width, p.height),
        (a.width, a.height),
        "{what}: sizes differ"
    );
    same_f32(what, &p.data, &a.data);
}

fn same_derivatives(what: &str, p: &Derivatives, a: &Derivatives) {
    assert_eq!(
        (p.width, p.height, p.cell),
        (a.width, a.height, a.cell),
        "{what}: grids differ"
    );
    same_f32(&format!("{what} Ix"), &p.ix, &a.ix);
    same_f32(&format!("{what} Iy"), &p.iy, &a.iy);
    same_f32(&format!("{what} It"), &p.it, &a.it);
}

fn moment_values(m: &Moments) -> Vec<f64> {
    let mut v: Vec<f64> = m.spatial.iter().flatten().copied().collect();
    v.extend(m.temporal.iter().flatten());
    v.extend(m.high.spatial.iter().flatten());
    v.extend(m.high.temporal.iter().flatten());
    v
}

fn same_moments(what: &str, p: &Moments, a: &Moments) {
    assert_eq!(
        (p.count, p.high.present),
        (a.count, a.high.present),
        "{what}: counts differ"
    );
    same_f64(what, &moment_values(p), &moment_values(a));
}

/// Compound results (fits, estimates, errors): `{:?}` prints every float
/// with the shortest digits that round-trip, so equal strings mean equal bits.
fn same_debug<T: std::fmt::Debug>(what: &str, p: &T, a: &T) {
    let (p, a) = (format!("{p:?}"), format!("{a:?}"));
    assert_eq!(p, a, "{what}: portable and AVX2 results differ");
}

/// The sizes exercised: the report's camera and odd sizes that leave tails
/// in every 8-lane loop and partial 64-pixel tiles.
fn cameras() -> Vec<Intrinsics> {
    let mut v = vec![crate::scene::default_intrinsics()];
    for (w, h) in [(37, 23), (181, 127), (183, 129)] {
        // Non-square pixels and an off-centre principal point.
        let base = Intrinsics::from_hfov(w, h, 35f64.to_radians()).unwrap();
        v.push(
            Intrinsics::new(
                w,
                h,
                base.fx,
                base.fx * 1.07,
                w as f64 * 0.47,
                h as f64 * 0.53,
            )
            .unwrap(),
        );
    }
    v
}

/// Seeded random image: a smooth ramp plus uniform noise (gradients of all
/// sizes, some below and some above the thresholds).
fn random_image(w: usize, h: usize, seed: u64) -> GrayImage {
    let mut rng = SplitMix64::new(seed);
    let mut img = GrayImage::new(w, h);
    for j in 0..h {
        for i in 0..w {
            let ramp = 60.0 + 0.7 * i as f64 + 0.4 * j as f64;
            img.data[j * w + i] = (ramp + 80.0 * rng.uniform()) as f32;
        }
    }
    img
}

/// The camera pose of the second frame: a small forward and lateral move
/// and a small rotation from the default pose.
fn second_pose() -> Pose {
    let p0 = default_camera_pose();
    Pose {
        rotation: (p0.rotation * DQuat::from_scaled_axis(DVec3::new(0.0004, -0.0003, 0.0005)))
            .normalize(),
        translation: p0.translation + p0.rotation * DVec3::new(0.0006, -0.0004, 0.004),
    }
}

/// The renderer configurations: 4 samples per pixel, 1 sample, and the
/// report's acquisition (1 sample, sharper mip bias); sensor noise on.
fn scene_configs() -> Vec<(&'static str, SceneConfig)> {
    let mut v = Vec::new();
    for (name, acq, samples) in [
        ("direct 4 spp", Acquisition::Direct, 4),
        ("direct 1 spp", Acquisition::Direct, 1),
        ("report", Acquisition::Report, 4),
    ] {
        let c = SceneConfig {
            acquisition: acq,
            antialias_samples: samples,
            noise_sigma: 1.0,
            ..Default::default()
        };
        v.push((name, c));
    }
    v
}

/// Two frames of the default scene (the renderer built under the level in
/// force, so that its cached choice follows it).
fn render_pair(k: &Intrinsics, cfg: &SceneConfig) -> (Frame, Frame) {
    let scene = Scene::from_config(cfg).unwrap();
    let mut r = Renderer::new(*k, &scene).unwrap();
    let (mut f0, mut f1) = (Frame::new(k), Frame::new(k));
    r.render(&default_camera_pose(), None, &mut f0).unwrap();
    r.render(&second_pose(), None, &mut f1).unwrap();
    (f0, f1)
}

/// Rendered pairs (default scene, 4 spp) and random pairs at every size.
fn input_pairs() -> Vec<(String, Intrinsics, GrayImage, GrayImage)> {
    let mut v = Vec::new();
    let cfg = &scene_configs()[0].1;
    for (n, k) in cameras().into_iter().enumerate() {
        let (f0, f1) = render_pair(&k, cfg);
        v.push((
            format!("rendered {}x{}", k.width, k.height),
            k,
            f0.gray,
            f1.gray,
        ));
        let (r0, r1) = (
            random_image(k.width, k.height, 11 + n as u64),
            random_image(k.width, k.height, 23 + n as u64),
        );
        v.push((format!("random {}x{}", k.width, k.height), k, r0, r1));
    }
    v
}

fn smoothed(img: &GrayImage) -> GrayImage {
    let (mut tmp, mut out) = (Vec::new(), GrayImage::default());
    smooth_into(img, &mut tmp, &mut out);
    out
}

fn derivatives(f0: &GrayImage, f1: &GrayImage, cell: usize) -> Derivatives {
    let mut d = Derivatives::default();
    assert!(compute_derivatives(
        f0,
        f1,
        cell,
        &mut DerivativeScratch::default(),
        &mut d
    ));
    d
}

#[test]
fn render_avx2_and_portable_are_bit_identical() {
    for (name, cfg) in scene_configs() {
        for k in cameras() {
            let what = format!("{name} {}x{}", k.width, k.height);
            let ((p0, p1), (a0, a1)) = both(|| render_pair(&k, &cfg));
            for (n, (p, a)) in [(p0, a0), (p1, a1)].iter().enumerate() {
                same_image(&format!("{what} frame {n} gray"), &p.gray, &a.gray);
                same_image(&format!("{what} frame {n} depth"), &p.depth, &a.depth);
                assert_eq!(p.ids, a.ids, "{what} frame {n}: ids differ");
            }
        }
    }
}

#[test]
fn texture_gathers_avx2_and_portable_are_bit_identical() {
    let (tp, ta) = both(|| MipTexture::bake_with_gain(256, 4, 1.5, 7));
    let mut rng = SplitMix64::new(5);
    for round in 0..200 {
        // Level of detail from magnified (< 0) to beyond the coarsest level.
        let lod = (rng.uniform() * 11.0 - 2.0) as f32;
        let u: [f32; LANES] = std::array::from_fn(|_| (rng.uniform() * 2000.0 - 500.0) as f32);
        let v: [f32; LANES] = std::array::from_fn(|_| (rng.uniform() * 2000.0 - 500.0) as f32);
        let sp = tp.sample_lanes(&tp.levels(lod), &u, &v);
        let sa = ta.sample_lanes(&ta.levels(lod), &u, &v);
        same_f32(&format!("sample_lanes round {round} lod {lod}"), &sp, &sa);
    }
}

#[test]
fn texture_sample_lanes_matches_sample_point_by_point() {
    // The claim of `MipTexture::sample_lanes`'s documentation, both ways.
    let (tp, ta) = both(|| MipTexture::bake_with_gain(256, 4, 1.5, 9));
    let mut rng = SplitMix64::new(6);
    for t in [&tp, &ta] {
        for round in 0..100 {
            let lod = (rng.uniform() * 11.0 - 2.0) as f32;
            let lv = t.levels(lod);
            let u: [f32; LANES] = std::array::from_fn(|_| (rng.uniform() * 900.0) as f32);
            let v: [f32; LANES] = std::array::from_fn(|_| (rng.uniform() * 900.0) as f32);
            let lanes = t.sample_lanes(&lv, &u, &v);
            let single: [f32; LANES] = std::array::from_fn(|k| t.sample(&lv, u[k], v[k]));
            same_f32(&format!("lanes vs single, round {round}"), &single, &lanes);
        }
    }
}

#[test]
fn smoothing_avx2_and_portable_are_bit_identical() {
    for (what, _, f0, _) in input_pairs() {
        let (p, a) = both(|| smoothed(&f0));
        same_image(&format!("smooth {what}"), &p, &a);
    }
    // Tiny images (border paths only).
    for (w, h) in [(1, 1), (2, 3), (4, 5), (5, 4), (9, 2)] {
        let img = random_image(w, h, 3);
        let (p, a) = both(|| smoothed(&img));
        same_image(&format!("smooth {w}x{h}"), &p, &a);
    }
}

#[test]
fn derivatives_avx2_and_portable_are_bit_identical() {
    for (what, _, f0, f1) in input_pairs() {
        let (s0, s1) = (smoothed(&f0), smoothed(&f1));
        for cell in 2..=8 {
            let (p, a) = both(|| derivatives(&s0, &s1, cell));
            same_derivatives(&format!("{what} cell {cell}"), &p, &a);
        }
    }
}

/// A weight that is neither unit nor Tukey (the kernels' generic path).
#[derive(Clone, Copy)]
struct Ramp(f32);

impl RowWeight for Ramp {
    fn weight(&self, x: f32, ix: f32, _iy: f32, it: f32) -> f32 {
        (self.0 + 0.5 * x + 0.01 * ix.abs() - 0.02 * it).max(0.0)
    }
}

impl SampleWeights for Ramp {
    type Row = Ramp;
    fn row(&self, j: usize, _y: f64) -> Ramp {
        Ramp(self.0 + 0.01 * (j % 7) as f32)
    }
}

fn moments_both_ways<S: SampleWeights>(
    what: &str,
    d: &Derivatives,
    k: &Intrinsics,
    xs: &[f32],
    weights: &S,
) {
    for threshold in [0.0, 2.0, 10.0] {
        for (r, roi) in [Roi::full(d), Roi::inset(d, 3), Roi::inset(d, 7)]
            .into_iter()
            .enumerate()
        {
            let w = format!("{what} threshold {threshold} roi {r}");
            let (p, a) = both(|| accumulate(d, k, threshold, roi, xs, weights));
            same_moments(&format!("affine moments {w}"), &p, &a);
            let (p, a) = both(|| accumulate_quadratic(d, k, threshold, roi, xs, weights));
            same_moments(&format!("quadratic moments {w}"), &p, &a);
        }
    }
}

#[test]
fn moment_accumulation_and_least_squares_avx2_and_portable_are_bit_identical() {
    let limits = SolveLimits {
        min_pixels: 6,
        max_condition: 1e7,
    };
    for (what, k, f0, f1) in input_pairs() {
        let (s0, s1) = (smoothed(&f0), smoothed(&f1));
        let d = derivatives(&s0, &s1, 4);
        let mut xs = Vec::new();
        column_positions(&d, &k, &mut xs);
        moments_both_ways(&format!("{what} unit"), &d, &k, &xs, &UnitWeights);
        moments_both_ways(&format!("{what} ramp"), &d, &k, &xs, &Ramp(0.3));
        for (n, delta) in [
            [0.002, 0.01, -0.004, -0.003, 0.002, 0.008, 0.0, 0.0],
            [-0.001, 0.004, 0.003, 0.002, -0.005, 0.006, 0.02, -0.03],
        ]
        .into_iter()
        .enumerate()
        {
            for c in [3.0f32, 20.0] {
                let w = tukey_weights(k, delta, c);
                moments_both_ways(&format!("{what} tukey {n} c {c}"), &d, &k, &xs, &w);
            }
        }
        for threshold in [0.0, 2.0] {
            let (p, a) = both(|| affine_ls(&d, &k, threshold, limits, &mut Vec::new()));
            same_debug(&format!("affine_ls {what} threshold {threshold}"), &p, &a);
            let (p, a) = both(|| quadratic_ls(&d, &k, threshold, limits, &mut Vec::new()));
            same_debug(
                &format!("quadratic_ls {what} threshold {threshold}"),
                &p,
                &a,
            );
        }
    }
}

#[test]
fn warps_avx2_and_portable_are_bit_identical() {
    let motions = [
        AffineParams([0.002, 0.01, -0.004, -0.003, 0.002, 0.008]),
        AffineParams([-0.03, -0.02, 0.015, 0.04, 0.01, -0.025]),
    ];
    let qs = [[0.0, 0.0], [0.05, -0.08], [-0.3, 0.2]];
    for (what, k, f0, _) in input_pairs() {
        for (n, a) in motions.iter().enumerate() {
            let ((pi, pd), (ai, ad)) = both(|| {
                let mut out = GrayImage::default();
                let dmax = warp_affine_into(&f0, &k, a, &mut out);
                (out, dmax)
            });
            same_image(&format!("affine warp {what} motion {n}"), &pi, &ai);
            same_f64(&format!("affine warp {what} dmax"), &[pd], &[ad]);
            for (m, q) in qs.iter().enumerate() {
                let ((pi, pd), (ai, ad)) = both(|| {
                    let mut out = GrayImage::default();
                    let dmax = warp_quadratic_into(&f0, &k, a, *q, &mut out);
                    (out, dmax)
                });
                same_image(&format!("quadratic warp {what} motion {n} q {m}"), &pi, &ai);
                same_f64(&format!("quadratic warp {what} dmax"), &[pd], &[ad]);
            }
        }
    }
}

#[test]
fn foe_sign_count_avx2_and_portable_are_bit_identical() {
    let rotations = [
        PanTilt::ZERO,
        PanTilt::new(0.0004, -0.0003),
        PanTilt::new(-0.002, 0.001),
    ];
    for (what, k, f0, f1) in input_pairs() {
        let d = derivatives(&smoothed(&f0), &smoothed(&f1), 4);
        for threshold in [0.0, 2.0, 10.0] {
            for cone in [90.0, 30.0] {
                for (r, rot) in rotations.iter().enumerate() {
                    let w = format!("{what} threshold {threshold} cone {cone} rotation {r}");
                    let ((pc, ph), (ac, ah)) = both(|| {
                        let mut h = SignHistograms::default();
                        let c = count_signs(&d, &k, threshold, cone, *rot, &mut h);
                        (c, h)
                    });
                    assert_eq!(pc, ac, "sign counts {w}");
                    assert_eq!(ph.cols, ah.cols, "column histogram {w}");
                    assert_eq!(ph.rows, ah.rows, "row histogram {w}");
                    same_f64(&format!("offset {w}"), &[ph.offset], &[ah.offset]);
                    let cfg = FoeConfig {
                        axis_cone_deg: cone,
                        ..Default::default()
                    };
                    let (p, a) = both(|| {
                        foe_sign_count(&d, &k, threshold, &cfg, 6, *rot, &mut Default::default())
                    });
                    same_debug(&format!("FOE {w}"), &p, &a);
                }
            }
        }
    }
}

#[test]
fn robust_estimator_avx2_and_portable_are_bit_identical() {
    for (what, k, f0, f1) in input_pairs() {
        let (s0, s1) = (smoothed(&f0), smoothed(&f1));
        for model in [MotionModel::Affine, MotionModel::Quadratic] {
            let fit = FitSettings {
                cell: 4,
                threshold: 2.0,
                limits: SolveLimits {
                    min_pixels: 6,
                    max_condition: 1e4,
                },
                model,
            };
            let ((pr, pw), (ar, aw)) = both(|| {
                let mut r = RobustEstimator::new();
                let res = r.estimate(&s0, &s1, &k, &fit, &RobustConfig::default());
                (res, r.weights().clone())
            });
            same_debug(&format!("robust {what} {model:?}"), &pr, &ar);
            same_image(&format!("robust weights {what} {model:?}"), &pw, &aw);
        }
    }
}

#[test]
fn estimator_avx2_and_portable_are_bit_identical_for_every_method_and_model() {
    let mut checked = 0;
    for (what, k, f0, f1) in input_pairs() {
        for method in [Method::Foe, Method::Affine, Method::Robust] {
            for model in [MotionModel::Affine, MotionModel::Quadratic] {
                for rot in [PanTilt::ZERO, PanTilt::new(0.0003, -0.0002)] {
                    let w = format!("{what} {method:?}/{model:?} rotation {rot:?}");
                    let cfg = EstimatorConfig {
                        method,
                        model,
                        ..Default::default()
                    };
                    let ((pe, pd, pw), (ae, ad, aw)) = both(|| {
                        let mut e = Estimator::new(k, cfg.clone()).unwrap();
                        let r = e.estimate(&f0, &f1, 0.04, rot);
                        (r, e.derivatives().clone(), e.inlier_weights().cloned())
                    });
                    same_debug(&format!("estimate {w}"), &pe, &ae);
                    same_derivatives(&format!("estimator derivatives {w}"), &pd, &ad);
                    assert_eq!(pw.is_some(), aw.is_some(), "inlier weights {w}");
                    if let (Some(p), Some(a)) = (&pw, &aw) {
                        same_image(&format!("inlier weights {w}"), p, a);
                    }
                    checked += pe.is_ok() as usize;
                }
            }
        }
    }
    // The comparisons above are between successful estimates for most
    // inputs (not only between two identical degeneracies).
    assert!(checked >= 60, "only {checked} of 96 estimates succeeded");
}
