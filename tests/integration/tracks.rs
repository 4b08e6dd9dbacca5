//! Issue 13, part 2: tracked regions on the built-in detection scenarios
//! (deterministic runs): the verdict of the moving box's track is right on
//! every pair after its first 3, the static scene has no track living more
//! than 2 pairs, and `run --json` lists the tracks.

use crate::common::{run_builtin, tmpdir};
use dynservo::detect::MotionType;

/// Per pair: `(iteration, track id, verdict, confidence)` of every track
/// matched in that pair, and the tracks at the end.
type Pairs = Vec<(u32, u32, MotionType, f64)>;

fn per_pair(name: &str) -> (Pairs, Vec<dynservo::detect::Track>) {
    let loaded = dynservo::scenario::load(name).unwrap();
    let sc = &loaded.scenario;
    let law = dynservo::control::Law::new(&sc.law).unwrap();
    let mut exp = dynservo::run::robot_experiment(&loaded).unwrap();
    let mut lp = dynservo::servo::ControlLoop::new(&law, &sc.control);
    let mut out = Vec::new();
    let mut k = 0;
    while !lp.is_done() {
        lp.tick(&mut exp, &mut ()).unwrap();
        let tr = exp.tracker().expect("tracking is on by default");
        for t in tr.tracks() {
            if t.last_iteration == k && t.missed == 0 {
                out.push((k, t.id, t.verdict, t.confidence));
            }
        }
        k += 1;
    }
    (out, exp.tracker().unwrap().tracks().to_vec())
}

/// The box's track (largest mean IoU against the renderer's mask): its
/// verdict on every pair after its first 3 is `want`.
fn box_track_verdicts(name: &str, want: MotionType) {
    let (pairs, tracks) = per_pair(name);
    let best = tracks
        .iter()
        .filter(|t| t.mean_iou().is_some())
        .max_by(|a, b| a.mean_iou().unwrap().total_cmp(&b.mean_iou().unwrap()))
        .unwrap_or_else(|| panic!("{name}: no track on the box: {tracks:#?}"));
    let iou = best.mean_iou().unwrap();
    assert!(iou >= 0.6, "{name}: box track IoU {iou}");
    let mine: Vec<_> = pairs.iter().filter(|p| p.1 == best.id).collect();
    assert!(
        mine.len() >= 6,
        "{name}: box tracked on {} pairs",
        mine.len()
    );
    let wrong: Vec<_> = mine[3..].iter().filter(|p| p.2 != want).collect();
    assert!(
        wrong.is_empty(),
        "{name}: track {} not {want:?} after its first 3 pairs at {wrong:?} (all: {mine:?})",
        best.id
    );
    let last = mine.last().unwrap();
    assert!(last.3 > 0.9, "{name}: final confidence {last:?}");
}

#[test]
fn lateral_box_track_is_lateral_after_three_pairs() {
    box_track_verdicts("detect-aligned-lateral", MotionType::Lateral);
}

#[test]
fn approaching_box_track_is_approaching_after_three_pairs() {
    box_track_verdicts("detect-aligned-approaching", MotionType::Approaching);
}

#[test]
fn static_scene_has_no_track_longer_than_two_pairs() {
    let (_, tracks) = per_pair("detect-static");
    for t in &tracks {
        assert!(t.lifetime() <= 2, "{t:?}");
        assert!(t.confidence < 0.5, "{t:?}");
    }
}

#[test]
fn json_lists_the_tracks() {
    let name = "detect-aligned-lateral";
    let d = tmpdir("tracks-json");
    run_builtin(name, &d);
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join(format!("{name}.json"))).unwrap())
            .unwrap();
    let tracks = json["detection"]["tracks"].as_array().unwrap();
    assert!(!tracks.is_empty());
    for t in tracks {
        for k in [
            "id",
            "first_iteration",
            "last_iteration",
            "verdict",
            "confidence",
            "mean_iou",
        ] {
            assert!(t.get(k).is_some(), "{k} missing in {t}");
        }
        let c = t["confidence"].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&c), "{t}");
    }
    let best = tracks
        .iter()
        .max_by(|a, b| {
            a["mean_iou"]
                .as_f64()
                .unwrap_or(0.0)
                .total_cmp(&b["mean_iou"].as_f64().unwrap_or(0.0))
        })
        .unwrap();
    assert_eq!(best["verdict"], "lateral", "{best}");
    assert_eq!(best["last_iteration"], 11, "{best}");
}
