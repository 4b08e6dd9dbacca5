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
