//! The robot experiment of §6.2: every robot scenario's final angle, and the
//! bad inputs of the robot world (URDF, start pose).

use crate::common::{column, dynservo, run_builtin, tmpdir};
use dynservo::run::Summary;

fn run(name: &str) -> Summary {
    let d = tmpdir(name);
    let s = run_builtin(name, &d);
    assert!(s.final_angle_deg.is_finite());
    assert!(s.extra.contains_key("max_twist_error_linear"), "{s:?}");
    s
}

#[test]
fn robot_vel22_discrete_aligns() {
    let s = run("robot-vel22-discrete");
    assert!(s.final_angle_deg <= 0.5, "{s:?}");
}

#[test]
fn robot_vel20_discrete_aligns() {
    let s = run("robot-vel20-discrete");
    assert!(s.final_angle_deg <= 0.5, "{s:?}");
}

#[test]
fn robot_vel22_continuous_aligns() {
    let s = run("robot-vel22-continuous");
    assert!(s.final_angle_deg <= 1.0, "{s:?}");
}

#[test]
fn robot_vel20_continuous_aligns() {
    let s = run("robot-vel20-continuous");
    assert!(s.final_angle_deg <= 1.0, "{s:?}");
}

#[test]
fn robot_foe_aligns() {
    let s = run("robot-foe");
    assert!(s.final_angle_deg <= 0.5, "{s:?}");
}

#[test]
fn robot_moving_box_aligns() {
    let s = run("robot-vel22-moving-box");
    assert!(s.final_angle_deg <= 2.0, "{s:?}");
}

#[test]
fn robot_accel_does_not_align() {
    let s = run("robot-accel");
    assert!(!s.converged && s.final_angle_deg > 5.0, "{s:?}");
    assert!(s.status == "fixation" || s.status == "reversed", "{s:?}");
}

#[test]
fn continuous_is_less_precise_than_discrete() {
    // Time (s) until the angle stays below 2°, and the final angle.
    let settle = |name: &str| {
        let d = tmpdir(&format!("slow-{name}"));
        let s = run_builtin(name, &d);
        let csv = d.join(format!("{name}.csv"));
        let (t, a) = (column(&csv, "sim_time"), column(&csv, "angle_deg"));
        let i = a.iter().rposition(|v| *v >= 2.0).map_or(0, |i| i + 1);
        (
            t.get(i).copied().unwrap_or(f64::INFINITY),
            s.final_angle_deg,
        )
    };
    let (td, ad) = settle("robot-vel22-discrete");
    let (tc, ac) = settle("robot-vel22-continuous");
    eprintln!("vel22: discrete below 2° after {td:.1} s, final {ad:.3}°; continuous {tc:.1} s, final {ac:.3}°");
    // The rotation inside a1, a4 makes continuous control less precise
    // (§6.2.2). It is not slower here: it rotates during the whole iteration,
    // discrete control only during its control period.
    assert!(td.is_finite() && tc.is_finite());
    assert!(ac > ad, "continuous {ac}° vs discrete {ad}°");
}

const ROBOT: &str = r#"[scenario]
name = "r"
world = "robot"
[law]
name = "vel22"
lambda = 1.0
[control]
iterations = 5
[robot]
URDF_LINE
q_start = [-0.3, 0.0, 0.3, 0.0, 1.047, 0.0]
"#;

fn robot_bad(dir: &std::path::Path, name: &str, urdf_line: &str, expect: &[&str]) {
    bad_scenario(dir, name, &ROBOT.replace("URDF_LINE", urdf_line), expect);
}

/// Writes scenario `text` to `dir/name`, runs it and checks that it exits 2
/// with every `expect` in its message, without a panic and without leaving
/// its recording or JSON behind.
fn bad_scenario(dir: &std::path::Path, name: &str, text: &str, expect: &[&str]) {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    let (rrd, json) = (dir.join("x.rrd"), dir.join("x.json"));
    let out = dynservo(
        &[
            "run",
            p.to_str().unwrap(),
            "--out",
            rrd.to_str().unwrap(),
            "--json",
            json.to_str().unwrap(),
        ],
        dir,
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{name}: {err}");
    assert!(!err.contains("panicked"), "{err}");
    for e in expect {
        assert!(err.contains(e), "{name}: expected {e:?} in {err:?}");
    }
    assert!(!rrd.exists() && !json.exists(), "{name} left a file behind");
}

#[test]
fn bad_robot_inputs_are_clear_errors() {
    let d = tmpdir("badrobot");
    let good =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/assets/afma6.urdf")).unwrap();
    robot_bad(&d, "missing.toml", "urdf = \"nope.urdf\"", &["nope.urdf"]);
    std::fs::write(
        d.join("broken.urdf"),
        "<robot name=\"x\">\n  <link name=\"a\">\n</robot>\n",
    )
    .unwrap();
    robot_bad(&d, "xml.toml", "urdf = \"broken.urdf\"", &["broken.urdf"]);
    std::fs::write(
        d.join("nocam.urdf"),
        good.replace("name=\"camera\"", "name=\"kamera\""),
    )
    .unwrap();
    robot_bad(
        &d,
        "nocam.toml",
        "urdf = \"nocam.urdf\"",
        &["nocam.urdf", "camera"],
    );
    robot_bad(
        &d,
        "camlink.toml",
        "camera_link = \"no_such_link\"",
        &["no_such_link"],
    );
    let five = good.replacen("type=\"prismatic\"", "type=\"fixed\"", 1);
    std::fs::write(d.join("five.urdf"), five).unwrap();
    robot_bad(
        &d,
        "five.toml",
        "urdf = \"five.urdf\"",
        &[
            "five.urdf",
            "has 5 actuated joint(s), at least 6 are needed",
            "joint2_y (prismatic)",
        ],
    );
    // A `hold` naming a joint on the camera chain, and a `q_start` of the
    // wrong length: located at their keys, the chain named.
    robot_bad(
        &d,
        "hold.toml",
        "hold = { joint2_y = 0.1 }",
        &[
            "hold.toml:10:",
            "robot.hold.joint2_y",
            "is on the camera chain",
        ],
    );
    bad_scenario(
        &d,
        "length.toml",
        &ROBOT
            .replace("URDF_LINE", "")
            .replace("1.047, 0.0]", "1.047]"),
        &[
            "length.toml:11:",
            "robot.q_start",
            "q_start has 5 entries, the chain has 6 actuated joints: joint1_x, joint2_y, joint3_z, joint4_pan, joint5_tilt, joint6_roll",
        ],
    );
    // The Panda straight from its vendored file (seven arm joints, two
    // fingers off the chain) validates; with the AFMA6's six-entry start
    // it is told the chain it has.
    let panda = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/robots/franka_panda/panda.urdf"
    );
    let p = d.join("panda.toml");
    std::fs::write(
        &p,
        format!(
            "[scenario]\nname = \"p\"\nworld = \"robot\"\n[law]\nname = \"vel22\"\nlambda = 1.0\n[robot]\nurdf = \"{panda}\"\ncamera_link = \"panda_link8\"\nbase_xyz = [0.0, 0.0, 0.5]\nq_start = [-0.3536, -0.7537, 0.1568, -1.8997, 0.2128, 1.6699, 1.3951]\n"
        ),
    )
    .unwrap();
    let out = dynservo(&["validate", p.to_str().unwrap()], &d);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    std::fs::write(
        &p,
        std::fs::read_to_string(&p).unwrap().replace(
            "q_start = [-0.3536, -0.7537, 0.1568, -1.8997, 0.2128, 1.6699, 1.3951]",
            "q_start = [-0.3, 0.0, 0.3, 0.0, 1.047, 0.0]",
        ),
    )
    .unwrap();
    let out = dynservo(&["validate", p.to_str().unwrap()], &d);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("panda_joint1, panda_joint2") && err.contains("panda.toml:11:"),
        "{err}"
    );
    // Start pose outside the joint limits: located in the scenario file.
    bad_scenario(
        &d,
        "limits.toml",
        &ROBOT
            .replace("URDF_LINE", "")
            .replace("1.047, 0.0]", "3.0, 0.0]"),
        &["limits.toml:11:33", "robot.q_start[4]"],
    );
}

#[test]
fn render_and_estimate_commands() {
    let d = tmpdir("render");
    let out = dynservo(&["render", "scene-floor", "--out", "f0.png"], &d);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = dynservo(
        &["render", "scene-floor", "--out", "f1.png", "--frame", "1"],
        &d,
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let img = dynservo::motion::io::read_gray(&d.join("f0.png")).unwrap();
    assert_eq!((img.width, img.height), (182, 128));
    let out = dynservo(
        &[
            "estimate", "f0.png", "f1.png", "--json", "--method", "robust",
        ],
        &d,
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for key in ["foe", "affine", "inv_tau", "pixels_used", "status"] {
        assert!(v.get(key).is_some(), "missing {key}: {v}");
    }
    // Bad inputs: missing file, mismatched sizes, unknown method, kinematic scenario.
    let out = dynservo(&["estimate", "f0.png", "nope.png"], &d);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("nope.png"));
    std::fs::write(d.join("small.pgm"), b"P5\n4 4\n255\n0123456789abcdef").unwrap();
    let out = dynservo(&["estimate", "f0.png", "small.pgm"], &d);
    assert_eq!(
        out.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = dynservo(&["estimate", "f0.png", "f1.png", "--method", "magic"], &d);
    assert_eq!(out.status.code(), Some(2));
    std::fs::write(d.join("text.png"), b"not a png").unwrap();
    let out = dynservo(&["estimate", "text.png", "f1.png"], &d);
    assert_eq!(out.status.code(), Some(2));
    let out = dynservo(&["render", "paper-fig7-foe", "--out", "k.png"], &d);
    assert_eq!(out.status.code(), Some(2));
}

/// Regression pins of every robot scenario's final angle, the
/// `final_angle_deg` of `dynservo run NAME --json` since issue 11. That
/// issue changed the AFMA6 runs on purpose: the joint velocities are
/// re-solved at every physics sub-step; the five law scenarios start with
/// the gantry at the back of its x travel and the top of its z travel
/// (camera 1.40 m up instead of 1.25 m) so that random starts up to 40° off
/// have the room they need; the discrete ones stop once converged (up to
/// 100 iterations); Eq. 20 continuous takes λ = 0.021 (λτc ≈ 2/3 at the new
/// height). The scenarios whose start did not change (accel, moving box)
/// moved by at most 0.01°. The Panda and iiwa pins moved when articulated
/// arms got an armature derived from their mass matrix (0.214° → 0.237°,
/// 0.331° → 0.308°: within the ±0.05° the change was allowed).
/// Physics, rendering and estimation are deterministic, so the tolerance
/// is relative (0.1% of the value): it absorbs last-digit differences
/// between optimisation levels, not a change of behaviour.
#[test]
fn robot_final_angles_are_pinned() {
    let pins: [(&str, f64, &str); 9] = [
        ("robot-foe", 0.399420409967023, "converged"),
        ("robot-vel20-discrete", 0.2779050593898936, "converged"),
        ("robot-vel22-discrete", 0.2779050593898936, "converged"),
        ("robot-vel20-continuous", 0.2128404998757141, "converged"),
        (
            "robot-vel22-continuous",
            0.7686686774416045,
            "max_iterations",
        ),
        ("robot-accel", 43.97999540734741, "fixation"),
        (
            "robot-vel22-moving-box",
            0.6913972736853546,
            "max_iterations",
        ),
        ("robot-panda-vel22-discrete", 0.23731099171218, "converged"),
        ("robot-iiwa-foe", 0.3082838967587079, "converged"),
    ];
    for (name, angle, status) in pins {
        let d = tmpdir(&format!("pin-{name}"));
        let s = run_builtin(name, &d);
        assert!(
            (s.final_angle_deg - angle).abs() <= 1e-3 * angle,
            "{name}: {} vs pinned {angle}",
            s.final_angle_deg
        );
        assert_eq!(s.status, status, "{name}");
    }
}

/// The recording plots the true time to contact (depth along the optical
/// axis by a parry3d ray cast on the scene, over W) beside the estimated
/// one (Eq. 17, 1/τc ≈ (a2 + a6)/2): they agree to within the bias of
/// Eq. 17 on a floor inclined at 60° to the optical axis (the estimate is
/// about 7% long).
#[test]
fn true_time_to_contact_is_recorded_beside_the_estimate() {
    let d = tmpdir("tau-true");
    run_builtin("robot-vel22-discrete", &d);
    let ins = dynservo::record::inspect::read(&d.join("robot-vel22-discrete.rrd")).unwrap();
    let est = ins.series("plots/tau/tau_c").unwrap();
    let truth = ins.series("plots/tau/tau_c_true").unwrap();
    assert_eq!(truth.len(), ins.iterations);
    let mut ratios: Vec<f64> = est
        .iter()
        .zip(truth)
        .map(|((i, e), (j, t))| {
            assert_eq!(i, j);
            e / t
        })
        .collect();
    ratios.sort_by(f64::total_cmp);
    let median = ratios[ratios.len() / 2];
    let (lo, hi) = (ratios[0], ratios[ratios.len() - 1]);
    // Measured: median 1.070, range 0.903 … 1.126 (70 iterations).
    assert!(truth.iter().all(|(_, t)| t.is_finite() && *t > 0.0));
    assert!(
        (0.95..1.2).contains(&median),
        "median estimated/true τc {median}"
    );
    assert!(lo > 0.85 && hi < 1.2, "estimated/true τc in {lo} … {hi}");
}
