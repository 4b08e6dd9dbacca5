//! The harnesses of the fuzz targets, one function per target, each taking
//! the fuzzer's bytes. The targets under `fuzz/fuzz_targets/` call nothing
//! else, and the stable replay test (`tests/integration/fuzz_replay.rs`)
//! calls the same functions on the regression corpus
//! (`tests/fuzz_regressions/<target>/`) and on the seeds
//! (`fuzz/seeds/<target>/`), so that `cargo test` re-runs every finding.
//!
//! Each function returns what the library returned (a value or a typed
//! error) and panics only when an invariant that the library promises is
//! broken (e.g. a NaN in an estimate report): a panic here, like a panic
//! inside the library, is a finding. See `docs/RELIABILITY.md`, "Fuzzing".

use crate::camera::Intrinsics;
use crate::motion::io::decode_gray;
use crate::motion::report::{check_frames, estimate_frames, EstimateReport};
use crate::motion::{EstimatorConfig, Method};
use crate::robot::{
    CameraTwist, Drive, LinkVisuals, RobotConfig, RobotError, RobotModel, RobotWorld, StepReport,
};
use crate::scenario::{self, InputError, LoadedScenario, ValidatedScenario};
use rapier3d_urdf::urdf_rs;
use std::path::{Path, PathBuf};

/// The source name the scenario target gives its input (as if it were the
/// file `scenarios/fuzz.toml`).
pub const SCENARIO_SOURCE: &str = "fuzz.toml";

/// The directory the scenario target's input is taken to be in: the
/// crate's `scenarios/`, so that `urdf = "../assets/afma6.urdf"` names the
/// real file.
pub fn scenario_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios")
}

/// Target `scenario`: bytes → UTF-8 → [`scenario::parse`] → the whole
/// validation ([`scenario::validate`]) of the scenario loaded from
/// [`scenario_dir`]. `None` when the bytes are not UTF-8 (a scenario file is
/// read as text). A validated scenario must serialise back to TOML that
/// parses and validates again (what a recording stores).
pub fn scenario(data: &[u8]) -> Option<Result<ValidatedScenario, InputError>> {
    let text = std::str::from_utf8(data).ok()?;
    let load = |text: &str| {
        let sc = scenario::parse(text, SCENARIO_SOURCE)?;
        scenario::validate(LoadedScenario {
            scenario: sc,
            source: SCENARIO_SOURCE.to_string(),
            base_dir: scenario_dir(),
            text: text.to_string(),
        })
    };
    let result = load(text);
    match &result {
        Ok(v) => {
            let again = v.scenario().to_toml();
            if let Err(e) = load(&again) {
                panic!("a validated scenario does not load back from its TOML: {e}\n{again}");
            }
        }
        Err(e) => assert!(!e.to_string().is_empty()),
    }
    Some(result)
}

/// What the URDF target produced: the model (or why not), the physics
/// step of its world when it has a usable start pose, and the visuals of
/// every link of the parsed document, if it parsed at all.
#[derive(Debug)]
pub struct UrdfOutcome {
    /// [`RobotModel::parse`] with the camera link `camera`.
    pub model: Result<RobotModel, RobotError>,
    /// When the model parsed and `start_pose(None)` is Ok: the report of
    /// one step (zero twist) of its world ([`urdf_world_config`]), or why
    /// the step was refused. The world itself always builds (see
    /// [`urdf`]).
    pub step: Option<Result<StepReport, RobotError>>,
    /// `link_visuals` of the document as urdf-rs read it (also when the
    /// model is refused), with its warnings.
    pub visuals: Option<(Vec<LinkVisuals>, Vec<String>)>,
}

/// The `[robot]` section the URDF target builds its worlds with: kinematic
/// drive, no settling, everything else default (the camera link `camera`,
/// the default start pose of the model).
pub fn urdf_world_config() -> RobotConfig {
    RobotConfig {
        drive: Drive::Kinematic,
        settle_time: 0.0,
        ..RobotConfig::default()
    }
}

/// Target `urdf`: bytes → UTF-8 → [`RobotModel::parse`] with mesh paths
/// resolved from the crate's `assets/`, plus the link visuals of any
/// document urdf-rs reads; a model's forward kinematics and Jacobian at
/// zero are evaluated too. When the model's default start pose is usable
/// (`start_pose(None)` is Ok), the whole path through rapier runs: the
/// world is built ([`RobotWorld::from_model`] with [`urdf_world_config`])
/// and stepped once with a zero twist. A model whose start pose is usable
/// must give a world (a refusal there is a finding), and the camera pose
/// after the step is finite. `None` when the bytes are not UTF-8.
pub fn urdf(data: &[u8]) -> Option<UrdfOutcome> {
    let text = std::str::from_utf8(data).ok()?;
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets");
    let model = RobotModel::parse(text, "fuzz.urdf", &dir, "camera");
    let mut step = None;
    match &model {
        Ok(m) => {
            assert_eq!(m.visuals.len(), m.robot.links.len());
            let q = vec![0.0; m.chain.dof()];
            let _ = m.chain.forward(&q);
            let _ = m.chain.jacobian(&q);
            let _ = m.check_within_limits(&q);
            if m.start_pose(None).is_ok() {
                let cfg = urdf_world_config();
                let mut world = match RobotWorld::from_model(&cfg, m.clone()) {
                    Ok(w) => w,
                    Err(e) => panic!("a model with a usable start pose gives no world: {e}"),
                };
                let r = world.step(CameraTwist::default(), cfg.physics_dt);
                let p = world.camera_pose();
                assert!(
                    p.translation.is_finite() && p.rotation.is_finite(),
                    "camera pose after a step: {p:?}"
                );
                step = Some(r);
            }
        }
        Err(e) => assert!(!e.to_string().is_empty()),
    }
    let visuals = urdf_rs::read_from_string(text).ok().map(|robot| {
        let mut warnings = Vec::new();
        let v = crate::robot::visuals::link_visuals(&robot, &dir, &mut warnings);
        assert_eq!(v.len(), robot.links.len());
        (v, warnings)
    });
    Some(UrdfOutcome {
        model,
        step,
        visuals,
    })
}

/// The input of the [`estimate`] target, split by [`split_estimate_input`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimateInput<'a> {
    /// The method (`--method`).
    pub method: Method,
    /// `--fov` in degrees, if given.
    pub fov: Option<f64>,
    /// The encoded first frame.
    pub frame0: &'a [u8],
    /// The encoded second frame.
    pub frame1: &'a [u8],
}

/// Splits the input of the [`estimate`] target: `[selector, fov, n (u32
/// little-endian, 4 bytes), frame 0 (n bytes), frame 1 (the rest)]`.
/// `selector % 3` picks the method (`foe`, `affine`, `robust`); with its
/// high bit set, `--fov fov` (degrees) is passed. When `n` runs past the
/// end, both frames are the bytes after the header. `None` when shorter
/// than the header.
pub fn split_estimate_input(data: &[u8]) -> Option<EstimateInput<'_>> {
    let (head, rest) = data.split_first_chunk::<6>()?;
    let method = [Method::Foe, Method::Affine, Method::Robust][usize::from(head[0] % 3)];
    let fov = (head[0] & 0x80 != 0).then_some(f64::from(head[1]));
    let n = u32::from_le_bytes([head[2], head[3], head[4], head[5]]) as usize;
    let (frame0, frame1) = if n <= rest.len() {
        rest.split_at(n)
    } else {
        (rest, rest)
    };
    Some(EstimateInput {
        method,
        fov,
        frame0,
        frame1,
    })
}

/// Builds the input of the [`estimate`] target from two encoded frames (the
/// inverse of [`split_estimate_input`]; `method_index` 0, 1, 2 for `foe`,
/// `affine`, `robust`).
pub fn join_estimate_input(method_index: u8, fov: Option<u8>, f0: &[u8], f1: &[u8]) -> Vec<u8> {
    let sel = (method_index % 3) | if fov.is_some() { 0x80 } else { 0 };
    let mut v = vec![sel, fov.unwrap_or(0)];
    v.extend_from_slice(&(f0.len() as u32).to_le_bytes());
    v.extend_from_slice(f0);
    v.extend_from_slice(f1);
    v
}

/// Target `estimate`: two frames (see [`split_estimate_input`]) decoded
/// with [`decode_gray`] and estimated as `dynservo estimate` does (frame
/// checks, optional `--fov` intrinsics, default configuration with the
/// chosen method). Returns the report, or the bad-input error; `None` when
/// the input is shorter than its header. A report never holds a NaN, and a
/// FOE or affine parameters in it are finite.
pub fn estimate(data: &[u8]) -> Option<Result<EstimateReport, crate::motion::io::InputError>> {
    let EstimateInput {
        method,
        fov,
        frame0: b0,
        frame1: b1,
    } = split_estimate_input(data)?;
    let (p0, p1) = (Path::new("frame0"), Path::new("frame1"));
    let bad = |p: &Path, m: String| crate::motion::io::InputError::new(p, m);
    let run = || {
        let f0 = decode_gray(b0).map_err(|m| bad(p0, m))?;
        let f1 = decode_gray(b1).map_err(|m| bad(p1, m))?;
        let cfg = EstimatorConfig {
            method,
            ..EstimatorConfig::default()
        };
        check_frames((p0, &f0), (p1, &f1), &cfg)?;
        let intrinsics = match fov {
            Some(fov) => Some(
                Intrinsics::from_hfov(f0.width, f0.height, fov.to_radians())
                    .map_err(|e| bad(Path::new("--fov"), e.to_string()))?,
            ),
            None => None,
        };
        estimate_frames((p0, &f0), (p1, &f1), intrinsics, &cfg)
    };
    let result = run();
    match &result {
        Ok(r) => {
            let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
            assert!(r.foe.is_none_or(|f| finite(&f)), "FOE not finite: {r:?}");
            assert!(
                r.affine.is_none_or(|a| finite(&a)),
                "affine not finite: {r:?}"
            );
            assert!(r.inv_tau.is_none_or(f64::is_finite), "1/tau: {r:?}");
            assert!(r.condition.is_none_or(|c| !c.is_nan()), "condition: {r:?}");
            assert_eq!(r.status == "ok", r.message.is_none(), "{r:?}");
            let _ = r.to_string();
            let _ = serde_json::to_string(r).expect("report serialises");
        }
        Err(e) => assert!(!e.message.is_empty()),
    }
    Some(result)
}

/// Target `rrd`: bytes → [`crate::record::inspect::read_bytes`], what
/// `dynservo inspect` runs on a file. A truncated recording never claims
/// more bytes decoded than it has.
#[cfg(feature = "rerun")]
pub fn rrd(
    data: &[u8],
) -> Result<crate::record::inspect::Inspection, crate::record::inspect::InspectError> {
    use crate::record::inspect::{read_bytes, InspectError};
    let result = read_bytes(data, "fuzz.rrd");
    match &result {
        Ok(i) => {
            let _ = i.to_string();
        }
        Err(e) => {
            if let InspectError::Truncated {
                bytes_decoded,
                file_len,
                ..
            } = e
            {
                assert!(bytes_decoded <= file_len, "{e}");
                assert_eq!(*file_len, data.len() as u64);
            }
            assert!(!e.to_string().is_empty());
        }
    }
    result
}

/// The source name the sweep target gives its input.
#[cfg(feature = "study")]
pub const SWEEP_SOURCE: &str = "fuzz-sweep.toml";

/// Target `sweep`: bytes → UTF-8 → [`crate::study::file::parse_sweep`] →
/// [`crate::study::Plan::new`] (bases resolved from `scenarios/sweeps/`),
/// then the first 16 and last 4 cases made and their scenarios built. Each
/// case has one value per column and its own index; a refused combination
/// is a message, never a panic. Returns the number of cases.
#[cfg(feature = "study")]
pub fn sweep(data: &[u8]) -> Option<Result<u64, InputError>> {
    use crate::study::{file::parse_sweep, LoadedSweep, Plan};
    let text = std::str::from_utf8(data).ok()?;
    let plan = parse_sweep(text, SWEEP_SOURCE).and_then(|file| {
        Plan::new(LoadedSweep {
            file,
            source: SWEEP_SOURCE.into(),
            base_dir: scenario_dir().join("sweeps"),
            text: text.into(),
        })
    });
    let plan = match plan {
        Ok(p) => p,
        Err(e) => {
            assert!(!e.to_string().is_empty());
            return Some(Err(e));
        }
    };
    let n = plan.len();
    assert!(n >= 1, "a plan without cases");
    for i in (0..n.min(16)).chain(n.saturating_sub(4).max(16.min(n))..n) {
        let (c, scenario) = plan.case_and_scenario(i);
        assert_eq!(c.index, i);
        assert_eq!(c.values.len(), plan.columns().len(), "case {i}");
        assert!(!plan.group(&c).is_empty());
        if let Err(e) = scenario {
            assert!(!e.is_empty(), "case {i}: an empty refusal");
        }
    }
    Some(Ok(n))
}
