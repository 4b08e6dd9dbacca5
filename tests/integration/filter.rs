//! The temporal filter of issue 13 (`[estimator.filter]`, src/filter) on
//! the robot runs: the targets pinned as regression tests. Each run is
//! deterministic; "time to 2°" is `study::exec::time_to_within` (the
//! simulated time from which the angle stays below 2°).

use dynservo::run::{prepare, BuiltWorld};
use dynservo::scenario;
use dynservo::servo::{ControlLoop, RunOutcome};
use dynservo::study::exec::time_to_within;

/// Runs a built-in, or its text with `[estimator.filter]` switched on.
fn outcome(name: &str, filter: bool) -> RunOutcome {
    let mut loaded = scenario::load(name).unwrap();
    loaded.scenario.estimator.filter.enabled |= filter;
    let (v, w) = prepare(loaded).unwrap();
    let BuiltWorld::Robot(mut exp) = w else {
        panic!("{name} is not a robot scenario")
    };
    ControlLoop::new(v.law(), &v.scenario().control)
        .run(exp.as_mut(), &mut ())
        .unwrap()
}

/// Issue 13's targets for the continuous run: final angle ≤ 0.3° (it was
/// 0.77° unfiltered) without slowing the time to 2° by more than 20%.
#[test]
fn the_filtered_continuous_run_reaches_the_target() {
    let raw = outcome("robot-vel22-continuous", false);
    let fil = outcome("robot-vel22-continuous-filtered", false);
    assert!(
        fil.final_angle_deg <= 0.3,
        "filtered final angle {}°",
        fil.final_angle_deg
    );
    assert!(
        raw.final_angle_deg > 0.5,
        "unfiltered {}°",
        raw.final_angle_deg
    );
    let (tr, tf) = (time_to_within(&raw).unwrap(), time_to_within(&fil).unwrap());
    assert!(tf <= 1.2 * tr, "time to 2°: {tf} s filtered vs {tr} s");
}

/// The moving-box run (discrete control) is still converging when its 60
/// iterations end: the filter cannot speed the law up, and it misses the
/// 0.3° target (0.72° against 0.69°, measured). Pinned: within 5% of the
/// unfiltered final angle and time to 2°.
#[test]
fn the_filtered_moving_box_run_is_close_to_the_unfiltered_one() {
    let raw = outcome("robot-vel22-moving-box", false);
    let fil = outcome("robot-vel22-moving-box-filtered", false);
    assert!(
        fil.final_angle_deg <= 1.05 * raw.final_angle_deg,
        "{} vs {}",
        fil.final_angle_deg,
        raw.final_angle_deg
    );
    let (tr, tf) = (time_to_within(&raw).unwrap(), time_to_within(&fil).unwrap());
    assert!(tf <= 1.05 * tr, "time to 2°: {tf} s filtered vs {tr} s");
}

/// Discrete control (no rotation in the pair: the rotation gain is not
/// observable, the estimator's errors are a slowly varying bias a filter
/// cannot remove): with the filter on, the final angle is within 5%
/// (0.290° against 0.278°, measured) and the time to 2° within 5%.
#[test]
fn discrete_runs_are_about_the_same_with_the_filter() {
    for name in ["robot-vel22-discrete", "robot-vel20-discrete"] {
        let raw = outcome(name, false);
        let fil = outcome(name, true);
        assert_eq!(fil.status, raw.status, "{name}");
        assert!(
            fil.final_angle_deg <= 1.05 * raw.final_angle_deg,
            "{name}: {} vs {}",
            fil.final_angle_deg,
            raw.final_angle_deg
        );
        let (tr, tf) = (time_to_within(&raw).unwrap(), time_to_within(&fil).unwrap());
        assert!(tf <= 1.05 * tr, "{name}: time to 2°: {tf} s vs {tr} s");
    }
}

/// A bad `[estimator.filter]` field is a located error (file, line,
/// column, field; exit 2), from `validate` as from `run`.
#[test]
fn bad_filter_fields_are_located_errors() {
    let base = dynservo::scenario::builtin::get("robot-vel22-continuous-filtered").unwrap();
    for (line, field) in [
        ("gate = -1.0", "estimator.filter.gate"),
        (
            "process_noise = [0.0, 1e-4]",
            "estimator.filter.process_noise[0]",
        ),
        ("reset_after = 0", "estimator.filter.reset_after"),
        (
            "measurement_inflation = 0.5",
            "estimator.filter.measurement_inflation",
        ),
    ] {
        let d = crate::common::tmpdir(&format!("filter-bad-{}", line.len()));
        let text = format!("{base}{line}\n");
        let n = text.lines().count();
        std::fs::write(d.join("bad.toml"), &text).unwrap();
        let out = crate::common::dynservo(&["validate", "bad.toml"], &d);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{line}: {err}");
        assert!(
            err.contains(&format!("bad.toml:{n}:")) && err.contains(field),
            "{line}: {err}"
        );
    }
}
