//! Deterministic recordings: a scenario writes the same `.rrd`, byte for
//! byte, on every run; its stores are named after the scenario and seed; no
//! wall-clock time is in the file; and the rewritten file still reads back
//! (series, blueprint references).

use crate::common::{column, run_builtin, tmpdir};
use dynservo::record::inspect;
use dynservo::run::{run_scenario, RunOptions};
use dynservo::scenario;
use re_log_encoding::Decoder;
use rerun::external::arrow::array::{Array, AsArray};
use rerun::external::arrow::datatypes::{DataType, UInt8Type};
use rerun::external::re_log_types::{LogMsg, StoreId, StoreKind};
use rerun::log::Chunk;
use rerun::TimelineName;
use std::collections::BTreeSet;
use std::io::BufReader;
use std::path::Path;

/// Every message of a recording, decoded by rerun.
fn messages(path: &Path) -> Vec<LogMsg> {
    let file = std::fs::File::open(path).unwrap();
    Decoder::<LogMsg>::decode_eager(BufReader::new(file))
        .unwrap()
        .map(Result::unwrap)
        .collect()
}

/// Every chunk of a recording, with its store.
fn chunks(path: &Path) -> Vec<(StoreId, Chunk)> {
    messages(path)
        .into_iter()
        .filter_map(|m| match m {
            LogMsg::ArrowMsg(store, arrow) => Some((store, Chunk::from_arrow_msg(&arrow).unwrap())),
            _ => None,
        })
        .collect()
}

/// Runs built-in `name` twice, in two directories, and returns both files.
fn two_runs(name: &str) -> (Vec<u8>, Vec<u8>) {
    let (d1, d2) = (
        tmpdir(&format!("rec-a-{name}")),
        tmpdir(&format!("rec-b-{name}")),
    );
    run_builtin(name, &d1);
    run_builtin(name, &d2);
    let file = format!("{name}.rrd");
    (
        std::fs::read(d1.join(&file)).unwrap(),
        std::fs::read(d2.join(&file)).unwrap(),
    )
}

fn assert_identical_runs(name: &str) {
    let (a, b) = two_runs(name);
    let first_difference = a.iter().zip(&b).position(|(x, y)| x != y);
    assert!(
        a == b,
        "{name}: {} vs {} bytes, first difference at byte {first_difference:?}",
        a.len(),
        b.len()
    );
}

#[test]
fn kinematic_recording_is_byte_identical_across_runs() {
    assert_identical_runs("paper-fig10-vel22");
}

#[test]
fn robot_recordings_are_byte_identical_across_runs() {
    // A plain robot run, and one with detection (segmentation, boxes) and
    // the pulled box.
    assert_identical_runs("robot-vel22-discrete");
    assert_identical_runs("robot-detect-moving-box");
}

/// The stores named in a recording: (kind, application id, recording id).
fn store_names(path: &Path) -> BTreeSet<(bool, String, String)> {
    messages(path)
        .iter()
        .map(|m| {
            let s = m.store_id();
            (
                s.kind() == StoreKind::Blueprint,
                s.application_id().to_string(),
                s.recording_id().to_string(),
            )
        })
        .collect()
}

#[test]
fn store_ids_are_the_scenario_name_and_seed() {
    let d = tmpdir("rec-ids");
    run_builtin("robot-vel22-discrete", &d);
    let path = d.join("robot-vel22-discrete.rrd");
    let expected: BTreeSet<_> = [
        (false, "dynservo", "dynservo-robot-vel22-discrete-seed1"),
        (
            true,
            "dynservo",
            "dynservo-robot-vel22-discrete-seed1-blueprint",
        ),
    ]
    .into_iter()
    .map(|(b, a, r)| (b, a.to_string(), r.to_string()))
    .collect();
    assert_eq!(store_names(&path), expected);
    // The blueprint is activated under its new id.
    let activations: Vec<String> = messages(&path)
        .iter()
        .filter_map(|m| match m {
            LogMsg::BlueprintActivationCommand(c) => {
                Some(c.blueprint_id.recording_id().to_string())
            }
            _ => None,
        })
        .collect();
    assert_eq!(
        activations,
        ["dynservo-robot-vel22-discrete-seed1-blueprint"]
    );
}

#[test]
fn another_seed_names_other_stores_and_blueprint_ids() {
    let d = tmpdir("rec-seed");
    let mut loaded = scenario::load("paper-fig10-vel22").unwrap();
    loaded.scenario.scenario.seed = 7;
    let out = d.join("seed7.rrd");
    let opts = RunOptions {
        out: Some(out.clone()),
        csv: None,
        json: None,
        spawn: false,
        no_recording: false,
    };
    run_scenario(&loaded, &opts, |_| {}).unwrap();
    let names = store_names(&out);
    assert!(
        names.contains(&(
            false,
            "dynservo".into(),
            "dynservo-paper-fig10-vel22-seed7".into()
        )),
        "{names:?}"
    );
    assert!(
        names.contains(&(
            true,
            "dynservo".into(),
            "dynservo-paper-fig10-vel22-seed7-blueprint".into()
        )),
        "{names:?}"
    );
    // The blueprint's container and view ids depend on its store id.
    let d1 = tmpdir("rec-seed1");
    run_builtin("paper-fig10-vel22", &d1);
    let blueprint_paths = |p: &Path| -> BTreeSet<String> {
        chunks(p)
            .iter()
            .filter(|(s, _)| s.is_blueprint())
            .map(|(_, c)| c.entity_path().to_string())
            .filter(|e| e.starts_with("/view/") || e.starts_with("/container/"))
            .collect()
    };
    let (a, b) = (
        blueprint_paths(&out),
        blueprint_paths(&d1.join("paper-fig10-vel22.rrd")),
    );
    assert_eq!(a.len(), b.len());
    assert!(a.len() >= 10, "{a:?}");
    assert!(a.is_disjoint(&b), "{a:?} / {b:?}");
}

#[test]
fn no_wall_clock_timeline_is_recorded() {
    for name in ["paper-fig10-vel22", "robot-vel22-discrete"] {
        let d = tmpdir(&format!("rec-clock-{name}"));
        run_builtin(name, &d);
        let all = chunks(&d.join(format!("{name}.rrd")));
        let mut timelines = BTreeSet::new();
        for (_, c) in &all {
            timelines.extend(c.timelines().keys().map(|t| t.to_string()));
        }
        // The recording's own timelines are there (blueprint: `blueprint`)...
        for t in ["iteration", "sim_time", "blueprint"] {
            assert!(timelines.contains(t), "{name}: {timelines:?}");
        }
        // ...and no wall clock, in either store.
        for t in [TimelineName::log_time(), TimelineName::log_tick()] {
            assert!(!timelines.contains(t.as_str()), "{name}: {timelines:?}");
        }
    }
}

#[test]
fn rewritten_recording_reads_back_with_the_same_series() {
    for name in ["paper-fig10-vel22", "robot-vel22-discrete"] {
        let d = tmpdir(&format!("rec-read-{name}"));
        let s = run_builtin(name, &d);
        let ins = inspect::read(&d.join(format!("{name}.rrd"))).unwrap();
        assert!(s.iterations > 0);
        assert_eq!(ins.iterations, s.iterations, "{name}");
        assert_eq!(ins.final_angle_deg(), Some(s.final_angle_deg), "{name}");
        let norm = ins.series("plots/task/norm").unwrap();
        let csv = column(&d.join(format!("{name}.csv")), "task_error");
        assert_eq!(norm.len(), csv.len(), "{name}");
        for (i, ((k, v), c)) in norm.iter().zip(&csv).enumerate() {
            assert_eq!(*k, i as i64, "{name}: iteration index");
            assert!(
                (v - c).abs() <= 1e-12 * c.abs().max(1.0),
                "{name}[{i}]: {v} vs {c}"
            );
        }
    }
}

/// Strings and 16-byte values found in a chunk's components.
fn blueprint_references(c: &Chunk) -> (Vec<String>, Vec<[u8; 16]>) {
    let (mut strings, mut uuids) = (Vec::new(), Vec::new());
    for list in c.components().list_arrays() {
        let values = list.values();
        match values.data_type() {
            DataType::Utf8 => {
                strings.extend(values.as_string::<i32>().iter().flatten().map(String::from))
            }
            DataType::FixedSizeList(_, 16) => {
                let bytes = values
                    .as_fixed_size_list()
                    .values()
                    .as_primitive::<UInt8Type>()
                    .values()
                    .to_vec();
                uuids.extend(bytes.chunks(16).map(|b| <[u8; 16]>::try_from(b).unwrap()));
            }
            _ => {}
        }
    }
    (strings, uuids)
}

fn uuid_text(b: &[u8; 16]) -> String {
    uuid::Uuid::from_bytes(*b).hyphenated().to_string()
}

#[test]
fn blueprint_references_point_at_its_renamed_containers_and_views() {
    let d = tmpdir("rec-blueprint");
    run_builtin("robot-vel22-discrete", &d);
    let all = chunks(&d.join("robot-vel22-discrete.rrd"));
    let blueprint: Vec<&Chunk> = all
        .iter()
        .filter(|(s, _)| s.is_blueprint())
        .map(|(_, c)| c)
        .collect();
    let paths: BTreeSet<String> = blueprint
        .iter()
        .map(|c| c.entity_path().to_string())
        .collect();
    let (mut contents, mut roots) = (Vec::new(), Vec::new());
    for c in &blueprint {
        let (s, u) = blueprint_references(c);
        contents.extend(
            s.into_iter()
                .filter(|s| s.starts_with("/container/") || s.starts_with("/view/")),
        );
        roots.extend(u);
    }
    // Robot layout: 3 containers of views and tabs, 2 spatial views, 4 plots,
    // 7 tabs of series.
    assert!(contents.len() >= 15, "{contents:?}");
    for c in &contents {
        assert!(paths.contains(c), "dangling {c}; paths {paths:?}");
    }
    assert_eq!(roots.len(), 1, "one root container");
    let root = format!("/container/{}", uuid_text(&roots[0]));
    assert!(paths.contains(&root), "root {root} missing from {paths:?}");
    // Renamed: the SDK's ids are random (version 4), the rewritten ones
    // version 8 (custom), derived from the blueprint's store id.
    for p in paths
        .iter()
        .filter(|p| p.starts_with("/container/") || p.starts_with("/view/"))
    {
        let id = p.split('/').nth(2).unwrap();
        assert_eq!(id.len(), 36, "{p}");
        assert_eq!(&id[14..15], "8", "not a rewritten id: {p}");
    }
    // Every container and view but the root is someone's content.
    let listed: BTreeSet<&String> = contents.iter().collect();
    for p in paths.iter().filter(|p| {
        (p.starts_with("/container/") || p.starts_with("/view/")) && p.split('/').count() == 3
    }) {
        assert!(*p == root || listed.contains(p), "{p} is in no container");
    }
}

/// No entity of a recording, of any kind (series, images, transforms,
/// arrows, boxes, events), has data past the run's last iteration on the
/// `iteration` timeline or past its last `sim_time` (the final angle is
/// logged at the last iteration, not one past it).
#[test]
fn no_entity_has_data_past_the_end_of_the_run() {
    for name in [
        "paper-fig7-foe",
        "robot-vel22-discrete",
        "robot-detect-moving-box",
    ] {
        let d = tmpdir(&format!("rec-extent-{name}"));
        let s = run_builtin(name, &d);
        let path = d.join(format!("{name}.rrd"));
        let last = s.iterations as i64 - 1;
        let times = column(&d.join(format!("{name}.csv")), "sim_time");
        let last_t = *times.last().unwrap();
        let (mut checked, mut entities) = (0, BTreeSet::new());
        for (store, c) in chunks(&path) {
            if store.is_blueprint() || c.is_static() {
                continue;
            }
            for (timeline, col) in c.timelines() {
                let max = col.times_raw().iter().copied().max().unwrap();
                match timeline.as_str() {
                    "iteration" => assert!(
                        max <= last,
                        "{name}: {} at iteration {max} > {last}",
                        c.entity_path()
                    ),
                    "sim_time" => assert!(
                        max as f64 * 1e-9 <= last_t + 1e-9,
                        "{name}: {} at sim_time {} s > {last_t} s",
                        c.entity_path(),
                        max as f64 * 1e-9
                    ),
                    other => panic!("{name}: unexpected timeline {other}"),
                }
                checked += col.times_raw().len();
            }
            entities.insert(c.entity_path().to_string());
        }
        // Images, transforms and series were all among the checked data.
        assert!(checked > 100, "{name}: {checked} time values");
        if name.starts_with("robot") {
            for e in ["/world/camera", "/world/camera/image", "/plots/joints/q0"] {
                assert!(
                    entities.contains(e),
                    "{name}: {e} not checked: {entities:?}"
                );
            }
        }
    }
}

/// Every view of the layout gets data: no empty FOE tab for an affine law,
/// no segmentation view without `[detection]`, and the segmentation is in
/// the layout when detection is on.
#[test]
fn every_view_of_the_layout_has_data() {
    for name in [
        "paper-fig7-foe",
        "paper-fig10-vel22",
        "robot-foe",
        "robot-vel22-discrete",
        "robot-detect-moving-box",
    ] {
        let d = tmpdir(&format!("rec-views-{name}"));
        run_builtin(name, &d);
        let ins = inspect::read(&d.join(format!("{name}.rrd"))).unwrap();
        let loaded = scenario::load(name).unwrap();
        let (v, _) = dynservo::run::prepare(loaded).unwrap();
        let spec = dynservo::run::layout_of(&v);
        let views = dynservo::record::views(&spec);
        for view in &views {
            let has_data = view.contents.iter().any(|c| {
                let prefix = c.trim_start_matches('/').trim_end_matches("/**");
                ins.entities
                    .iter()
                    .any(|e| e == prefix || e.starts_with(&format!("{prefix}/")))
            });
            assert!(
                has_data,
                "{name}: view `{}` {:?} has no data",
                view.name, view.contents
            );
        }
        let segmentation = views.iter().any(|v| v.name.starts_with("Moving regions"));
        assert_eq!(segmentation, spec.detection, "{name}");
        assert_eq!(
            views.iter().any(|v| v.class == "Spatial3D"),
            spec.robot,
            "{name}"
        );
    }
}

/// The arm is drawn solid: every URDF visual of the AFMA6 is a `Mesh3D`
/// with triangles and normals (no wireframe `Boxes3D`); every series is
/// drawn without the viewer's zoom aggregation.
#[test]
fn the_arm_is_solid_and_series_are_not_aggregated() {
    let d = tmpdir("rec-solid");
    run_builtin("robot-vel22-discrete", &d);
    let all = chunks(&d.join("robot-vel22-discrete.rrd"));
    let tri = rerun::Mesh3D::descriptor_triangle_indices().component;
    let normals = rerun::Mesh3D::descriptor_vertex_normals().component;
    let boxes = rerun::Boxes3D::descriptor_half_sizes().component;
    let aggregation = rerun::SeriesLines::descriptor_aggregation_policy().component;
    let (mut meshes, mut series_styles) = (BTreeSet::new(), BTreeSet::new());
    for (store, c) in &all {
        if store.is_blueprint() {
            continue;
        }
        let path = c.entity_path().to_string();
        assert!(
            !c.components().contains_component(boxes),
            "{path}: wireframe box"
        );
        if path.starts_with("/world/robot/") && c.components().contains_component(tri) {
            assert!(
                c.components().contains_component(normals),
                "{path}: no normals"
            );
            meshes.insert(path.clone());
        }
        if c.components().contains_component(aggregation) {
            series_styles.insert(path);
        }
    }
    // One mesh per `<visual>` of assets/afma6.urdf.
    let urdf =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/assets/afma6.urdf")).unwrap();
    assert_eq!(meshes.len(), urdf.matches("<visual>").count(), "{meshes:?}");
    for s in [
        "/plots/angle/deg",
        "/plots/translation/U",
        "/plots/tau/tau_c",
    ] {
        assert!(series_styles.contains(s), "{s}: {series_styles:?}");
    }
}
