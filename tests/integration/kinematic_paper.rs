//! The report's simulations (§6.1, Figs. 7–10) and the deep-scene finding.

use crate::common::{column, run_builtin, tmpdir};
use dynservo::camera::Intrinsics;
use dynservo::control::{Law, LawConfig, LawKind};
use dynservo::servo::ControlLoop;
use dynservo::servo::{ControlConfig, ControlMode};
use dynservo::world::{KinematicConfig, KinematicWorld};

#[test]
fn fig7_foe_clipped_then_aligned() {
    let d = tmpdir("fig7");
    let s = run_builtin("paper-fig7-foe", &d);
    let csv = d.join("paper-fig7-foe.csv");
    let (a, b) = (column(&csv, "A"), column(&csv, "B"));
    let (fx, fy) = (column(&csv, "foe_x"), column(&csv, "foe_y"));
    let k = Intrinsics::report_default();
    let (x0, x1, y0, y1) = k.focal_bounds();
    let on_border = |i: usize| {
        let e = 1e-9;
        (fx[i] - x0).abs() < e
            || (fx[i] - x1).abs() < e
            || (fy[i] - y0).abs() < e
            || (fy[i] - y1).abs() < e
    };
    // The FOE starts outside: the observation is on the border and the
    // command is constant (clipped) while it stays there.
    let clipped: Vec<usize> = (0..a.len()).take_while(|&i| on_border(i)).collect();
    assert!(
        clipped.len() >= 5,
        "FOE on the border for {} ticks",
        clipped.len()
    );
    for &i in &clipped {
        assert!(
            (a[i] - a[0]).abs() < 1e-12 && (b[i] - b[0]).abs() < 1e-12,
            "tick {i} not clipped"
        );
    }
    // Then it moves (no longer clipped) and the angle goes to zero.
    let after = clipped.len();
    assert!((a[after + 1] - a[0]).abs() > 1e-4);
    assert!(s.converged, "{s:?}");
    assert!(
        s.final_angle_deg < 1e-3,
        "final angle {}",
        s.final_angle_deg
    );
}

#[test]
fn fig8_accel_pulled_to_fixation_then_reversed() {
    let d = tmpdir("fig8");
    let s = run_builtin("paper-fig8-accel", &d);
    let csv = d.join("paper-fig8-accel.csv");
    let te = column(&csv, "task_error");
    // First minimum within 20 ticks …
    let (imin, &emin) = te[..20]
        .iter()
        .enumerate()
        .min_by(|x, y| x.1.total_cmp(y.1))
        .unwrap();
    assert!(imin > 0 && imin < 19, "first minimum at {imin}");
    assert!(emin < 0.05 * te[0], "minimum {emin} vs start {}", te[0]);
    // … then the task function rises again.
    let later_max = te[imin..].iter().cloned().fold(0.0, f64::max);
    assert!(
        later_max > 10.0 * emin,
        "no rise after the minimum: {later_max} vs {emin}"
    );
    // The camera ends aligned backwards.
    assert!(
        s.final_angle_deg >= 175.0,
        "final angle {}",
        s.final_angle_deg
    );
    assert!(
        s.final_translation[2] < 0.0,
        "W = {}",
        s.final_translation[2]
    );
    assert_eq!(s.status, "reversed");
    // Regression pin.
    assert!(
        (s.final_angle_deg - 179.75).abs() < 0.05,
        "final angle {}",
        s.final_angle_deg
    );
}

#[test]
fn fig9_vel20_overshoots_then_aligns() {
    let d = tmpdir("fig9");
    let s = run_builtin("paper-fig9-vel20", &d);
    let te = column(&d.join("paper-fig9-vel20.csv"), "task_error");
    let peak = te.iter().cloned().fold(0.0, f64::max);
    assert!(
        peak > 1.5 * te[0],
        "no overshoot: peak {peak} vs initial {}",
        te[0]
    );
    assert!(te.last().unwrap() < &(0.01 * te[0]));
    assert!(s.converged && s.final_angle_deg < 0.01, "{s:?}");
}

#[test]
fn fig10_vel22_decreases_monotonically() {
    let d = tmpdir("fig10");
    let s = run_builtin("paper-fig10-vel22", &d);
    let te = column(&d.join("paper-fig10-vel22.csv"), "task_error");
    let mut i = 0;
    while te[i] >= 0.01 * te[0] {
        assert!(
            te[i + 1] < te[i],
            "task norm rose at tick {i}: {} → {}",
            te[i],
            te[i + 1]
        );
        i += 1;
    }
    assert!(i < 60, "below 1% only at tick {i}");
    assert!(s.converged && s.final_angle_deg < 1e-4, "{s:?}");
}

#[test]
fn deep_scene_vel20_does_not_converge() {
    let d = tmpdir("deep");
    let s = run_builtin("vel20-deep-scene", &d);
    assert!(!s.converged, "{s:?}");
    assert!(
        s.final_angle_deg > 10.0,
        "final angle {}",
        s.final_angle_deg
    );
    // The loss of W is recorded as a typed status, never NaN.
    assert!(
        s.status.starts_with("degenerate:non_positive_w"),
        "{}",
        s.status
    );
    let text = std::fs::read_to_string(d.join("vel20-deep-scene.csv")).unwrap();
    assert!(!text.to_lowercase().contains("nan"));
}

/// Runs Eq. 20 in continuous control at depth `z0` from `t0` and says whether it aligns.
fn vel20_converges(z0: f64, t0: [f64; 3]) -> bool {
    let cfg = KinematicConfig {
        z0,
        t0,
        substeps: 1,
        ..KinematicConfig::default()
    };
    let law = Law::new(&LawConfig {
        name: LawKind::Vel20,
        lambda: 0.05,
        target: [0.0, 0.0],
    })
    .unwrap();
    let control = ControlConfig {
        mode: ControlMode::Continuous,
        iterations: 3000,
        ..ControlConfig::default()
    };
    let mut w = KinematicWorld::new(&cfg, Intrinsics::report_default()).unwrap();
    let run = ControlLoop::new(&law, &control)
        .run(&mut w, &mut ())
        .unwrap();
    run.final_angle_deg < 0.1
}

/// The depth at which Eq. 20 stops aligning from `t0`, by bisection.
fn vel20_limit(t0: [f64; 3]) -> f64 {
    let (mut lo, mut hi) = (50.0, 300.0);
    assert!(vel20_converges(lo, t0) && !vel20_converges(hi, t0));
    for _ in 0..14 {
        let mid = 0.5 * (lo + hi);
        if vel20_converges(mid, t0) {
            lo = mid
        } else {
            hi = mid
        }
    }
    0.5 * (lo + hi)
}

#[test]
fn vel20_stability_limit() {
    // Linearised analysis (docs/scenarios.md): locally unstable when
    // λ τc > 1, i.e. Z0 > |T| / λ = sqrt(72) / 0.05 = 169.7. Started 5.5° off
    // the translation the bisection finds it.
    let predicted = 72f64.sqrt() / 0.05;
    let near = [0.2, 0.8, (72.0f64 - 0.68).sqrt()];
    let local = vel20_limit(near);
    assert!(
        (local - predicted).abs() < 0.01 * predicted,
        "local limit at Z0 = {local}, predicted {predicted}"
    );
    // From Fig. 9's start (76° off) the large first commands drive W below
    // zero much earlier: the basin of attraction ends near Z0 = 125.
    let global = vel20_limit([2.0, 8.0, 2.0]);
    assert!(
        (global - 125.2).abs() < 1.0,
        "limit from T0 = [2, 8, 2] at Z0 = {global}"
    );
}

#[test]
fn discrete_and_continuous_agree_for_vel22_at_the_goal() {
    // Both modes align; discrete mode makes Eq. 22 identical to Eq. 20.
    for mode in [ControlMode::Discrete, ControlMode::Continuous] {
        let law = Law::new(&LawConfig {
            name: LawKind::Vel22,
            lambda: 0.1,
            target: [0.0, 0.0],
        })
        .unwrap();
        let control = ControlConfig {
            mode,
            ..ControlConfig::default()
        };
        let mut w =
            KinematicWorld::new(&KinematicConfig::default(), Intrinsics::report_default()).unwrap();
        let run = ControlLoop::new(&law, &control)
            .run(&mut w, &mut ())
            .unwrap();
        assert!(
            run.final_angle_deg < 0.01,
            "{mode:?}: {}",
            run.final_angle_deg
        );
    }
}

#[test]
fn recording_holds_the_figure() {
    let d = tmpdir("rrd");
    let s = run_builtin("paper-fig10-vel22", &d);
    let ins = dynservo::record::inspect::read(&d.join("paper-fig10-vel22.rrd")).unwrap();
    assert_eq!(ins.iterations, 100);
    let fa = ins.final_angle_deg().unwrap();
    assert!(
        (fa - s.final_angle_deg).abs() < 1e-9,
        "{fa} vs {}",
        s.final_angle_deg
    );
    for e in [
        "plots/translation/U",
        "plots/rotation/B",
        "plots/task/norm",
        "plots/affine/a1",
        "scenario",
    ] {
        assert!(ins.entities.contains(e), "missing {e}: {:?}", ins.entities);
    }
    // The task-function series read back decreases monotonically like the CSV.
    let norm = ins.series("plots/task/norm").unwrap();
    assert_eq!(norm.len(), 100);
    assert!(norm.windows(2).take(20).all(|w| w[1].1 < w[0].1));
    let csv = column(&d.join("paper-fig10-vel22.csv"), "task_error");
    for (i, (_, v)) in norm.iter().enumerate() {
        assert!((v - csv[i]).abs() <= 1e-12 * csv[i].abs().max(1.0));
    }
}

#[test]
fn same_scenario_same_numbers() {
    let d1 = tmpdir("det1");
    let d2 = tmpdir("det2");
    run_builtin("paper-fig9-vel20", &d1);
    run_builtin("paper-fig9-vel20", &d2);
    let a = std::fs::read(d1.join("paper-fig9-vel20.csv")).unwrap();
    let b = std::fs::read(d2.join("paper-fig9-vel20.csv")).unwrap();
    assert_eq!(a, b);
}

/// Regression pins: the final angle and status of every kinematic scenario.
/// The values are the `final_angle_deg` of `dynservo run NAME --json` at
/// commit b764ede (before the control-loop redesign, reproduced to the last
/// bit since); the tolerance is relative, 10⁻⁶ of the value (Fig. 10 ends
/// at exactly 0).
#[test]
fn final_angles_are_pinned() {
    let pins: [(&str, f64, &str); 5] = [
        ("paper-fig7-foe", 1.207_418_269_725_733_3e-6, "converged"),
        ("paper-fig8-accel", 179.752_034_616_260_86, "reversed"),
        ("paper-fig9-vel20", 1.113_076_592_010_381_2e-3, "converged"),
        ("paper-fig10-vel22", 0.0, "converged"),
        (
            "vel20-deep-scene",
            113.538_070_120_047_55,
            "degenerate:non_positive_w",
        ),
    ];
    for (name, angle, status) in pins {
        let tol = 1e-6 * angle;
        let d = tmpdir(&format!("pin-{name}"));
        let s = run_builtin(name, &d);
        assert!(
            (s.final_angle_deg - angle).abs() <= tol,
            "{name}: {} vs pinned {angle}",
            s.final_angle_deg
        );
        assert_eq!(s.status, status, "{name}");
    }
}
