//! The application of §6.3: detection of moving objects once aligned.

use crate::common::{run_builtin, tmpdir};

fn detection(name: &str) -> serde_json::Value {
    let d = tmpdir(name);
    let s = run_builtin(name, &d);
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join(format!("{name}.json"))).unwrap())
            .unwrap();
    assert_eq!(json["scenario"], name, "{s:?}");
    json["detection"].clone()
}

fn labels(v: &serde_json::Value) -> Vec<String> {
    v["labels"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| l.as_str().unwrap().to_string())
        .collect()
}

#[test]
fn aligned_lateral_box_is_found_and_lateral() {
    let v = detection("detect-aligned-lateral");
    let iou = v["iou"].as_f64().unwrap();
    assert!(iou >= 0.6, "IoU {iou}: {v}");
    assert!(labels(&v).contains(&"lateral".to_string()), "{v}");
}

#[test]
fn approaching_box_is_approaching() {
    let v = detection("detect-aligned-approaching");
    assert!(labels(&v).contains(&"approaching".to_string()), "{v}");
}

#[test]
fn static_scene_flags_almost_nothing() {
    let v = detection("detect-static");
    let fp = v["false_positive_fraction"].as_f64().unwrap();
    assert!(fp <= 0.01, "{v}");
    assert!(v["iou"].is_null(), "no moving object: {v}");
}

#[test]
fn robot_aligns_then_detects_the_box() {
    let v = detection("robot-detect-moving-box");
    let iou = v["iou"].as_f64().unwrap();
    assert!(iou >= 0.6, "IoU {iou}: {v}");
    assert!(labels(&v).contains(&"lateral".to_string()), "{v}");
}

#[test]
fn robot_recording_has_the_3d_view_and_images() {
    let d = tmpdir("robot-rrd");
    let s = run_builtin("robot-detect-moving-box", &d);
    let ins = dynservo::record::inspect::read(&d.join("robot-detect-moving-box.rrd")).unwrap();
    assert_eq!(ins.iterations, s.iterations);
    for e in [
        "world/camera",
        "world/camera/image",
        "world/camera/image/normal_flow",
        "world/camera/image/foe",
        "world/camera/image/foe_true",
        "world/translation",
        "world/optical_axis",
        "world/scene/floor",
        "world/scene/moving_box",
        "detection/segmentation",
        "detection/segmentation/tracks",
        "detection/segmentation/track_labels",
        "plots/joints/q0",
        "plots/detection/false_positive_fraction",
    ] {
        assert!(ins.entities.contains(e), "missing {e}");
    }
    assert!(
        ins.entities.iter().any(|e| e.starts_with("world/robot/")),
        "no robot links"
    );
    let fa = ins.final_angle_deg().unwrap();
    assert!((fa - s.final_angle_deg).abs() < 1e-9);
}

/// A robot scenario (the built-in `detect-static`) with `detection` as its
/// `[detection]` section(s), written to `dir/name`.
fn with_detection(dir: &std::path::Path, name: &str, detection: &str) -> std::path::PathBuf {
    let text = dynservo::scenario::builtin::get("detect-static").unwrap();
    let i = text
        .find("[detection]")
        .expect("detect-static has [detection]");
    let p = dir.join(name);
    std::fs::write(&p, format!("{}{detection}", &text[..i])).unwrap();
    p
}

/// `file:line:column` of the first occurrence of `needle` in the file's
/// detection sections.
fn position(p: &std::path::Path, needle: &str) -> String {
    let text = std::fs::read_to_string(p).unwrap();
    let start = text.find("[detection").unwrap();
    let off = start + text[start..].find(needle).unwrap();
    let line = text[..off].matches('\n').count() + 1;
    let col = off - text[..off].rfind('\n').map_or(0, |n| n + 1) + 1;
    format!("{}:{line}:{col}", p.file_name().unwrap().to_str().unwrap())
}

/// Errors in the grouped `[detection.*]` tables are located at the value or
/// key and named by the dotted path; an old flat name says where it moved.
#[test]
fn nested_detection_errors_are_located_and_old_names_redirected() {
    use crate::common::dynservo;
    let d = tmpdir("detection-errors");
    let cases: [(&str, &str, &str, &[&str]); 7] = [
        (
            "beta.toml",
            "[detection]\nenabled = true\n\n[detection.mrf]\nbeta = -1.0\n",
            "-1.0",
            &["detection.mrf.beta", "≥ 0"],
        ),
        (
            "plane.toml",
            "[detection]\n[detection.magnitude]\nmin_depth = 0.4\n[detection.magnitude.plane]\npasses = 11\n",
            "11",
            &["detection.magnitude.plane.passes", "≤ 10"],
        ),
        (
            "inline.toml",
            "[detection]\nverdict = { divergence_ratio = -2.0 }\n",
            "-2.0",
            &["detection.verdict.divergence_ratio"],
        ),
        (
            "unknown.toml",
            "[detection.refine]\npasses = 1\nbogus = 3\n",
            "bogus",
            &["bogus", "unknown field"],
        ),
        (
            "flat.toml",
            "[detection]\nenabled = true\nmrf_beta = 0.7\n",
            "mrf_beta",
            &["`detection.mrf_beta` moved to `detection.mrf.beta`"],
        ),
        (
            "flat2.toml",
            "[detection]\ndepth_plane = false\n",
            "depth_plane",
            &["`detection.depth_plane` moved to `detection.magnitude.plane.enabled`"],
        ),
        (
            "tracking.toml",
            "[detection]\nenabled = true\n[detection.tracking]\nmax_missed = 2\nmin_iou = 1.5\n",
            "1.5",
            &["detection.tracking.min_iou", "(0, 1]"],
        ),
    ];
    for (name, section, at, expect) in cases {
        let p = with_detection(&d, name, section);
        let out = dynservo(&["run", p.to_str().unwrap()], &d);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{name}: {err}");
        assert_eq!(err.lines().count(), 1, "{name}: {err}");
        let pos = position(&p, at);
        assert!(err.contains(&pos), "{name}: expected {pos} in {err}");
        for e in expect {
            assert!(err.contains(e), "{name}: expected {e:?} in {err}");
        }
    }
    // The grouped form of every knob is accepted (`validate`, and `show`
    // prints the tables back).
    let p = with_detection(
        &d,
        "good.toml",
        "[detection]\nenabled = true\ncell = 4\n[detection.decision]\nsupport_radius = 2\n[detection.magnitude]\nmargin = 0.3\n[detection.magnitude.plane]\nenabled = true\n[detection.mrf]\nbeta = 0.5\n[detection.regions]\nmin_pixels = 40\n[detection.refine]\npasses = 1\n[detection.verdict]\nmin_divergence_difference = 0.05\n[detection.tracking]\nmax_missed = 2\n",
    );
    let out = dynservo(&["validate", p.to_str().unwrap()], &d);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = dynservo(&["show", p.to_str().unwrap()], &d);
    let shown = String::from_utf8_lossy(&out.stdout);
    for t in [
        "[detection.decision]",
        "[detection.magnitude]",
        "[detection.magnitude.plane]",
        "[detection.mrf]",
        "[detection.regions]",
        "[detection.refine]",
        "[detection.verdict]",
        "[detection.tracking]",
    ] {
        assert!(shown.contains(t), "{t} not in\n{shown}");
    }
}

/// Issue 13 (part 3): 8.5° off axis in the robot loop (still 7.8° at the
/// last pair), the detector tests against the estimated FOE: the box is
/// found (measured IoU 0.685, 0.8% false positives, one `lateral` region);
/// the same run with `[detection.foe] source = "centre"` is not (IoU 0.21,
/// 23% false positives): the FOE plumbing of the robot loop is what makes
/// the difference.
#[test]
fn misaligned_robot_detects_with_the_estimated_foe_not_the_centre() {
    let v = detection("detect-misaligned-8deg");
    let iou = v["iou"].as_f64().unwrap();
    assert!(iou >= 0.6, "IoU {iou}: {v}");
    assert!(
        v["false_positive_fraction"].as_f64().unwrap() <= 0.01,
        "{v}"
    );
    assert_eq!(labels(&v), vec!["lateral"], "{v}");
    let foe = crate::common::f64s(&v["foe_px"]);
    assert!((foe[0] - 91.0).abs() > 10.0, "FOE off centre: {v}");
    let d = tmpdir("misaligned-centre");
    let text = dynservo::scenario::builtin::get("detect-misaligned-8deg").unwrap();
    let p = d.join("centre.toml");
    std::fs::write(
        &p,
        text.replace("source = \"estimated\"", "source = \"centre\""),
    )
    .unwrap();
    let out = crate::common::dynservo(
        &[
            "run",
            p.to_str().unwrap(),
            "--quiet",
            "--json",
            "c.json",
            "--out",
            "c.rrd",
        ],
        &d,
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let c: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("c.json")).unwrap()).unwrap();
    let c = &c["detection"];
    assert!(c["iou"].as_f64().unwrap_or(0.0) < 0.5, "{c}");
    assert!(c["false_positive_fraction"].as_f64().unwrap() > 0.05, "{c}");
    assert_eq!(crate::common::f64s(&c["foe_px"]), vec![91.0, 64.0], "{c}");
}

/// `[detection.foe]` errors are located and named like the other tables'.
#[test]
fn detection_foe_errors_are_located() {
    use crate::common::dynservo;
    let d = tmpdir("detection-foe-errors");
    for (name, section, at, expect) in [
        (
            "iters.toml",
            "[detection]\n[detection.foe]\nrefine_iterations = 50\n",
            "50",
            "detection.foe.refine_iterations",
        ),
        (
            "source.toml",
            "[detection.foe]\nsource = \"nowhere\"\n",
            "\"nowhere\"",
            "unknown variant",
        ),
        (
            "dist.toml",
            "[detection.foe]\nmax_distance = -1.0\n",
            "-1.0",
            "detection.foe.max_distance",
        ),
    ] {
        let p = with_detection(&d, name, section);
        let out = dynservo(&["run", p.to_str().unwrap()], &d);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{name}: {err}");
        assert!(err.contains(&position(&p, at)), "{name}: {err}");
        assert!(err.contains(expect), "{name}: {err}");
    }
}
