//! `dynservo robot FILE.urdf`: the listing of a URDF, its errors (exit
//! status 2, one line naming the file and, for XML, line and column), and
//! the starter scenario of `--scenario-out`, which must validate and run to
//! convergence as written.

use crate::common::{dynservo, tmpdir};
use std::path::Path;

const PANDA: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/assets/robots/franka_panda/panda.urdf"
);
const UR5: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/tests/fixtures/robots/corpus/ur5.urdf"
);

fn stdout(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn stderr(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Runs `dynservo robot` (or any subcommand) and expects exit status 2 with
/// one line on stderr containing every piece of `expect`.
fn assert_input_error(args: &[&str], dir: &Path, expect: &[&str]) {
    let out = dynservo(args, dir);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    assert_eq!(err.lines().count(), 1, "one line expected: {err}");
    assert!(err.starts_with("error: "), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    for e in expect {
        assert!(err.contains(e), "{args:?}: expected {e:?} in {err:?}");
    }
}

#[test]
fn robot_lists_the_panda_chain_held_fingers_and_candidates() {
    let d = tmpdir("robot-list");
    let out = dynservo(&["robot", PANDA], &d);
    let text = stdout(&out);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(
        text.contains("robot `panda`, 13 links, 12 joints, root link `panda_link0`"),
        "{text}"
    );
    // The three chains, root to each leaf.
    for leaf in ["panda_leftfinger", "panda_rightfinger", "panda_grasptarget"] {
        assert!(
            text.lines()
                .any(|l| l.trim_start().starts_with(leaf) && l.contains("actuated")),
            "chain to {leaf}: {text}"
        );
    }
    assert!(text.contains("Actuated joints (7 on the chain to `panda_grasptarget`, 2 held)"));
    // Seven chain joints in order with their limits in degrees, the
    // fingers held with theirs in metres.
    for (k, (name, lo, hi)) in [
        ("panda_joint1", "-170.0°", "170.0°"),
        ("panda_joint2", "-105.0°", "105.0°"),
        ("panda_joint3", "-170.0°", "170.0°"),
        ("panda_joint4", "-180.0°", "0.0°"),
        ("panda_joint5", "-170.0°", "170.0°"),
        ("panda_joint6", "-5.0°", "219.0°"),
        ("panda_joint7", "-170.0°", "170.0°"),
    ]
    .iter()
    .enumerate()
    {
        let row = text
            .lines()
            .find(|l| l.trim_start().starts_with(&format!("q{k} ")))
            .unwrap_or_else(|| panic!("no row q{k}: {text}"));
        assert!(
            row.contains(name) && row.contains("revolute") && row.contains(lo) && row.contains(hi),
            "{row}"
        );
    }
    for finger in ["panda_finger_joint1", "panda_finger_joint2"] {
        let row = text
            .lines()
            .find(|l| l.trim_start().starts_with("held") && l.contains(finger))
            .unwrap_or_else(|| panic!("{finger} not held: {text}"));
        assert!(
            row.contains("prismatic") && row.contains("0.000 m") && row.contains("0.040 m"),
            "{row}"
        );
        assert!(
            text.contains(&format!(
                "{finger}  held at 0.000 m, folded into panda_link7"
            )),
            "{text}"
        );
    }
    // The fixed joints folded into the last moving link.
    for fixed in ["panda_joint8", "panda_hand_joint", "panda_grasptarget_hand"] {
        assert!(
            text.lines()
                .any(|l| l.trim_start().starts_with(fixed) && l.ends_with("into panda_link7")),
            "{fixed}: {text}"
        );
    }
    // Candidates: the grasp target by default, the fingers through their
    // gripper joints.
    let cand = text
        .split("Camera link candidates")
        .nth(1)
        .unwrap_or_else(|| panic!("{text}"));
    assert!(
        cand.contains("panda_grasptarget  7 joints  (default)"),
        "{cand}"
    );
    assert!(
        cand.contains(
            "panda_leftfinger   8 joints  (through gripper joint(s) panda_finger_joint1)"
        ),
        "{cand}"
    );
    assert!(text.contains("Camera link: panda_grasptarget"), "{text}");

    // The same as JSON.
    let out = dynservo(&["robot", PANDA, "--json"], &d);
    assert!(out.status.success(), "{}", stderr(&out));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["camera_link"], "panda_grasptarget");
    let joints = v["actuated_joints"].as_array().unwrap();
    assert_eq!(joints.len(), 9);
    assert_eq!(
        joints.iter().filter(|j| j["chain_index"].is_u64()).count(),
        7
    );
    assert_eq!(joints[7]["held_at"], 0.0);
    assert_eq!(joints[8]["mimics"], "panda_finger_joint1");
    let cands = v["candidates"].as_array().unwrap();
    assert_eq!(cands.len(), 3);
    assert_eq!(cands.iter().filter(|c| c["default"] == true).count(), 1);

    // Another camera link: the flange, with the hand's fixed links then
    // off the chain.
    let out = dynservo(&["robot", PANDA, "--camera-link", "panda_link8"], &d);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(stdout(&out).contains("Camera link: panda_link8"));
}

#[test]
fn robot_errors_name_the_file_line_and_path() {
    let d = tmpdir("robot-errors");
    std::fs::write(
        d.join("broken.urdf"),
        "<robot name=\"x\">\n  <link name=\"a\"/ x>\n</robot>\n",
    )
    .unwrap();
    assert_input_error(
        &["robot", "broken.urdf"],
        &d,
        &["broken.urdf:2:18", "invalid URDF"],
    );
    std::fs::write(
        d.join("tree.urdf"),
        "<robot name=\"x\">\n  <link name=\"a\"/>\n  <joint name=\"j\" type=\"fixed\"><parent link=\"a\"/><child link=\"b\"/></joint>\n</robot>\n",
    )
    .unwrap();
    assert_input_error(
        &["robot", "tree.urdf"],
        &d,
        &["tree.urdf", "joint `j` refers to unknown link `b`"],
    );
    assert_input_error(&["robot", "missing.urdf"], &d, &["missing.urdf"]);
    assert_input_error(&["robot", "."], &d, &["not a regular file"]);
    assert_input_error(
        &["robot", PANDA, "--camera-link", "eye"],
        &d,
        &["no link named `eye`"],
    );
    assert_input_error(
        &["robot", PANDA, "--camera-link", "panda_link3"],
        &d,
        &["3 actuated joint(s)"],
    );
    // Scenario paths that cannot be written, refused before the search.
    let missing = d.join("no/such/folder/s.toml");
    assert_input_error(
        &["robot", PANDA, "--scenario-out", missing.to_str().unwrap()],
        &d,
        &[missing.to_str().unwrap(), "does not exist"],
    );
    assert_input_error(
        &["robot", PANDA, "--scenario-out", d.to_str().unwrap()],
        &d,
        &[d.to_str().unwrap(), "is a directory"],
    );
    let under_file = d.join("broken.urdf/s.toml");
    assert_input_error(
        &[
            "robot",
            PANDA,
            "--scenario-out",
            under_file.to_str().unwrap(),
        ],
        &d,
        &[under_file.to_str().unwrap()],
    );
}

/// `--scenario-out` on `urdf`, then `validate` and `run` on the file
/// written: the run must end within 1° of the translation.
fn starter_scenario_converges(name: &str, urdf: &str) {
    let d = tmpdir(&format!("robot-scenario-{name}"));
    std::fs::create_dir_all(d.join("scenarios")).unwrap();
    let out = dynservo(
        &["robot", urdf, "--scenario-out", "scenarios/starter.toml"],
        &d,
    );
    let text = stdout(&out);
    assert!(out.status.success(), "{name}: {}", stderr(&out));
    assert!(text.contains("Wrote scenarios/starter.toml"), "{text}");
    let scenario = std::fs::read_to_string(d.join("scenarios/starter.toml")).unwrap();
    // The URDF relative to the scenario's folder, and a start by pose.
    let rel = scenario
        .lines()
        .find_map(|l| l.strip_prefix("urdf = \""))
        .and_then(|l| l.strip_suffix('"'))
        .unwrap_or_else(|| panic!("{scenario}"));
    assert!(!Path::new(rel).is_absolute(), "{rel}");
    assert_eq!(
        std::fs::canonicalize(d.join("scenarios").join(rel)).unwrap(),
        std::fs::canonicalize(urdf).unwrap()
    );
    assert!(scenario.contains("[robot.start]") && !scenario.contains("\nq_start"));
    assert!(scenario.contains("look_down_deg = 70.0"), "{scenario}");

    let out = dynservo(&["validate", "scenarios/starter.toml"], &d);
    assert!(out.status.success(), "{name}: {}", stderr(&out));
    let out = dynservo(
        &[
            "run",
            "scenarios/starter.toml",
            "--out",
            "starter.rrd",
            "--json",
            "starter.json",
            "--quiet",
        ],
        &d,
    );
    assert!(out.status.success(), "{name}: {}", stderr(&out));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("starter.json")).unwrap()).unwrap();
    let angle = summary["final_angle_deg"].as_f64().unwrap();
    assert!(
        angle <= 1.0,
        "{name}: final angle {angle}° ({}): {}",
        summary["status"],
        stdout(&out)
    );
}

#[test]
fn starter_scenario_of_the_panda_validates_and_converges() {
    starter_scenario_converges("panda", PANDA);
}

#[test]
fn starter_scenario_of_a_ur5_validates_and_converges() {
    starter_scenario_converges("ur5", UR5);
}
