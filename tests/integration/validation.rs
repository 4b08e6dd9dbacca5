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
    let cases: [(&str, String, &str); 7] = [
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
        (
            "physics step of 1e-308 s",
            robot_variant(&[("drive", "drive = \"motor\"\nphysics_dt = 1e-308")]),
            "robot.physics_dt",
        ),
        (
            "more physics steps than the budget",
            robot_variant(&[
                ("iterations", "iterations = 100000"),
                ("drive", "drive = \"motor\"\nphysics_dt = 0.0001"),
            ]),
            "physics steps",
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

/// A scenario that asks for a run that would practically never end (a
/// physics step of 10⁻³⁰⁸ s, or a sensible step with far too many
/// iterations) is refused at once, at the line of the field, exit 2, by
/// `validate` and by `run`, which writes nothing.
#[test]
fn runaway_time_steps_and_budgets_are_refused_at_their_line() {
    let d = tmpdir("runaway");
    let cases = [
        (
            "dt.toml",
            robot_variant(&[("drive", "drive = \"motor\"\nphysics_dt = 1e-308")]),
            "physics_dt",
            "robot.physics_dt",
            "between 0.0001 s and 0.05 s",
        ),
        (
            "frame.toml",
            robot_variant(&[("frame_interval", "frame_interval = 1e-300")]),
            "frame_interval",
            "robot_loop.frame_interval",
            "between 0.0001 s and 60 s",
        ),
        (
            "budget.toml",
            robot_variant(&[
                ("iterations", "iterations = 100000"),
                ("drive", "drive = \"motor\"\nphysics_dt = 0.0001"),
            ]),
            "physics_dt",
            "robot.physics_dt",
            "more than the 5.00e7 a run may take",
        ),
        (
            "pixels.toml",
            robot_variant(&[
                ("iterations", "iterations = 100000"),
                ("width", "width = 4096"),
                ("height", "height = 4096"),
            ]),
            "width",
            "camera.width",
            "pixels",
        ),
    ];
    for (file, text, key, field, message) in cases {
        let line = text
            .lines()
            .position(|l| l.starts_with(&format!("{key} =")))
            .unwrap()
            + 1;
        let column = key.chars().count() + 4;
        std::fs::write(d.join(file), &text).unwrap();
        for cmd in ["validate", "run"] {
            let t0 = std::time::Instant::now();
            let out = dynservo(
                &[cmd, file, "--json", "s.json"][..if cmd == "run" { 4 } else { 2 }],
                &d,
            );
            let err = String::from_utf8_lossy(&out.stderr);
            assert!(
                t0.elapsed().as_secs() < 60,
                "{cmd} {file}: took {:?}",
                t0.elapsed()
            );
            assert_eq!(out.status.code(), Some(2), "{cmd} {file}: {err}");
            assert_eq!(err.lines().count(), 1, "{cmd} {file}: {err}");
            let at = format!("error: {file}:{line}:{column}: ");
            assert!(
                err.starts_with(&at),
                "{cmd} {file}: expected {at:?} in {err}"
            );
            assert!(
                err.contains(field) && err.contains(message),
                "{cmd} {file}: {err}"
            );
        }
    }
    let mut left = files_in(&d);
    left.retain(|f| !f.ends_with(".toml"));
    assert!(left.is_empty(), "a refused run wrote {left:?}");
}

/// `[robot.start]` instead of `q_start`: the AFMA6 scenario started from
/// the camera pose of its own `q_start` (1.40 m up, 60° down along +x)
/// validates, `show` prints the solved `q_start` (that same pose to the
/// printed digits), and it runs to the same convergence; an unreachable
/// pose, both starts at once, and a start that looks up are refused with
/// exit 2 at their line, naming the closest pose found.
#[test]
fn robot_start_is_solved_or_refused_at_its_line() {
    let d = tmpdir("robot-start");
    let start = "\n[robot.start]\ncamera_position = [-0.55, 0.0, 1.35]\nlook_down_deg = 60\n";
    let good = robot_variant(&[("q_start", "")]) + start;
    std::fs::write(d.join("good.toml"), &good).unwrap();
    let out = dynservo(&["show", "good.toml"], &d);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("# q_start = ["), "{text}");
    assert!(
        text.contains("# camera at [-0.5500, 0.0000, 1.3500] m, 60.000° down"),
        "{text}"
    );
    let out = dynservo(&["run", "good.toml", "--quiet", "--json", "g.json"], &d);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("g.json")).unwrap()).unwrap();
    assert_eq!(s["status"], "converged");
    assert!(s["final_angle_deg"].as_f64().unwrap() <= 0.5);

    let cases: [(&str, String, &str, &str); 3] = [
        (
            "unreachable",
            robot_variant(&[("q_start", "")]) + &start.replace("1.35", "3.0"),
            "robot.start",
            "closest pose found is",
        ),
        (
            "both",
            good.replace(
                "[robot]\n",
                "[robot]\nq_start = [-0.6, 0.0, 0.45, 0.0, 1.047, 0.0]\n",
            ),
            "robot.start",
            "not both",
        ),
        (
            "looks up",
            good.replace("look_down_deg = 60", "look_down_deg = -30"),
            "robot.start.look_down_deg",
            "look down",
        ),
    ];
    for (what, text, field, words) in cases {
        let f = format!("{}.toml", what.replace(' ', "-"));
        std::fs::write(d.join(&f), &text).unwrap();
        let out = dynservo(&["validate", &f], &d);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{what}: {err}");
        assert!(err.contains(&format!("field `{field}`")), "{what}: {err}");
        assert!(err.contains(words), "{what}: {err}");
        // Located at a line of the section.
        let line = text
            .lines()
            .position(|l| l.starts_with("[robot.start]") || l.starts_with("look_down_deg"))
            .unwrap();
        assert!(err.contains(&format!("{f}:")), "{what}: {err}");
        assert!(
            err.split(':')
                .nth(2)
                .is_some_and(|l| l.trim().parse::<usize>().is_ok_and(|n| n >= line)),
            "{what}: {err}"
        );
    }
}
