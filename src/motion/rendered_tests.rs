//! End-to-end tests of renderer plus estimator (issue 4): pairs rendered by
//! [`crate::render::Renderer`] from the default scene (inclined floor with
//! clutter) seen by the default camera, the second pose moved by a known
//! small translation and rotation. The truth is the planar flow of the floor
//! (Eqs. 10, 12, 13 with `Z0` the depth on the optical axis and `γ1, γ2` from
//! the floor normal in the camera frame), cross-checked against a
//! least-squares fit of [`crate::render::exact_flow`].

use super::quadratic::{planar_parameters, quadratic_flow_at};
use super::*;
use crate::camera::{FocalPoint, Pose};
use crate::render::{exact_flow, FlowField, Frame, Renderer};
use crate::scene::{default_camera_pose, Scene, SceneConfig, FLOOR_ID};
use glam::{DQuat, DVec3};
use nalgebra::{SMatrix, SVector};

/// Camera motion per frame in the camera frame of the first pose:
/// translation `(U, V, W)` (m) and rotation `(A, B, C)` (rad, Eq. 10).
#[derive(Debug, Clone, Copy)]
struct Motion {
    t: [f64; 3],
    w: [f64; 3],
}

fn moved(p0: &Pose, m: Motion) -> Pose {
    let t = DVec3::from_array(m.t);
    let w = DVec3::from_array(m.w);
    Pose {
        rotation: (p0.rotation * DQuat::from_scaled_axis(w)).normalize(),
        translation: p0.translation + p0.rotation * t,
    }
}

/// Floor `z = 0` (world) in the camera frame of `p`: `(Z0, [γ1, γ2])` of
/// `Z = Z0 + γ1 X + γ2 Y` (Eq. 12).
fn floor_plane(p: &Pose) -> (f64, [f64; 2]) {
    // n_c · P = d with n_c = R⁻¹ e_z and d = −(camera height).
    let n = p.rotation.inverse() * DVec3::Z;
    let d = -p.translation.z;
    (d / n.z, [-n.x / n.z, -n.y / n.z])
}

fn scene_config(with_box: bool, noise: f64) -> SceneConfig {
    let mut c = SceneConfig::default();
    c.moving_box.enabled = with_box;
    c.noise_sigma = noise;
    c
}

struct Pair {
    k: Intrinsics,
    f0: Frame,
    f1: Frame,
    p0: Pose,
    p1: Pose,
    box0: Option<Pose>,
    box1: Option<Pose>,
}

/// Renders the pair; `box_shift` (world, m) moves the pulled box between
/// the frames (scene with the box), `None` renders the scene without it.
fn render_pair(m: Motion, box_shift: Option<DVec3>, noise: f64) -> Pair {
    let cfg = scene_config(box_shift.is_some(), noise);
    let scene = Scene::from_config(&cfg).unwrap();
    let k = crate::scene::default_intrinsics();
    let mut r = Renderer::new(k, &scene).unwrap();
    let p0 = default_camera_pose();
    let p1 = moved(&p0, m);
    let box0 = scene.moving_box.map(|b| b.start_pose);
    let box1 = box0.map(|b| Pose {
        translation: b.translation + box_shift.unwrap_or_default(),
        ..b
    });
    let (mut f0, mut f1) = (Frame::new(&k), Frame::new(&k));
    r.set_frame_index(0);
    r.render(&p0, box0.as_ref(), &mut f0).unwrap();
    r.render(&p1, box1.as_ref(), &mut f1).unwrap();
    Pair {
        k,
        f0,
        f1,
        p0,
        p1,
        box0,
        box1,
    }
}

/// The exact `(a1 … a6, q1, q2)` per frame of the floor for `m`.
fn floor_truth(p0: &Pose, m: Motion) -> (AffineParams, [f64; 2]) {
    let (z0, g) = floor_plane(p0);
    planar_parameters(m.t, m.w, z0, g)
}

/// Least-squares fit of the quadratic model to the exact flow of the pixels
/// with id `only` (all valid pixels when `None`).
fn fit_exact_flow(p: &Pair, only: Option<u16>) -> (AffineParams, [f64; 2]) {
    let mut flow = FlowField::default();
    exact_flow(
        &p.k,
        &p.f0,
        &p.p0,
        &p.p1,
        p.box0.as_ref(),
        p.box1.as_ref(),
        &mut flow,
    )
    .unwrap();
    let mut n = SMatrix::<f64, 8, 8>::zeros();
    let mut b = SVector::<f64, 8>::zeros();
    for j in 0..p.k.height {
        for i in 0..p.k.width {
            let s = j * p.k.width + i;
            if !flow.valid[s] || only.is_some_and(|id| p.f0.ids[s] != id) {
                continue;
            }
            let f = p.k.pixel_centre_focal(i, j);
            let (x, y) = (f.x, f.y);
            let ru = SVector::<f64, 8>::from([1.0, x, y, 0.0, 0.0, 0.0, x * x, x * y]);
            let rv = SVector::<f64, 8>::from([0.0, 0.0, 0.0, 1.0, x, y, x * y, y * y]);
            n += ru * ru.transpose() + rv * rv.transpose();
            b += ru * flow.dx.data[s] as f64 + rv * flow.dy.data[s] as f64;
        }
    }
    let t = n.cholesky().unwrap().solve(&b);
    (
        AffineParams([t[0], t[1], t[2], t[3], t[4], t[5]]),
        [t[6], t[7]],
    )
}

/// Largest floor displacement (pixels) of `(a, q)` over the image.
fn max_disp(k: &Intrinsics, a: &AffineParams, q: [f64; 2]) -> f64 {
    let (x0, x1, y0, y1) = k.focal_bounds();
    let mut m: f64 = 0.0;
    for gy in 0..=4 {
        for gx in 0..=4 {
            let x = x0 + (x1 - x0) * gx as f64 / 4.0;
            let y = y0 + (y1 - y0) * gy as f64 / 4.0;
            let (u, v) = quadratic_flow_at(a, q, FocalPoint::new(x, y));
            m = m.max((k.fx * u).hypot(k.fy * v));
        }
    }
    m
}

fn run(method: Method, model: MotionModel, p: &Pair) -> Estimate {
    let mut e = Estimator::new(
        p.k,
        EstimatorConfig {
            method,
            model,
            ..Default::default()
        },
    )
    .unwrap();
    e.estimate(&p.f0.gray, &p.f1.gray, 1.0, PanTilt::ZERO)
        .unwrap()
}

/// `max(|Δa1|, |Δa4|)` and the issue-3 tolerance `3% |(a1, a4)| + 5e-5`.
fn a14_error(est: &AffineParams, truth: &AffineParams) -> (f64, f64) {
    let e = (est.a1() - truth.a1())
        .abs()
        .max((est.a4() - truth.a4()).abs());
    (e, 0.03 * truth.a1().hypot(truth.a4()) + 5e-5)
}

/// Motions of the floor tests: mostly forward (as in the servo loop, where
/// `W` dominates and the affine `a4` is biased by `−W γ2 <y²>/Z0`), with
/// small lateral components and a small rotation.
const MOTIONS: [Motion; 3] = [
    Motion {
        t: [0.0004, 0.0003, 0.004],
        w: [0.0, 0.0, 0.0],
    },
    Motion {
        t: [-0.0006, 0.0008, 0.003],
        w: [0.0003, -0.0002, 0.0005],
    },
    Motion {
        t: [0.0008, -0.0004, 0.0035],
        w: [-0.0002, 0.0003, -0.0004],
    },
];

#[test]
fn floor_plane_of_the_default_camera() {
    // 60° between optical axis and floor, 1 m along the axis.
    let (z0, g) = floor_plane(&default_camera_pose());
    assert!((z0 - 1.0).abs() < 1e-9, "Z0 {z0}");
    assert!(g[0].abs() < 1e-9, "γ1 {}", g[0]);
    // Image down is towards the floor: nearer at the bottom (y > 0), so
    // Z = Z0 + γ2 Y with γ2 = −cot 60°.
    let want = -(60f64.to_radians().tan()).recip();
    assert!((g[1] - want).abs() < 1e-9, "γ2 {} vs {want}", g[1]);
}

/// Both motion models, plain and robust, against the analytic planar flow
/// of the rendered floor. (The name once claimed that the quadratic model
/// removes the affine model's `q2 <y²>` bias on `a4`; it cannot show that
/// here: summed over the three motions the robust `|Δa4|` is 4.8e-5 for the
/// affine model and 5.0e-5 for the quadratic one, and on a bare, noise-free
/// floor the two differ by less than their scatter (2–3e-5) too. The bias
/// itself is checked on exact derivatives in
/// `quadratic::tests::exact_quadratic_constraints_are_recovered_and_affine_is_biased`.)
#[test]
fn rendered_floor_estimates_meet_the_tolerance_with_both_models() {
    let mut worst = [0f64; 4]; // error / tolerance: LS affine, LS quad, robust affine, robust quad
    let mut a4_worst_quad = 0f64; // robust quadratic |Δa4| / tolerance
    for (n, &m) in MOTIONS.iter().enumerate() {
        let p = render_pair(m, None, 1.0);
        let (truth, tq) = floor_truth(&p.p0, m);
        assert!(max_disp(&p.k, &truth, tq) <= 1.0, "motion {n} too large");
        // The analytic planar flow agrees with the renderer's exact flow.
        let (ef, eq) = fit_exact_flow(&p, Some(FLOOR_ID));
        let (de, _) = a14_error(&ef, &truth);
        eprintln!("motion {n}: exact-flow fit vs analytic a1/a4 {de:.2e}, q {eq:?} vs {tq:?}");
        assert!(de < 2e-5, "motion {n}: exact-flow fit {ef:?} vs {truth:?}");
        // q1 and q2 within 2% (+1e-6; measured within 0.8% for q2 and 0.7%
        // for the non-zero q1 of motions 1 and 2).
        for c in 0..2 {
            assert!(
                (eq[c] - tq[c]).abs() < 0.02 * tq[c].abs() + 1e-6,
                "q{}: {eq:?} {tq:?}",
                c + 1
            );
        }
        // The clutter barely moves the whole image's exact flow off the
        // floor's, so comparing whole-image estimates with the floor truth
        // is fair: measured max(|Δa1|, |Δa4|) = 0.11, 0.15, 0.14 of the
        // tolerance for the three motions; asserted ≤ 0.25.
        let (af, _) = fit_exact_flow(&p, None);
        let (de_all, tol) = a14_error(&af, &truth);
        eprintln!(
            "motion {n}: exact-flow fit all valid pixels Δa1 {:.2e} Δa4 {:.2e} ({:.2} of the tolerance)",
            af.a1() - truth.a1(),
            af.a4() - truth.a4(),
            de_all / tol
        );
        assert!(
            de_all <= 0.25 * tol,
            "motion {n}: whole-image exact flow off the floor's by {de_all:.2e} (tolerance {tol:.1e})"
        );
        let mut line = String::new();
        let cases = [
            (Method::Affine, MotionModel::Affine),
            (Method::Affine, MotionModel::Quadratic),
            (Method::Robust, MotionModel::Affine),
            (Method::Robust, MotionModel::Quadratic),
        ];
        for (c, &(method, model)) in cases.iter().enumerate() {
            let e = run(method, model, &p);
            let a = e.affine.unwrap();
            let (err, tol) = a14_error(&a, &truth);
            worst[c] = worst[c].max(err / tol);
            if method == Method::Robust && model == MotionModel::Quadratic {
                a4_worst_quad = a4_worst_quad.max((a.a4() - truth.a4()).abs() / tol);
            }
            assert_eq!(e.quadratic.is_some(), model == MotionModel::Quadratic);
            line += &format!(
                " {method:?}/{model:?}: Δa1 {:+.2e} Δa4 {:+.2e} (tol {tol:.1e});",
                a.a1() - truth.a1(),
                a.a4() - truth.a4()
            );
        }
        eprintln!(
            "rendered floor motion {n}: a1 {:.3e} a4 {:.3e} q2 {:.2e};{line}",
            truth.a1(),
            truth.a4(),
            tq[1]
        );
    }
    eprintln!("error/tolerance worst: LS affine {:.2}, LS quadratic {:.2}, robust affine {:.2}, robust quadratic {:.2}", worst[0], worst[1], worst[2], worst[3]);
    // Pinned (measured with clutter, σ = 1, the default dense floor
    // texture): the robust estimators within the issue-3 tolerance (affine
    // 0.44, quadratic 0.49); the single-step plain LS within 1.5× of it
    // (affine 1.16, quadratic 1.27: biased by the displacement, §5.3). The
    // q2 <y²> bias of the affine model (≈ 5e-5 on a4 on a bare floor with
    // the old low-contrast texture) is below the estimation noise here.
    assert!(a4_worst_quad <= 1.0, "robust quadratic a4: {a4_worst_quad}");
    assert!(worst[2] <= 1.0, "robust affine misses the tolerance");
    assert!(worst[3] <= 1.0, "robust quadratic misses the tolerance");
    assert!(
        worst[0] <= 1.5 && worst[1] <= 1.5,
        "plain LS beyond 1.5× the tolerance"
    );
}

#[test]
fn rendered_moving_box_robust_keeps_the_background_plain_ls_does_not() {
    // The pulled box, enlarged to about 10% of the image, moves 8 mm
    // sideways (about 2.3 px) while the camera moves forward.
    let m = MOTIONS[0];
    let mut cfg = scene_config(true, 1.0);
    cfg.moving_box.half_extents = [0.075, 0.065, 0.05];
    let scene = Scene::from_config(&cfg).unwrap();
    let k = crate::scene::default_intrinsics();
    let mut r = Renderer::new(k, &scene).unwrap();
    let p0 = default_camera_pose();
    let p1 = moved(&p0, m);
    let b0 = scene.moving_box.unwrap().start_pose;
    let b1 = Pose {
        translation: b0.translation + DVec3::new(0.0, 0.008, 0.0),
        ..b0
    };
    let (mut f0, mut f1) = (Frame::new(&k), Frame::new(&k));
    r.render(&p0, Some(&b0), &mut f0).unwrap();
    r.render(&p1, Some(&b1), &mut f1).unwrap();
    let area = f0
        .ids
        .iter()
        .filter(|&&i| i == crate::scene::MOVING_BOX_ID)
        .count() as f64
        / f0.ids.len() as f64;
    let (truth, _) = floor_truth(&p0, m);
    let p = Pair {
        k,
        f0,
        f1,
        p0,
        p1,
        box0: Some(b0),
        box1: Some(b1),
    };
    let mut ratio = [0f64; 4];
    for (c, (method, model)) in [
        (Method::Affine, MotionModel::Quadratic),
        (Method::Robust, MotionModel::Quadratic),
        (Method::Affine, MotionModel::Affine),
        (Method::Robust, MotionModel::Affine),
    ]
    .into_iter()
    .enumerate()
    {
        let a = run(method, model, &p).affine.unwrap();
        let (e, tol) = a14_error(&a, &truth);
        ratio[c] = e / tol;
        eprintln!(
            "moving box ({:.1}% of the image) {method:?}/{model:?}: Δa1 {:+.2e} Δa4 {:+.2e}, error/tolerance {:.2}",
            100.0 * area,
            a.a1() - truth.a1(),
            a.a4() - truth.a4(),
            ratio[c]
        );
    }
    // Measured error/tolerance: plain LS 13.9 (quadratic) and 12.3
    // (affine), robust 0.66 (quadratic) and 0.04 (affine).
    assert!(area > 0.06, "box covers {area}");
    assert!(ratio[1] <= 1.0, "robust quadratic lost the background");
    assert!(ratio[3] <= 1.0, "robust affine lost the background");
    assert!(ratio[0] > 1.0, "plain LS quadratic not biased by the box");
    assert!(ratio[2] > 1.0, "plain LS affine not biased by the box");
}

/// Sign-count FOE on rendered pure translations (floor, clutter): the error
/// (focal units) for FOEs at the centre and ±0.05 focal units off it.
fn rendered_foe_errors(cfg: FoeConfig) -> Vec<(FocalPoint, FocalPoint)> {
    let k = crate::scene::default_intrinsics();
    let mut est = Estimator::new(
        k,
        EstimatorConfig {
            method: Method::Foe,
            foe: cfg,
            ..Default::default()
        },
    )
    .unwrap();
    let w = 0.004;
    [
        (0.0, 0.0),
        (0.05, 0.0),
        (-0.05, 0.0),
        (0.0, 0.05),
        (0.0, -0.05),
        (0.05, -0.05),
    ]
    .iter()
    .map(|&(xf, yf)| {
        let m = Motion {
            t: [w * xf, w * yf, w],
            w: [0.0; 3],
        };
        let p = render_pair(m, None, 1.0);
        let e = est
            .estimate(&p.f0.gray, &p.f1.gray, 1.0, PanTilt::ZERO)
            .unwrap();
        let Observation::Foe(f) = e.observation else {
            panic!("expected an FOE")
        };
        (FocalPoint::new(xf, yf), f.foe)
    })
    .collect()
}

#[test]
fn rendered_sign_count_foe_accuracy() {
    let report = FoeConfig {
        spatial_quantile: false,
        ..Default::default()
    };
    let cone = FoeConfig {
        axis_cone_deg: 30.0,
        ..Default::default()
    };
    let k = crate::scene::default_intrinsics();
    let (wi, _) = k.focal_size();
    // Pinned, worst error as a fraction of the image width (measured:
    // default 4.0% = 0.025 focal units ≈ 1.4°, report 3.4%, cone 30° 1.2%):
    // each asserted within about 1.5× of its figure. With the default the
    // error is mostly a shrinkage towards the image centre (the off-centre
    // FOEs come out at 64–89% of their offset: the sign-count bias of
    // Appendix 1); the axis cone removes most of it.
    for (name, cfg, limit) in [
        ("default", FoeConfig::default(), 0.06),
        ("report", report, 0.05),
        ("cone 30°", cone, 0.02),
    ] {
        let r = rendered_foe_errors(cfg);
        let mut s = String::new();
        let mut worst = 0f64;
        for (t, f) in &r {
            let e = (f.x - t.x).hypot(f.y - t.y);
            worst = worst.max(e);
            s += &format!(" ({:+.3},{:+.3})→({:+.4},{:+.4})", t.x, t.y, f.x, f.y);
        }
        eprintln!(
            "rendered FOE {name}: worst error {worst:.4} focal ({:.1}% of width);{s}",
            100.0 * worst / wi
        );
        assert!(
            worst < limit * wi,
            "{name} FOE error {worst} focal units ({:.1}% of the width, limit {:.0}%)",
            100.0 * worst / wi,
            100.0 * limit
        );
    }
}
