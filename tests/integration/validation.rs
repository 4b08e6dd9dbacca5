//! Whole, early validation: `validate` reports exactly what `run` would,
//! a run refused on bad input writes no file, and the world's own stop
//! statuses (`too_close`, `joint_limit:<j>`) are reached and reported.

use crate::common::{dynservo, f64s, tmpdir};

/// The built-in `robot-vel22-discrete` with `edits` applied line by line
/// (`(prefix of the line to replace, replacement line)`).
fn robot_variant(edits: &[(&str, &str)]) -> String {
    let text = dynservo::scenario::builtin::get("robot-vel22-discrete").unwrap();
    let mut out = String::new();
    for line in text.lines() {
        let mut l = line.to_string();
        for (prefix, repl) in edits {
            if line.starts_with(prefix) {
                l = repl.to_string();
            }
        }
        out.push_str(&l);
        out.push('\n');
    }
    assert_ne!(out, text, "no edit applied");
    out
}

fn files_in(dir: &std::path::Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn validate_reports_what_run_reports_and_run_writes_nothing() {
    let cases: [(&str, String, &str); 5] = [
        (
            "q_start outside a joint limit",
            robot_variant(&[("q_start", "q_start = [0.9, 0.0, 0.3, 0.0, 1.047, 0.0]")]),
            "joint1_x",
        ),
        (
            "vel22 with the FOE estimator",
            robot_variant(&[("method", "method = \"foe\"")]),
            "estimator.method",
        ),
        (
            "foe law with an affine estimator",
            robot_variant(&[("name = \"vel22\"", "name = \"foe\"")]),
            "estimator.method",
        ),
        (
            "negative speed",
            robot_variant(&[("speed", "speed = -1.0")]),
            "robot_loop.speed",
        ),
        (
            "camera looking up",
            robot_variant(&[("q_start", "q_start = [-0.3, 0.0, 0.3, 0.0, -0.2, 0.0]")]),
            "robot.q_start",
        ),
    ];
    for (what, text, field) in cases {
        let d = tmpdir(&format!("validate-{}", what.replace(' ', "-")));
        let f = d.join("bad.toml");
        std::fs::write(&f, &text).unwrap();
        let v = dynservo(&["validate", "bad.toml"], &d);
        let r = dynservo(
            &[
                "run",
                "bad.toml",
                "--out",
                "out/x.rrd",
                "--csv",
                "x.csv",
                "--json",
                "x.json",
            ],
            &d,
        );
        let (ve, re) = (
            String::from_utf8_lossy(&v.stderr).into_owned(),
            String::from_utf8_lossy(&r.stderr).into_owned(),
        );
        assert_eq!(v.status.code(), Some(2), "{what}: validate: {ve}");
        assert_eq!(r.status.code(), Some(2), "{what}: run: {re}");
        assert_eq!(ve, re, "{what}: validate and run disagree");
        assert!(
            ve.starts_with("error: bad.toml:"),
            "{what}: not located: {ve}"
        );
        assert!(ve.contains(field), "{what}: expected {field:?} in {ve}");
        assert!(!ve.contains("panicked"), "{what}: {ve}");
        assert_eq!(files_in(&d), ["bad.toml"], "{what}: run left files behind");
    }
}

#[test]
fn a_good_scenario_validates() {
    let d = tmpdir("validate-ok");
    for name in dynservo::scenario::builtin::names() {
        let v = dynservo(&["validate", name], &d);
        assert!(
            v.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&v.stderr)
        );
    }
    assert!(files_in(&d).is_empty(), "validate wrote files");
}

#[test]
fn too_close_is_provoked_and_reported() {
    // The camera starts 1.25 m above the floor and descends: a 1.2 m
    // clearance is crossed within a few iterations.
    let d = tmpdir("too-close");
    std::fs::write(
        d.join("s.toml"),
        robot_variant(&[("speed", "speed = 0.05\nmin_camera_height = 1.2")]),
    )
    .unwrap();
    let r = dynservo(&["run", "s.toml", "--json", "s.json", "--out", "s.rrd"], &d);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("s.json")).unwrap()).unwrap();
    assert_eq!(j["status"], "too_close", "{j}");
    assert!(j["min_camera_height"].as_f64().unwrap() < 1.2, "{j}");
    assert!(j["iterations"].as_u64().unwrap() < 70, "{j}");
}

#[test]
fn joint_limit_is_provoked_and_reported() {
    // Joint 0 (joint1_x, upper limit 0.6001 m) starts 1 cm from its upper
    // limit and the translation (0.3 m/s) drives it there in the first
    // iteration.
    let d = tmpdir("joint-limit");
    std::fs::write(
        d.join("s.toml"),
        robot_variant(&[
            ("q_start", "q_start = [0.59, 0.0, 0.3, 0.0, 1.047, 0.0]"),
            ("speed", "speed = 0.3"),
        ]),
    )
    .unwrap();
    let r = dynservo(&["run", "s.toml", "--json", "s.json", "--out", "s.rrd"], &d);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("s.json")).unwrap()).unwrap();
    assert_eq!(j["status"], "joint_limit:0", "{j}");
    assert_eq!(j["converged"], false, "{j}");
    let q0 = j["final_joints"][0].as_f64().unwrap();
    assert!((q0 - 0.6001).abs() < 0.01, "joint 0 at {q0}: {j}");
    // The JSON says which joint, how far from alignment the camera was and
    // how much travel each joint had left.
    let lim = &j["joint_limit"];
    assert_eq!(lim["joint"], "joint1_x", "{j}");
    assert_eq!(lim["index"], 0, "{j}");
    assert_eq!(lim["limit"], 0.6001, "{j}");
    let a = lim["alignment_deg"].as_f64().unwrap();
    assert!(a > 10.0 && a < 40.0, "{j}");
    let left = &lim["travel_left"]["joint1_x"];
    assert!(left[1].as_f64().unwrap() < 0.01, "{j}");
    assert!(left[0].as_f64().unwrap() > 1.3, "{j}");
    assert!(
        lim["travel_left"]["joint5_tilt"][0].as_f64().unwrap() > 1.0,
        "{j}"
    );
    // final_camera_pose is the chain's forward kinematics of final_joints.
    let model = dynservo::robot::RobotModel::load(
        &dynservo::robot::RobotConfig::default(),
        std::path::Path::new("."),
    )
    .unwrap();
    let q = f64s(&j["final_joints"]);
    let p = model.chain.forward(&q);
    let pos = &j["final_camera_pose"]["position"];
    let quat = &j["final_camera_pose"]["quat_xyzw"];
    for i in 0..3 {
        assert!(
            (pos[i].as_f64().unwrap() - p.translation[i]).abs() < 1e-9,
            "{j}"
        );
    }
    let qx = [p.rotation.x, p.rotation.y, p.rotation.z, p.rotation.w];
    for i in 0..4 {
        assert!((quat[i].as_f64().unwrap() - qx[i]).abs() < 1e-9, "{j}");
    }
}
