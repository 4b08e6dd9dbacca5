//! Property tests (issue 14, part 5): the estimators, the renderer and the
//! control laws on arbitrary inputs, a fixed small number of cases each, so
//! that they run inside `cargo test` in a few seconds. Each property is a
//! [`TestRunner`] over a strategy; the state that is expensive to build (the
//! renderers, their scene) is built once per property, not per case.
//!
//! The seed is fixed, so `cargo test` (and CI) is deterministic;
//! `PROPTEST_RNG_SEED=N` explores another seed. Nothing is persisted: a failure prints its shrunk input, which becomes an explicit
//! regression test (see the `regression_*` tests here and in `src/`).
//! docs/RELIABILITY.md lists the properties, their ranges and their cost.

use dynservo::camera::{FocalPoint, Intrinsics, Pose};
use dynservo::control::{
    accel::AccelLaw, foe::FoeLaw, vel20::Vel20Law, vel22::Vel22Law, ControlLaw, Law, LawConfig,
    LawKind, LawOutput, LawParams,
};
use dynservo::image::GrayImage;
use dynservo::motion::{
    min_frame_side, synth, Estimate, Estimator, EstimatorConfig, FoeConfig, Method, MotionModel,
    RobustConfig,
};
use dynservo::observation::{
    AffineObservation, AffineParams, Degeneracy, FoeObservation, Observation, PanTilt,
};
use dynservo::render::{Frame, RenderError, Renderer};
use dynservo::scene::rng::SplitMix64;
use dynservo::scene::{
    Acquisition, Scene, SceneConfig, Shape, BACKGROUND_ID, FLOOR_ID, MOVING_BOX_ID,
};
use glam::{DQuat, DVec3};
use proptest::prelude::*;
use proptest::test_runner::{Config, TestCaseError, TestRunner};
use std::cell::RefCell;

// Cases per property: small and fixed, whatever `PROPTEST_CASES` says,
// chosen for about a second of the module's time in all (docs/RELIABILITY.md).
/// Cases of the estimator property (every method on each).
const ESTIMATOR_CASES: u32 = 256;
/// Cases of the below-minimum frame property.
const SMALL_FRAME_CASES: u32 = 64;
/// Cases of the renderer property.
const RENDER_CASES: u32 = 256;
/// Cases of the law property (every law on each, two ways).
const LAW_CASES: u32 = 1024;

/// The runner of every property: `cases` cases, no persistence file,
/// shrinking bounded so that a failure is reported in seconds.
fn runner(cases: u32) -> TestRunner {
    let defaults = Config::default();
    // Deterministic unless PROPTEST_RNG_SEED asks for another seed.
    let rng_seed = match std::env::var_os("PROPTEST_RNG_SEED") {
        Some(_) => defaults.rng_seed,
        None => proptest::test_runner::RngSeed::Fixed(0x5eed_d15e_2026),
    };
    TestRunner::new(Config {
        cases,
        failure_persistence: None,
        max_shrink_iters: 2048,
        max_shrink_time: 20_000,
        rng_seed,
        ..defaults
    })
}

/// Runs `test` over `strategy`; a failure panics with proptest's report
/// (the minimal failing input).
fn check<S: Strategy>(
    name: &str,
    cases: u32,
    strategy: S,
    test: impl Fn(S::Value) -> Result<(), TestCaseError>,
) where
    S::Value: std::fmt::Debug,
{
    if let Err(e) = runner(cases).run(&strategy, test) {
        panic!("property {name} failed: {e}");
    }
}

/// Fails the case with a message unless `cond`.
macro_rules! ensure {
    ($cond:expr, $($msg:tt)+) => {{
        let holds: bool = $cond;
        if !holds {
            return Err(TestCaseError::fail(format!($($msg)+)));
        }
    }};
}

// ---------------------------------------------------------------------------
// Shared number generators.

/// Any finite `f64` of any magnitude: mostly "ordinary" values, often
/// extreme ones (±1e-300 … ±1e300, the largest finite values, subnormals),
/// and exact zeros.
fn any_finite() -> impl Strategy<Value = f64> + Clone {
    prop_oneof![
        4 => -10.0..10.0f64,
        3 => (any::<bool>(), -300i32..=300, 1.0..10.0f64)
            .prop_map(|(neg, e, m)| if neg { -m } else { m } * 10f64.powi(e) / 10.0),
        1 => Just(0.0),
        1 => prop_oneof![
            Just(f64::MAX),
            Just(-f64::MAX),
            Just(f64::MIN_POSITIVE),
            Just(5e-324),
            Just(-5e-324),
        ],
        1 => any::<f64>().prop_filter("finite", |v| v.is_finite()),
    ]
}

/// A finite positive value of any magnitude (gains, intervals).
fn any_positive() -> impl Strategy<Value = f64> + Clone {
    prop_oneof![
        4 => 1e-3..10.0f64,
        3 => (-300i32..=300, 1.0..10.0f64).prop_map(|(e, m)| m * 10f64.powi(e) / 10.0),
        1 => prop_oneof![Just(f64::MAX), Just(f64::MIN_POSITIVE), Just(5e-324)],
    ]
    .prop_filter("finite and > 0", |v| v.is_finite() && *v > 0.0)
}

// ---------------------------------------------------------------------------
// 1. Estimators.

/// What one frame of a pair contains (pixels from a seeded generator, so
/// that shrinking works on a few numbers, not on pixel vectors).
#[derive(Debug, Clone)]
enum Content {
    /// Every pixel the same value.
    Constant(f32),
    /// Uniform noise in `[lo, lo + span]`.
    Noise { seed: u64, lo: f32, span: f32 },
    /// Each pixel 0 or 255 (salt and pepper: the largest 8-bit gradients).
    Binary { seed: u64 },
    /// Stripes of width `period` alternating `lo` / `hi`.
    Stripes {
        period: usize,
        vertical: bool,
        lo: f32,
        hi: f32,
    },
    /// A linear ramp `base + sx·i + sy·j` (slopes up to 1e6 per pixel).
    Ramp { base: f32, sx: f32, sy: f32 },
    /// Black with one pixel at `value`.
    Impulse { i: usize, j: usize, value: f32 },
    /// Arbitrary finite `f32` samples of any magnitude (±3.4e38, subnormals):
    /// not gray levels, but finite pixels the estimator accepts.
    Wild { seed: u64 },
    /// A band-limited texture (the estimators' synthetic test texture).
    Texture { seed: u64 },
}

fn content() -> impl Strategy<Value = Content> {
    prop_oneof![
        prop_oneof![Just(0.0f32), Just(255.0), 0.0..=255.0f32].prop_map(Content::Constant),
        (any::<u64>(), -10.0..255.0f32, 0.0..300.0f32)
            .prop_map(|(seed, lo, span)| Content::Noise { seed, lo, span }),
        any::<u64>().prop_map(|seed| Content::Binary { seed }),
        (
            1usize..6,
            any::<bool>(),
            prop_oneof![Just(0.0f32), 0.0..255.0f32],
            prop_oneof![Just(255.0f32), 0.0..255.0f32]
        )
            .prop_map(|(period, vertical, lo, hi)| Content::Stripes {
                period,
                vertical,
                lo,
                hi
            }),
        (
            0.0..255.0f32,
            prop_oneof![-300.0..300.0f32, -1e6..1e6f32],
            prop_oneof![-300.0..300.0f32, -1e6..1e6f32]
        )
            .prop_map(|(base, sx, sy)| Content::Ramp { base, sx, sy }),
        (
            0usize..200,
            0usize..200,
            prop_oneof![Just(255.0f32), 0.0..1e6f32]
        )
            .prop_map(|(i, j, value)| Content::Impulse { i, j, value }),
        any::<u64>().prop_map(|seed| Content::Wild { seed }),
        any::<u64>().prop_map(|seed| Content::Texture { seed }),
    ]
}

/// A finite `f32` of any magnitude from raw bits.
fn wild_f32(bits: u32) -> f32 {
    let v = f32::from_bits(bits);
    if v.is_finite() {
        v
    } else {
        f32::from_bits(bits & 0xBF7F_FFFF) // clear the top exponent bit
    }
}

fn render_content(c: &Content, w: usize, h: usize) -> GrayImage {
    let mut img = GrayImage::new(w, h);
    match *c {
        Content::Constant(v) => img.data.fill(v),
        Content::Noise { seed, lo, span } => {
            let mut r = SplitMix64::stream(seed, 7);
            for v in &mut img.data {
                *v = lo + span * r.next_f64() as f32;
            }
        }
        Content::Binary { seed } => {
            let mut r = SplitMix64::stream(seed, 8);
            for v in &mut img.data {
                *v = if r.next_u64() & 1 == 0 { 0.0 } else { 255.0 };
            }
        }
        Content::Stripes {
            period,
            vertical,
            lo,
            hi,
        } => {
            for j in 0..h {
                for i in 0..w {
                    let k = if vertical { i } else { j } / period;
                    img.set(i, j, if k % 2 == 0 { lo } else { hi });
                }
            }
        }
        Content::Ramp { base, sx, sy } => {
            for j in 0..h {
                for i in 0..w {
                    img.set(i, j, base + sx * i as f32 + sy * j as f32);
                }
            }
        }
        Content::Impulse { i, j, value } => img.set(i % w, j % h, value),
        Content::Wild { seed } => {
            let mut r = SplitMix64::stream(seed, 9);
            for v in &mut img.data {
                *v = wild_f32(r.next_u64() as u32);
            }
        }
        Content::Texture { seed } => {
            let t = synth::Texture::standard(seed);
            synth::render_into(&t, &mut img, |p| p);
        }
    }
    img
}

/// How the two frames of a pair relate.
#[derive(Debug, Clone)]
enum PairKind {
    /// Two unrelated frames.
    Independent(Content, Content),
    /// The first frame constant, the second anything.
    FirstConstant(f32, Content),
    /// The second frame constant, the first anything.
    SecondConstant(Content, f32),
    /// The same frame twice (no motion).
    Same(Content),
    /// A texture moved by an affine motion (focal units per frame, any
    /// size from none to far beyond the image), with optional noise.
    Moving {
        seed: u64,
        params: [f64; 6],
        noise: f64,
    },
}

fn pair_kind() -> impl Strategy<Value = PairKind> {
    let gray = prop_oneof![Just(0.0f32), Just(255.0f32), 0.0..=255.0f32];
    let motion = prop_oneof![
        -0.05..0.05f64,
        -1.0..1.0f64,
        prop_oneof![Just(0.0), Just(1e-12), Just(-3.0), Just(50.0)],
    ];
    prop_oneof![
        3 => (content(), content()).prop_map(|(a, b)| PairKind::Independent(a, b)),
        1 => (gray.clone(), content()).prop_map(|(v, b)| PairKind::FirstConstant(v, b)),
        1 => (content(), gray).prop_map(|(a, v)| PairKind::SecondConstant(a, v)),
        1 => content().prop_map(PairKind::Same),
        3 => (any::<u64>(), prop::array::uniform6(motion), prop_oneof![Just(0.0), 0.0..20.0f64])
            .prop_map(|(seed, params, noise)| PairKind::Moving { seed, params, noise }),
    ]
}

fn render_pair(p: &PairKind, k: &Intrinsics) -> (GrayImage, GrayImage) {
    let (w, h) = (k.width, k.height);
    let constant = |v: f32| render_content(&Content::Constant(v), w, h);
    match p {
        PairKind::Independent(a, b) => (render_content(a, w, h), render_content(b, w, h)),
        PairKind::FirstConstant(v, b) => (constant(*v), render_content(b, w, h)),
        PairKind::SecondConstant(a, v) => (render_content(a, w, h), constant(*v)),
        PairKind::Same(a) => (render_content(a, w, h), render_content(a, w, h)),
        PairKind::Moving {
            seed,
            params,
            noise,
        } => {
            let opt = synth::PairOptions {
                noise_sigma: *noise,
                noise_seed: *seed,
                square: None,
                quantize: false,
            };
            let tex = synth::Texture::standard(*seed);
            // A singular motion: the texture against a constant frame.
            synth::affine_pair(k, &tex, &AffineParams(*params), &opt).unwrap_or_else(|| {
                (
                    render_content(&Content::Texture { seed: *seed }, w, h),
                    constant(128.0),
                )
            })
        }
    }
}

/// A valid estimator configuration, any method's options in their
/// documented ranges (iteration counts kept small for time).
fn estimator_config() -> impl Strategy<Value = EstimatorConfig> {
    let foe = (
        prop_oneof![Just(1.0), 0.05..4.0f64],
        prop_oneof![Just(90.0), 0.5..=90.0f64],
        prop_oneof![Just(0.0), Just(0.03), 0.0..0.499f64],
        any::<bool>(),
    )
        .prop_map(
            |(gain, axis_cone_deg, border_fraction, spatial_quantile)| FoeConfig {
                gain,
                axis_cone_deg,
                border_fraction,
                spatial_quantile,
            },
        );
    let robust = (
        1usize..=8,
        1usize..=4,
        1usize..=3,
        1usize..=4,
        prop_oneof![Just(4.6851), 0.1..20.0f64],
        prop_oneof![Just(0.05), 1e-6..50.0f64],
        8usize..=40,
        16usize..=5000,
        prop_oneof![Just(0.005), 1e-6..2.0f64],
        prop_oneof![Just(0.05), 1e-6..10.0f64],
    )
        .prop_map(
            |(
                levels,
                iterations,
                finest_iterations,
                irls_iterations,
                tukey_c,
                min_scale,
                min_level_size,
                scale_samples,
                convergence_px,
                max_flow_sd_px,
            )| RobustConfig {
                levels,
                iterations,
                finest_iterations,
                irls_iterations,
                tukey_c,
                min_scale,
                min_level_size,
                scale_samples,
                convergence_px,
                max_flow_sd_px,
            },
        );
    (
        prop_oneof![Just(MotionModel::Affine), Just(MotionModel::Quadratic)],
        prop_oneof![Just(2.0), Just(0.0), 0.0..60.0f64],
        2usize..=8,
        prop_oneof![Just(6usize), 6usize..400],
        prop_oneof![Just(1e4), (0i32..=14).prop_map(|e| 10f64.powi(e))],
        foe,
        robust,
    )
        .prop_map(
            |(model, gradient_threshold, cell, min_pixels, max_condition, foe, robust)| {
                EstimatorConfig {
                    method: Method::Affine,
                    model,
                    gradient_threshold,
                    cell,
                    min_pixels,
                    max_condition,
                    foe,
                    robust,
                    filter: Default::default(),
                }
            },
        )
}

/// Everything one estimator case varies.
#[derive(Debug, Clone)]
struct EstimatorCase {
    cfg: EstimatorConfig,
    /// Frame size above the minimum: `min + extra`.
    extra: (usize, usize),
    /// Horizontal field of view (degrees), focal aspect `fy/fx`, principal
    /// point as a fraction of the image.
    hfov_deg: f64,
    aspect: f64,
    principal: (f64, f64),
    pair: PairKind,
    frame_interval: f64,
    rotation: (f64, f64),
}

fn estimator_case() -> impl Strategy<Value = EstimatorCase> {
    let side = prop_oneof![4 => 0usize..12, 2 => 0usize..60, 1 => 60usize..140];
    let rotation = prop_oneof![
        3 => (-0.5..0.5f64, -0.5..0.5f64),
        1 => (any_finite(), any_finite()),
        1 => Just((0.0, 0.0)),
    ];
    (
        estimator_config(),
        (side.clone(), side),
        prop_oneof![Just(35.0), 1.0..170.0f64],
        prop_oneof![Just(1.0), 0.3..3.0f64],
        prop_oneof![Just((0.5, 0.5)), (0.0..=1.0f64, 0.0..=1.0f64)],
        pair_kind(),
        prop_oneof![3 => Just(1.0), 2 => 1e-3..100.0f64, 1 => any_positive()],
        rotation,
    )
        .prop_map(
            |(cfg, extra, hfov_deg, aspect, principal, pair, frame_interval, rotation)| {
                EstimatorCase {
                    cfg,
                    extra,
                    hfov_deg,
                    aspect,
                    principal,
                    pair,
                    frame_interval,
                    rotation,
                }
            },
        )
}

fn intrinsics(w: usize, h: usize, hfov_deg: f64, aspect: f64, principal: (f64, f64)) -> Intrinsics {
    let fx = w as f64 / 2.0 / (hfov_deg.to_radians() / 2.0).tan();
    Intrinsics::new(
        w,
        h,
        fx,
        fx * aspect,
        principal.0 * w as f64,
        principal.1 * h as f64,
    )
    .expect("valid generated intrinsics")
}

/// Whether a degeneracy carries no NaN and is one a valid pair may yield.
fn check_degeneracy(d: &Degeneracy, what: &str) -> Result<(), TestCaseError> {
    match d {
        Degeneracy::IllConditioned { condition } => {
            ensure!(!condition.is_nan(), "{what}: NaN condition in {d:?}")
        }
        Degeneracy::NonPositiveW { value } => {
            ensure!(!value.is_nan(), "{what}: NaN value in {d:?}")
        }
        Degeneracy::LowConfidence { flow_sd_px } => {
            ensure!(flow_sd_px.is_finite(), "{what}: non-finite spread in {d:?}")
        }
        Degeneracy::NoTexture { .. } | Degeneracy::FoeAtInfinity | Degeneracy::NonFinite { .. } => {
        }
        Degeneracy::BadInput { .. } | Degeneracy::WrongObservation { .. } => {
            return Err(TestCaseError::fail(format!(
                "{what}: a valid input was refused as {d:?}"
            )))
        }
    }
    Ok(())
}

/// The FOE is finite and inside the image rectangle (on its border when
/// outside).
fn check_foe(f: &FoeObservation, k: &Intrinsics, what: &str) -> Result<(), TestCaseError> {
    ensure!(f.foe.is_finite(), "{what}: non-finite FOE {f:?}");
    let (x0, x1, y0, y1) = k.focal_bounds();
    let tol = 1e-9 * (1.0 + x0.abs().max(x1.abs()).max(y0.abs()).max(y1.abs()));
    ensure!(
        f.foe.x >= x0 - tol && f.foe.x <= x1 + tol && f.foe.y >= y0 - tol && f.foe.y <= y1 + tol,
        "{what}: FOE {f:?} outside the image [{x0}, {x1}] × [{y0}, {y1}]"
    );
    Ok(())
}

fn check_estimate(
    e: &Estimate,
    est: &Estimator,
    method: Method,
    rotation: PanTilt,
    k: &Intrinsics,
) -> Result<(), TestCaseError> {
    let cfg = est.config();
    let what = method.name();
    ensure!(
        method.delivers().satisfied_by(e.observation.kind()),
        "{what}: delivered {:?}",
        e.observation.kind()
    );
    match &e.observation {
        Observation::Foe(f) => {
            check_foe(f, k, what)?;
            ensure!(
                e.foe == Some(*f),
                "{what}: observation and foe field differ"
            );
            ensure!(
                e.affine.is_none() && e.quadratic.is_none() && e.condition.is_none(),
                "{what}: affine fields on an FOE estimate {e:?}"
            );
            ensure!(
                e.pixels_used >= cfg.min_pixels,
                "{what}: {} pixels < min {}",
                e.pixels_used,
                cfg.min_pixels
            );
        }
        Observation::Affine(a) => {
            ensure!(a.params.is_finite(), "{what}: non-finite parameters {e:?}");
            ensure!(
                a.rotation_during == rotation,
                "{what}: rotation not recorded"
            );
            ensure!(
                e.affine == Some(a.params),
                "{what}: observation and affine field differ"
            );
            if let Some(f) = &e.foe {
                check_foe(f, k, "sign-count FOE beside an affine estimate")?;
            }
            let c = e
                .condition
                .ok_or_else(|| TestCaseError::fail(format!("{what}: no condition")))?;
            ensure!(
                c.is_finite() && c >= 1.0 - 1e-9 && c <= cfg.max_condition,
                "{what}: condition {c} (max {})",
                cfg.max_condition
            );
            ensure!(
                e.pixels_used >= cfg.min_pixels,
                "{what}: {} pixels < min {}",
                e.pixels_used,
                cfg.min_pixels
            );
            match (cfg.model, e.quadratic) {
                (MotionModel::Quadratic, Some(q)) => {
                    ensure!(
                        q.iter().all(|v| v.is_finite()),
                        "{what}: non-finite q {q:?}"
                    )
                }
                (MotionModel::Affine, None) => {}
                (m, q) => {
                    return Err(TestCaseError::fail(format!(
                        "{what}: model {m:?} with q {q:?}"
                    )))
                }
            }
        }
    }
    match (method, est.inlier_weights()) {
        (Method::Robust, Some(w)) => {
            ensure!(
                w.data.iter().all(|v| (0.0..=1.0).contains(v)),
                "{what}: inlier weight outside [0, 1]"
            );
        }
        (Method::Robust, None) => {
            return Err(TestCaseError::fail("robust: no weights after success"))
        }
        (_, Some(_)) => {
            return Err(TestCaseError::fail(format!(
                "{what}: weights without robust estimate"
            )))
        }
        (_, None) => {}
    }
    Ok(())
}

/// Property 1: every registered method on any valid pair returns a finite
/// estimate or a typed degeneracy, never a panic, never NaN/∞ in a field it
/// reports.
#[test]
fn estimators_return_finite_estimates_or_typed_degeneracies() {
    check("estimators", ESTIMATOR_CASES, estimator_case(), |c| {
        let min = min_frame_side(&c.cfg);
        let (w, h) = (min + c.extra.0, min + c.extra.1);
        let k = intrinsics(w, h, c.hfov_deg, c.aspect, c.principal);
        let (f0, f1) = render_pair(&c.pair, &k);
        let rotation = PanTilt::new(c.rotation.0, c.rotation.1);
        for &method in Method::ALL {
            let cfg = EstimatorConfig {
                method,
                ..c.cfg.clone()
            };
            let mut est = Estimator::new(k, cfg)
                .map_err(|e| TestCaseError::fail(format!("generated config refused: {e}")))?;
            // Twice: the second call reuses every buffer of the first.
            for _ in 0..2 {
                match est.estimate(&f0, &f1, c.frame_interval, rotation) {
                    Ok(e) => check_estimate(&e, &est, method, rotation, &k)?,
                    Err(d) => {
                        check_degeneracy(&d, method.name())?;
                        ensure!(
                            est.inlier_weights().is_none(),
                            "{}: weights after {d:?}",
                            method.name()
                        );
                    }
                }
            }
        }
        Ok(())
    });
}

/// Frames below the minimum side are bad input for every method, never a
/// panic (the same check `dynservo estimate` makes before estimating).
#[test]
fn estimators_refuse_frames_below_the_minimum() {
    let strategy = (
        2usize..=8,
        1usize..=8,
        1usize..=40,
        any::<bool>(),
        content(),
    );
    check(
        "small frames",
        SMALL_FRAME_CASES,
        strategy,
        |(cell, a, b, swap, c)| {
            let cfg = EstimatorConfig {
                cell,
                ..EstimatorConfig::default()
            };
            let min = min_frame_side(&cfg);
            let small = 1 + (a - 1) % (min - 1);
            let (w, h) = if swap { (small, b) } else { (b, small) };
            let k = intrinsics(w, h, 35.0, 1.0, (0.5, 0.5));
            let f = render_content(&c, w, h);
            for &method in Method::ALL {
                let mut est = Estimator::new(
                    k,
                    EstimatorConfig {
                        method,
                        ..cfg.clone()
                    },
                )
                .unwrap();
                let r = est.estimate(&f, &f, 1.0, PanTilt::ZERO);
                ensure!(
                    matches!(r, Err(Degeneracy::BadInput { .. })),
                    "{}: {w}×{h} (min {min}) gave {r:?}",
                    method.name()
                );
            }
            Ok(())
        },
    );
}

// ---------------------------------------------------------------------------
// 2. Renderer.

/// A quaternion from an arbitrary 4-vector, normalised without overflow
/// (scaled by its largest component first); `None` for the zero vector.
fn unit_quaternion(v: [f64; 4]) -> Option<DQuat> {
    let m = v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    if m == 0.0 {
        return None;
    }
    let q = DQuat::from_xyzw(v[0] / m, v[1] / m, v[2] / m, v[3] / m);
    Some(q.normalize())
}

/// Where the camera (or the box) is put.
#[derive(Debug, Clone)]
enum Place {
    /// Near the scene: above, on and below the floor.
    Near(f64, f64, f64),
    /// Inside clutter object `index` (modulo their number), at a fraction
    /// of its half extents.
    InsideClutter(usize, [f64; 3]),
    /// Inside the moving box at its start pose.
    InsideBox([f64; 3]),
    /// Any finite position, up to ±f64::MAX on each axis.
    Far(f64, f64, f64),
}

/// How the camera is turned.
#[derive(Debug, Clone)]
enum Turn {
    /// A unit quaternion from an arbitrary 4-vector.
    Arbitrary([f64; 4]),
    /// The 4-vector itself, not normalised (the renderer normalises; below
    /// 1e-9 in length it is a bad pose).
    Raw([f64; 4]),
    /// Looking at a world point (the origin or a clutter object) with image
    /// "down" along `down` (upside down: `+Z`).
    LookAt {
        target: Option<usize>,
        down: [f64; 3],
    },
    /// Special orientations: identity (looking at the sky), straight down,
    /// half turns about each axis.
    Special(usize),
}

fn place() -> impl Strategy<Value = Place> {
    let frac = prop::array::uniform3(-0.99..0.99f64);
    prop_oneof![
        4 => (-4.0..4.0f64, -4.0..4.0f64, -2.0..3.0f64).prop_map(|(x, y, z)| Place::Near(x, y, z)),
        1 => (0usize..64, frac.clone()).prop_map(|(i, f)| Place::InsideClutter(i, f)),
        1 => frac.prop_map(Place::InsideBox),
        2 => (any_finite(), any_finite(), any_finite()).prop_map(|(x, y, z)| Place::Far(x, y, z)),
    ]
}

fn turn() -> impl Strategy<Value = Turn> {
    let comp = prop_oneof![3 => -1.0..1.0f64, 1 => any_finite()];
    let v4 = prop::array::uniform4(comp);
    prop_oneof![
        3 => v4.clone().prop_map(Turn::Arbitrary),
        1 => v4.prop_map(Turn::Raw),
        2 => (
            prop::option::of(0usize..64),
            prop_oneof![
                Just([0.0, 0.0, -1.0]),
                Just([0.0, 0.0, 1.0]),
                prop::array::uniform3(-1.0..1.0f64)
            ]
        )
            .prop_map(|(target, down)| Turn::LookAt { target, down }),
        1 => (0usize..6).prop_map(Turn::Special),
    ]
}

fn position(p: &Place, scene: &Scene) -> DVec3 {
    match *p {
        Place::Near(x, y, z) | Place::Far(x, y, z) => DVec3::new(x, y, z),
        Place::InsideClutter(i, f) => match scene.clutter.get(i % scene.clutter.len().max(1)) {
            Some(o) => {
                let half = match o.shape {
                    Shape::Box { half_extents } => half_extents,
                    Shape::Cylinder {
                        radius,
                        half_height,
                    } => DVec3::new(radius * 0.7, radius * 0.7, half_height),
                };
                o.position + o.rotation * (half * DVec3::from_array(f))
            }
            None => DVec3::ZERO,
        },
        Place::InsideBox(f) => match &scene.moving_box {
            Some(b) => b
                .start_pose
                .transform_point(b.half_extents * DVec3::from_array(f)),
            None => DVec3::ZERO,
        },
    }
}

/// The pose, or `None` when the generated rotation is the zero vector.
fn pose(p: &Place, t: &Turn, scene: &Scene) -> Option<Pose> {
    let eye = position(p, scene);
    let rotation = match *t {
        Turn::Arbitrary(v) => unit_quaternion(v)?,
        Turn::Raw(v) => DQuat::from_array(v),
        Turn::LookAt { target, down } => {
            let target = target
                .and_then(|i| scene.clutter.get(i % scene.clutter.len().max(1)))
                .map_or(DVec3::ZERO, |o| o.position);
            let pose = Pose::look_at(eye, target, DVec3::from_array(down));
            // A degenerate look-at (eye on the target, down along the
            // view) has no rotation: fall back to the identity.
            if pose.rotation.is_finite() && pose.rotation.length() > 0.5 {
                pose.rotation
            } else {
                DQuat::IDENTITY
            }
        }
        Turn::Special(i) => [
            DQuat::IDENTITY,
            DQuat::from_rotation_x(std::f64::consts::PI),
            DQuat::from_rotation_y(std::f64::consts::PI),
            DQuat::from_rotation_z(std::f64::consts::PI),
            DQuat::from_xyzw(0.0, 0.0, 0.0, -1.0),
            DQuat::from_rotation_x(std::f64::consts::FRAC_PI_2),
        ][i],
    };
    Some(Pose {
        rotation,
        translation: eye,
    })
}

#[derive(Debug, Clone)]
struct RenderCase {
    renderer: usize,
    camera: (Place, Turn),
    moving_box: Option<(Place, Turn)>,
    frame_index: u64,
}

fn render_case() -> impl Strategy<Value = RenderCase> {
    (
        0usize..3,
        (place(), turn()),
        prop::option::weighted(0.3, (place(), turn())),
        any::<u64>(),
    )
        .prop_map(|(renderer, camera, moving_box, frame_index)| RenderCase {
            renderer,
            camera,
            moving_box,
            frame_index,
        })
}

/// The renderers of the property, built once: the `scene-floor` scene and
/// camera (direct acquisition, 4× multisampling); the report's acquisition
/// with sensor noise on a small odd-sized wide-angle camera with an
/// off-centre principal point; one sample per pixel on a narrow camera.
fn renderers() -> (Scene, Vec<(Renderer, bool)>) {
    let cfg = SceneConfig::default();
    let scene = Scene::from_config(&cfg).unwrap();
    let noisy = Scene::from_config(&SceneConfig {
        acquisition: Acquisition::Report,
        noise_sigma: 3.0,
        ..cfg.clone()
    })
    .unwrap();
    let single = Scene::from_config(&SceneConfig {
        antialias_samples: 1,
        ..cfg
    })
    .unwrap();
    assert_eq!(scene.clutter, noisy.clutter);
    assert_eq!(scene.clutter, single.clutter);
    assert!(!scene.clutter.is_empty() && scene.moving_box.is_some());
    let wide = Intrinsics::new(33, 17, 4.0, 6.0, 3.0, 15.5).unwrap();
    let narrow = Intrinsics::from_hfov(65, 130, 2f64.to_radians()).unwrap();
    let r = vec![
        (
            Renderer::new(Intrinsics::report_default(), &scene).unwrap(),
            false,
        ),
        (Renderer::new(wide, &noisy).unwrap(), true),
        (Renderer::new(narrow, &single).unwrap(), false),
    ];
    (scene, r)
}

fn check_frame(f: &Frame, k: &Intrinsics, noise: bool, scene: &Scene) -> Result<(), TestCaseError> {
    let n = k.width * k.height;
    ensure!(
        f.width() == k.width && f.height() == k.height && f.gray.data.len() == n,
        "gray {}×{} ({} samples) for a {}×{} camera",
        f.width(),
        f.height(),
        f.gray.data.len(),
        k.width,
        k.height
    );
    ensure!(
        f.depth.width == k.width
            && f.depth.height == k.height
            && f.depth.data.len() == n
            && f.ids.len() == n,
        "depth or id buffer of the wrong size"
    );
    let max_gray = if noise { f32::MAX } else { 2.0 * 255.0 };
    for p in 0..n {
        let (g, d, id) = (f.gray.data[p], f.depth.data[p], f.ids[p]);
        ensure!(
            g.is_finite() && (noise || (0.0..=max_gray).contains(&g)),
            "pixel {p}: gray {g}"
        );
        ensure!(d.is_finite() && d >= 0.0, "pixel {p}: depth {d}");
        let known = id == BACKGROUND_ID
            || id == FLOOR_ID
            || id == MOVING_BOX_ID
            || scene.clutter.iter().any(|o| o.id == id);
        ensure!(known, "pixel {p}: unknown id {id}");
        ensure!(
            (id == BACKGROUND_ID) == (d == 0.0),
            "pixel {p}: id {id} with depth {d}"
        );
    }
    Ok(())
}

/// Property 2: any finite camera pose (and box pose) renders a full frame of
/// the camera's size with finite gray levels and depths and known ids.
#[test]
fn renderer_returns_full_finite_frames_for_any_pose() {
    let (scene, rs) = renderers();
    let rs = RefCell::new(rs);
    let frame = RefCell::new(Frame::default());
    check("renderer", RENDER_CASES, render_case(), |c| {
        let (Some(cam), moving_box) = (
            pose(&c.camera.0, &c.camera.1, &scene),
            c.moving_box.as_ref().map(|(p, t)| pose(p, t, &scene)),
        ) else {
            return Ok(()); // the zero 4-vector has no rotation
        };
        let Some(moving_box) = moving_box.map_or(Some(None), |p| p.map(Some)) else {
            return Ok(());
        };
        let mut rs = rs.borrow_mut();
        let (r, noise) = &mut rs[c.renderer];
        let k = *r.intrinsics();
        r.set_frame_index(c.frame_index);
        let mut f = frame.borrow_mut();
        let res = r.render(&cam, moving_box.as_ref(), &mut f);
        let degenerate = [Some(&cam), moving_box.as_ref()]
            .into_iter()
            .flatten()
            .any(|p| p.rotation.length() < 1e-9);
        match res {
            Ok(()) => {
                ensure!(!degenerate, "degenerate rotation rendered");
                check_frame(&f, &k, *noise, &scene)
            }
            Err(RenderError::BadPose) if degenerate => Ok(()),
            Err(e) => Err(TestCaseError::fail(format!("render failed: {e}"))),
        }
    });
}

// ---------------------------------------------------------------------------
// 3. Control laws.

#[derive(Debug, Clone)]
struct LawCase {
    lambda: f64,
    target: [f64; 2],
    obs: Observation,
    current: PanTilt,
}

fn observation() -> impl Strategy<Value = Observation> {
    let foe = (any_finite(), any_finite(), any::<bool>()).prop_map(|(x, y, outside)| {
        Observation::Foe(FoeObservation {
            foe: FocalPoint::new(x, y),
            outside,
        })
    });
    // Ordinary parameters (an approaching camera: a2, a6 around 0.05) or
    // any finite magnitude.
    let param = prop_oneof![2 => -0.2..0.2f64, 1 => any_finite()];
    let affine =
        (prop::array::uniform6(param), any_finite(), any_finite()).prop_map(|(p, a, b)| {
            Observation::Affine(AffineObservation {
                params: AffineParams(p),
                rotation_during: PanTilt::new(a, b),
            })
        });
    prop_oneof![foe, affine]
}

fn law_case() -> impl Strategy<Value = LawCase> {
    (
        any_positive(),
        prop_oneof![
            Just([0.0, 0.0]),
            (any_finite(), any_finite()).prop_map(|(x, y)| [x, y])
        ],
        observation(),
        prop_oneof![
            Just(PanTilt::ZERO),
            (any_finite(), any_finite()).prop_map(|(a, b)| PanTilt::new(a, b))
        ],
    )
        .prop_map(|(lambda, target, obs, current)| LawCase {
            lambda,
            target,
            obs,
            current,
        })
}

/// A law's answer: a finite command and task, or a typed refusal without
/// NaN; the refusal of the wrong observation exactly when it is wrong.
fn check_law_output(
    r: &Result<LawOutput, Degeneracy>,
    kind: LawKind,
    obs: &Observation,
    via: &str,
) -> Result<(), TestCaseError> {
    let what = format!("{} ({via})", kind.name());
    let wrong = !kind.needs().satisfied_by(obs.kind());
    match r {
        Ok(out) => {
            ensure!(!wrong, "{what}: accepted {obs:?}");
            let (dynservo::control::Command::Velocity(w)
            | dynservo::control::Command::Acceleration(w)) = out.command;
            ensure!(
                w.is_finite() && out.task.iter().all(|v| v.is_finite()),
                "{what}: non-finite output {out:?}"
            );
        }
        Err(Degeneracy::WrongObservation { law }) => {
            ensure!(
                wrong && *law == kind.name(),
                "{what}: refused {obs:?} as wrong for {law}"
            )
        }
        Err(d) => {
            ensure!(!wrong, "{what}: wrong observation refused as {d:?}");
            match d {
                Degeneracy::IllConditioned { condition } => {
                    ensure!(!condition.is_nan(), "{what}: {d:?}")
                }
                Degeneracy::NonPositiveW { value } => ensure!(!value.is_nan(), "{what}: {d:?}"),
                Degeneracy::FoeAtInfinity | Degeneracy::NonFinite { .. } => {}
                _ => return Err(TestCaseError::fail(format!("{what}: unexpected {d:?}"))),
            }
        }
    }
    Ok(())
}

/// The trait-level answer of law `kind` (what a caller of
/// [`ControlLaw::compute`] gets without [`Law`]'s wrapper).
fn trait_compute(
    kind: LawKind,
    p: &LawParams,
    obs: &Observation,
    current: PanTilt,
) -> Result<LawOutput, Degeneracy> {
    match kind {
        LawKind::Foe => FoeLaw::compute(p, obs, current),
        LawKind::Accel => AccelLaw::compute(p, obs, current),
        LawKind::Vel20 => Vel20Law::compute(p, obs, current),
        LawKind::Vel22 => Vel22Law::compute(p, obs, current),
    }
}

fn law_property(c: &LawCase) -> Result<(), TestCaseError> {
    for &kind in LawKind::ALL {
        let cfg = LawConfig {
            name: kind,
            lambda: c.lambda,
            target: c.target,
        };
        let law = Law::new(&cfg)
            .map_err(|e| TestCaseError::fail(format!("generated law refused: {e}")))?;
        check_law_output(&law.compute(&c.obs, c.current), kind, &c.obs, "Law")?;
        let p = LawParams {
            lambda: c.lambda,
            target: FocalPoint::new(c.target[0], c.target[1]),
        };
        let r = trait_compute(kind, &p, &c.obs, c.current);
        check_law_output(&r, kind, &c.obs, "ControlLaw")?;
        if let (Ok(out), Observation::Foe(f)) = (&r, &c.obs) {
            check_foe_command_bound(out, f.foe, p.target, c.lambda)?;
        }
    }
    Ok(())
}

/// Eq. 8 bounds the FOE law's command: `L⁻¹ s = (y, −x)/det L` exactly and
/// every entry of `L⁻¹` lies in [−1, 1], so
/// `|(A, B)| ≤ λ (|s|/(1 + |s|²) + √2.5 |s*|)`. A command made of rounding
/// error (the printed product cancelling terms of order `|s|` for a far
/// FOE) breaks it.
fn check_foe_command_bound(
    out: &LawOutput,
    s: FocalPoint,
    target: FocalPoint,
    lambda: f64,
) -> Result<(), TestCaseError> {
    let dynservo::control::Command::Velocity(w) = out.command else {
        return Err(TestCaseError::fail("the FOE law commands a velocity"));
    };
    // |s|/(1 + |s|²) without overflow: |s| = m r with m the larger
    // coordinate and r in [1, √2].
    let m = s.x.abs().max(s.y.abs());
    let shrink = if m == 0.0 {
        0.0
    } else {
        let r = (s.x / m).hypot(s.y / m);
        if m > 1.0 {
            r / ((1.0 / m).powi(2) + r * r) / m
        } else {
            m * r / (1.0 + (m * r).powi(2))
        }
    };
    let bound = lambda * (shrink + 2.5f64.sqrt() * target.norm());
    // Slack: relative rounding, and a few subnormal steps of |s| (times λ).
    ensure!(
        w.norm() <= bound * (1.0 + 1e-8) + lambda * 1e-320 + 1e-300,
        "FOE law: command {w:?} (norm {}) above its bound {bound} for FOE {s:?}, target {target:?}, λ {lambda}",
        w.norm()
    );
    Ok(())
}

/// Property 3: each of the four laws, through [`Law`] and through its
/// [`ControlLaw`] implementation, maps any finite observation, gain and
/// current rotation to a finite command or a typed refusal.
#[test]
fn laws_return_finite_commands_or_typed_refusals() {
    check("laws", LAW_CASES, law_case(), |c| law_property(&c));
}

// ---------------------------------------------------------------------------
// Regressions: the cases the properties found, shrunk, kept explicit.

/// Renders `eye` looking at the world origin with image "down" along
/// `down`, on the `scene-floor` renderer, and checks the frame.
fn render_regression(eye: [f64; 3], down: [f64; 3]) {
    let (scene, mut rs) = renderers();
    let (r, noise) = &mut rs[0];
    let k = *r.intrinsics();
    let cam = Pose::look_at(DVec3::from_array(eye), DVec3::ZERO, DVec3::from_array(down));
    let mut f = Frame::default();
    r.render(&cam, None, &mut f).unwrap();
    check_frame(&f, &k, *noise, &scene).unwrap();
}

/// The camera on the floor plane looking along it: an edge pixel's
/// extrapolated texture coordinates beyond ±2³¹ texels panicked in the
/// scalar bilinear lookup (`attempt to subtract with overflow`).
#[test]
fn regression_camera_on_the_floor_plane_does_not_panic() {
    render_regression(
        [0.00249410724170437, 1.4763563631027994, 0.0],
        [-0.4508780695000882, 0.0, 0.7829494829370169],
    );
}

/// The camera 1 mm above the floor: an edge pixel's shade, extrapolated
/// beyond the floor's horizon, gave a gray level of −3.4·10⁷.
#[test]
fn regression_grazing_view_keeps_gray_levels_in_range() {
    render_regression(
        [-2.7033199245513293, 1e-9, 0.001],
        [0.0, -0.9707510608422006, 0.3298828177745847],
    );
}

/// A frame interval so small that the per-unit-time parameters overflow:
/// `non_finite`, and the robust method's weights are not reported (they
/// were, after the degeneracy).
#[test]
fn regression_overflowing_rates_leave_no_inlier_weights() {
    let k = intrinsics(40, 32, 35.0, 1.0, (0.5, 0.5));
    let pair = PairKind::Moving {
        seed: 5060931213764,
        params: [0.0, 0.0, 0.0, 0.0, 0.0, 0.015474182824281457],
        noise: 0.0,
    };
    let (f0, f1) = render_pair(&pair, &k);
    for &method in Method::ALL {
        let cfg = EstimatorConfig {
            method,
            ..EstimatorConfig::default()
        };
        let mut est = Estimator::new(k, cfg).unwrap();
        // A normal interval first: the robust weights are there.
        est.estimate(&f0, &f1, 1.0, PanTilt::ZERO).unwrap();
        assert_eq!(est.inlier_weights().is_some(), method == Method::Robust);
        let r = est.estimate(&f0, &f1, 5e-324, PanTilt::ZERO);
        match method {
            Method::Foe => assert!(r.is_ok(), "{r:?}"),
            _ => assert!(
                matches!(r, Err(Degeneracy::NonFinite { .. })),
                "{}: {r:?}",
                method.name()
            ),
        }
        assert!(est.inlier_weights().is_none(), "{}", method.name());
    }
}

// ---------------------------------------------------------------------------
// Sweep files: mutated built-in sweeps never panic the plan.

/// Cases of the sweep-file property.
const SWEEP_CASES: u32 = 256;

/// Tokens spliced into sweep files: numbers at the edges, syntax, field
/// names and keys of the sweep schema.
const SWEEP_TOKENS: &[&str] = &[
    "0",
    "-1",
    "1e300",
    "4294967295",
    "nan",
    "inf",
    "0.0",
    "[]",
    "[[grid]]",
    "[[random]]",
    "[report]",
    "\"",
    "=",
    ",",
    "]",
    "{",
    "}",
    "\n",
    "steps = 0",
    "steps = 1000001",
    "scale = \"log\"",
    "from = 0.0",
    "values = []",
    "fields = []",
    "field = \"scenario\"",
    "field = \"law.lambda\"",
    "field = \"robot_loop.offset_deg[5]\"",
    "field = \"a..b\"",
    "misalignment_deg = [89.9, 0.0]",
    "uniform = [1.0, 0.0]",
    "samples = 0",
    "repeats = 3",
    "labels = [\"x\"]",
    "map = [\"kinematic.z0\", \"nope\"]",
    "x = \"\"",
    "base = \"nope\"",
    "base = \"../sweeps/basin-robot.toml\"",
    "\"scene.seed\" = 1",
];

#[test]
fn mutated_sweep_files_are_errors_or_plans_never_panics() {
    let seeds: Vec<String> = dynservo::study::builtin::BUILTIN
        .iter()
        .map(|(_, t)| t.to_string())
        .collect();
    let strategy = (
        0..seeds.len(),
        proptest::collection::vec((any::<u16>(), 0usize..12, 0..SWEEP_TOKENS.len()), 1..5),
    );
    let outcomes = RefCell::new((0usize, 0usize));
    check("sweep files", SWEEP_CASES, strategy, |(seed, edits)| {
        let mut text = seeds[seed].clone();
        for (at, cut, tok) in edits {
            let mut at = at as usize % (text.len() + 1);
            while !text.is_char_boundary(at) {
                at -= 1;
            }
            let mut end = (at + cut).min(text.len());
            while !text.is_char_boundary(end) {
                end += 1;
            }
            text.replace_range(at..end, SWEEP_TOKENS[tok]);
        }
        let r = std::panic::catch_unwind(|| dynservo::fuzzing::sweep(text.as_bytes()));
        ensure!(r.is_ok(), "panicked on:\n{text}");
        let mut o = outcomes.borrow_mut();
        match r.unwrap() {
            Some(Ok(_)) => o.0 += 1,
            _ => o.1 += 1,
        }
        Ok(())
    });
    let (plans, errors) = outcomes.into_inner();
    // Both outcomes are exercised (a mutation that never parses proves little).
    assert!(plans > 10 && errors > 10, "{plans} plans, {errors} errors");
}
