//! `dynservo robot FILE.urdf`: what a URDF offers the workbench — its
//! chains, actuated, fixed and held joints, the links that can carry the
//! camera — and, with `--scenario-out`, a starter robot scenario for the
//! arm whose `[robot.start]` the arm reaches with room to travel.
//!
//! The file is read with the guards of [`RobotModel::load`] (a regular
//! file, at most [`crate::robot::model::MAX_URDF_BYTES`]) and checked by [`RobotModel::parse`]
//! (well-formed XML, one tree, supported joints, finite numbers): a broken
//! file is a located error, exit status 2. The listing itself comes from one
//! urdf-rs parse; each candidate camera link is then checked by
//! [`RobotModel::parse`] as a run would load it (which parses again: the
//! checks are the model's, not a copy).
//!
//! The start is searched deterministically ([`find_start`]): camera heights
//! around [`TARGET_HEIGHT_M`] looking [`LOOK_DOWN_DEG`] below the horizontal,
//! the arm's base on the floor or on a pedestal, over headings and
//! horizontal distances from the base. Each candidate is solved by
//! [`solve_start`] (as validation solves it), must keep
//! [`MIN_START_LIMIT_DISTANCE`] from every joint limit, and must then
//! follow the run's expected camera path ([`travel_check`]) without
//! reaching a limit or a singularity.

use super::args::RobotArgs;
use crate::camera::Pose;
use crate::robot::chain::rotation_log;
use crate::robot::dls::{limit_avoidance, DampedInverse};
use crate::robot::{
    solve_start, CameraStart, Chain, JointKind, RobotConfig, RobotError, RobotModel,
};
use crate::run::RunError;
use crate::scenario::InputError;
use crate::world::RobotLoopConfig;
use glam::{DQuat, DVec3};
use nalgebra::DVector;
use rapier3d_urdf::urdf_rs;
use serde::Serialize;
use std::collections::{HashMap, HashSet};
use std::fmt::{self, Write as _};

use std::path::{Component, Path, PathBuf};

/// Height of the camera above the floor the starter scenario aims at, m.
pub const TARGET_HEIGHT_M: f64 = 1.2;

/// Angle of the optical axis below the horizontal in the starter scenario,
/// degrees.
pub const LOOK_DOWN_DEG: f64 = 70.0;

/// Smallest normalised distance of every joint to its limits at the start
/// ([`crate::robot::StartSolution::limit_distance`]; 0.5 is mid-range).
pub const MIN_START_LIMIT_DISTANCE: f64 = 0.1;

/// Smallest normalised limit distance allowed along the expected path.
pub const MIN_PATH_LIMIT_DISTANCE: f64 = 0.05;

/// Smallest singular value of the camera Jacobian allowed along the path:
/// above the world's default `pinv_threshold` (0.05), below which the
/// inverse is damped and the camera no longer follows the commanded twist.
pub const MIN_PATH_SIGMA: f64 = 0.06;

/// Largest joint speed along the expected path, as a fraction of the
/// joint's velocity limit: the law commands faster turns than the path's
/// (up to `max_rotation_rate`), and the world scales a twist that needs a
/// joint beyond its limit down.
pub const MAX_VELOCITY_RATIO: f64 = 0.3;

/// Duration of the expected path the arm must follow, s: 0.8 m of travel
/// at 0.05 m/s, 64 iterations of 0.25 s (the starter scenarios of the
/// Panda, iiwa, AFMA6, UR5 and xArm6 converge after 58 to 64). A longer
/// path reaches the end of the Panda's and the iiwa's workspace.
pub const PATH_DURATION_S: f64 = 16.0;

/// How far the expected path is followed to see how much room is left
/// after the run, s.
pub const PATH_HORIZON_S: f64 = 20.0;

/// Time constant of the expected alignment, s (the discrete Eq. 22 law
/// with λ = 1 brings the angle from 28° to 0.3° in about 15 s).
pub const ALIGNMENT_TAU_S: f64 = 3.2;

/// Speed of the starter scenario's translation, m/s.
const SPEED: f64 = 0.05;

/// Iterations of the starter scenario.
pub const ITERATIONS: u32 = 80;

/// Names that make a link a likelier camera link, most likely first.
const PREFERRED: [&str; 5] = ["camera", "tool0", "flange", "ee", "hand"];

fn input(source: &str, message: impl Into<String>) -> RunError {
    RunError::Input(InputError::plain(source, message))
}

/// A robot error as bad input: the same one-line message, with the file
/// (and line and column, for XML) as the source.
fn robot_input(file: &str, e: &RobotError) -> RunError {
    if let RobotError::Xml {
        line: Some(l),
        column: Some(c),
        message,
        ..
    } = e
    {
        return RunError::Input(InputError {
            source: file.to_string(),
            line: Some(*l as usize),
            column: Some(*c as usize),
            field: None,
            message: format!("invalid URDF: {message}"),
        });
    }
    let s = e.to_string();
    if let Some(i) = s
        .strip_prefix(file)
        .and_then(|rest| rest.find(": "))
        .map(|i| i + file.len())
    {
        return input(&s[..i], &s[i + 2..]);
    }
    input(file, s)
}

/// Reads a URDF file as [`RobotModel::load`] does.
fn read_urdf(path: &Path, file: &str) -> Result<String, RobotError> {
    crate::robot::model::read_urdf_file(path, file)
}

/// The name of a joint kind as the listing prints it.
fn type_name(t: &urdf_rs::JointType) -> &'static str {
    match t {
        urdf_rs::JointType::Revolute => "revolute",
        urdf_rs::JointType::Continuous => "continuous",
        urdf_rs::JointType::Prismatic => "prismatic",
        urdf_rs::JointType::Fixed => "fixed",
        urdf_rs::JointType::Floating => "floating",
        urdf_rs::JointType::Planar => "planar",
        urdf_rs::JointType::Spherical => "spherical",
    }
}

/// One joint on a chain of the listing.
#[derive(Debug, Clone, Serialize)]
pub struct ListedJoint {
    /// The URDF joint name.
    pub name: String,
    /// `revolute`, `continuous`, `prismatic` or `fixed`.
    #[serde(rename = "type")]
    pub kind: String,
}

/// A chain from the root to one leaf link.
#[derive(Debug, Clone, Serialize)]
pub struct ListedChain {
    /// The leaf link.
    pub leaf: String,
    /// The joints root → leaf.
    pub joints: Vec<ListedJoint>,
    /// How many of them move.
    pub actuated: usize,
}

/// An actuated joint, its type and limits.
#[derive(Debug, Clone, Serialize)]
pub struct ActuatedJoint {
    /// The URDF joint name.
    pub name: String,
    /// `revolute`, `continuous` or `prismatic`.
    #[serde(rename = "type")]
    pub kind: String,
    /// Lower limit, degrees (revolute) or m (prismatic); none when continuous.
    pub lower: Option<f64>,
    /// Upper limit, same unit.
    pub upper: Option<f64>,
    /// `deg` or `m`.
    pub unit: &'static str,
    /// Effort limit from the URDF (N·m or N).
    pub effort: f64,
    /// Velocity limit from the URDF (rad/s or m/s).
    pub velocity: f64,
    /// Position on the chosen camera chain (0-based, the index in
    /// `q_start`), or none when the joint is held.
    pub chain_index: Option<usize>,
    /// The position a held joint is held at (same unit as the limits).
    pub held_at: Option<f64>,
    /// The joint it mimics, if any.
    pub mimics: Option<String>,
    /// For a held joint, the moving link the physics merges its child into
    /// (a held joint is fixed at its position and folded like a fixed one).
    pub folded_into: Option<String>,
}

/// A fixed joint and the moving link the physics merges its child into.
#[derive(Debug, Clone, Serialize)]
pub struct FixedJoint {
    /// The URDF joint name.
    pub name: String,
    /// Its parent link.
    pub parent: String,
    /// Its child link.
    pub child: String,
    /// The link that carries the child in the physics (the first moving
    /// link above it, or the root).
    pub folded_into: String,
}

/// A leaf link at the end of a chain with at least six actuated joints.
#[derive(Debug, Clone, Serialize)]
pub struct Candidate {
    /// The link.
    pub link: String,
    /// Actuated joints root → link.
    pub actuated: usize,
    /// Gripper joints (mimic joints, fingers) on the way, which keep the
    /// link from being the default.
    pub gripper_joints: Vec<String>,
    /// Why the workbench cannot use it (the chain cannot steer the camera),
    /// if it cannot.
    pub unusable: Option<String>,
    /// Whether it is the default camera link.
    pub default: bool,
}

/// What `dynservo robot` found in a URDF.
#[derive(Debug, Clone, Serialize)]
pub struct RobotListing {
    /// The file, as named on the command line.
    pub file: String,
    /// The `<robot name>`.
    pub robot: String,
    /// Number of links.
    pub links: usize,
    /// Number of joints.
    pub joints: usize,
    /// The root link.
    pub root: String,
    /// Chains root → each leaf.
    pub chains: Vec<ListedChain>,
    /// The camera link the rest of the listing is for.
    pub camera_link: String,
    /// Actuated joints: the chain's in order, then the held ones.
    pub actuated_joints: Vec<ActuatedJoint>,
    /// Fixed joints of the file.
    pub fixed_joints: Vec<FixedJoint>,
    /// Candidate camera links.
    pub candidates: Vec<Candidate>,
    /// Problems that do not stop a run (massless links, missing meshes).
    pub warnings: Vec<String>,
    /// The starter scenario written with `--scenario-out`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub scenario: Option<WrittenScenario>,
}

/// The starter scenario `--scenario-out` wrote.
#[derive(Debug, Clone, Serialize)]
pub struct WrittenScenario {
    /// The file written.
    pub path: String,
    /// The URDF path written in it (relative to its folder).
    pub urdf: String,
    /// `[robot] base_xyz`.
    pub base_xyz: [f64; 3],
    /// `[robot.start]`.
    pub start: CameraStart,
    /// The start joint positions it solves to (chain order, rad or m).
    pub q_start: Vec<f64>,
    /// The smallest normalised limit distance at the start.
    pub start_limit_distance: f64,
    /// The expected path's check.
    pub travel: Travel,
}

/// The outcome of following the run's expected camera path.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Travel {
    /// Smallest normalised limit distance over the first
    /// [`PATH_DURATION_S`] (0 at a limit).
    pub min_limit_distance: f64,
    /// Smallest singular value of the camera Jacobian over that time.
    pub min_sigma: f64,
    /// Largest distance of the camera from the path over that time, m.
    pub max_error_m: f64,
    /// Height of the camera after that time, m.
    pub end_height_m: f64,
    /// Largest joint speed over that time as a fraction of the joint's
    /// URDF velocity limit (0 when no joint has one).
    pub max_velocity_ratio: f64,
    /// How long, up to [`PATH_HORIZON_S`], the arm follows the path with
    /// [`MIN_PATH_LIMIT_DISTANCE`] to its limits, [`MIN_PATH_SIGMA`] from a
    /// singularity and within 5 mm of it, s: the room left after the run.
    pub clear_s: f64,
}

impl Travel {
    /// Whether the arm follows the path for [`PATH_DURATION_S`] with room
    /// to spare, the camera staying 0.3 m above the floor.
    pub fn ok(&self) -> bool {
        self.clear_s >= PATH_DURATION_S - 1e-9
            && self.end_height_m >= 0.3
            && self.max_velocity_ratio <= MAX_VELOCITY_RATIO
    }
}

/// The tree of a parsed URDF, by link and joint index.
struct Tree<'a> {
    robot: &'a urdf_rs::Robot,
    link: HashMap<&'a str, usize>,
    parent_joint: HashMap<usize, usize>,
    children: Vec<Vec<usize>>,
    root: usize,
}

impl<'a> Tree<'a> {
    /// The tree; `None` when it is not one (the checks of
    /// [`RobotModel::parse`] have passed before, so it always is).
    fn new(robot: &'a urdf_rs::Robot) -> Option<Self> {
        let link: HashMap<&str, usize> = robot
            .links
            .iter()
            .enumerate()
            .map(|(i, l)| (l.name.as_str(), i))
            .collect();
        let mut parent_joint = HashMap::new();
        let mut children = vec![Vec::new(); robot.links.len()];
        for (ji, j) in robot.joints.iter().enumerate() {
            let (p, c) = (
                link.get(j.parent.link.as_str())?,
                link.get(j.child.link.as_str())?,
            );
            parent_joint.insert(*c, ji);
            children[*p].push(ji);
        }
        let root = (0..robot.links.len()).find(|i| !parent_joint.contains_key(i))?;
        Some(Self {
            robot,
            link,
            parent_joint,
            children,
            root,
        })
    }

    /// Joint indices root → `leaf`.
    fn path(&self, leaf: usize) -> Vec<usize> {
        let mut path = Vec::new();
        let mut l = leaf;
        while let Some(&ji) = self.parent_joint.get(&l) {
            if path.len() > self.robot.joints.len() {
                break;
            }
            path.push(ji);
            l = self.link[self.robot.joints[ji].parent.link.as_str()];
        }
        path.reverse();
        path
    }

    fn actuated(&self, ji: usize) -> bool {
        self.robot.joints[ji].joint_type != urdf_rs::JointType::Fixed
    }

    /// Whether a joint moves anything below link `l`.
    fn actuated_below(&self, l: usize, depth: usize) -> bool {
        depth <= self.robot.links.len()
            && self.children[l].iter().any(|&ji| {
                self.actuated(ji)
                    || self.actuated_below(
                        self.link[self.robot.joints[ji].child.link.as_str()],
                        depth + 1,
                    )
            })
    }

    /// Gripper joints: those that mimic or are mimicked, and actuated
    /// sibling joints (two or more on one link) with nothing moving below
    /// them (fingers without `<mimic>`).
    fn gripper_joints(&self) -> HashSet<usize> {
        let by_name: HashMap<&str, usize> = self
            .robot
            .joints
            .iter()
            .enumerate()
            .map(|(i, j)| (j.name.as_str(), i))
            .collect();
        let mut out = HashSet::new();
        for (ji, j) in self.robot.joints.iter().enumerate() {
            if let Some(m) = &j.mimic {
                out.insert(ji);
                if let Some(&k) = by_name.get(m.joint.as_str()) {
                    out.insert(k);
                }
            }
        }
        for kids in &self.children {
            let tips: Vec<usize> = kids
                .iter()
                .copied()
                .filter(|&ji| {
                    self.actuated(ji)
                        && !self
                            .actuated_below(self.link[self.robot.joints[ji].child.link.as_str()], 0)
                })
                .collect();
            if tips.len() >= 2 {
                out.extend(tips);
            }
        }
        out
    }
}

/// How much a link's name suggests a camera or tool frame (higher: more).
fn preference(name: &str) -> usize {
    let n = name.to_ascii_lowercase();
    PREFERRED
        .iter()
        .position(|p| n.contains(p))
        .map_or(0, |i| PREFERRED.len() - i)
}

/// A limit in the listing's unit.
fn shown(kind: JointKind, v: f64) -> f64 {
    if kind == JointKind::Revolute {
        v.to_degrees()
    } else {
        v
    }
}

/// Runs `dynservo robot`.
pub fn robot(a: &RobotArgs) -> Result<(), RunError> {
    let file = a.urdf.display().to_string();
    let text = read_urdf(&a.urdf, &file).map_err(|e| robot_input(&file, &e))?;
    let dir = a
        .urdf
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("."));
    // The listing's one urdf-rs parse; when it fails, the model's parse
    // says where.
    let robot = match urdf_rs::read_from_string(&text) {
        Ok(r) => r,
        Err(e) => {
            return Err(match RobotModel::parse(&text, &file, &dir, "") {
                Err(m) => robot_input(&file, &m),
                Ok(_) => input(&file, format!("invalid URDF: {e}")),
            })
        }
    };
    // The tree checks of a run's loading: the camera link named here is the
    // first link, whose chain may be too short; only a broken file fails.
    let probe = robot.links.first().map_or("", |l| l.name.as_str());
    match RobotModel::parse(&text, &file, &dir, probe) {
        Ok(_)
        | Err(RobotError::NoCameraLink { .. })
        | Err(RobotError::TooFewJoints { .. })
        | Err(RobotError::CannotSteer { .. }) => {}
        Err(e) => return Err(robot_input(&file, &e)),
    }
    if let Some(out) = &a.scenario_out {
        check_writable(out)?;
    }
    let tree = Tree::new(&robot).ok_or_else(|| input(&file, "invalid URDF: not a tree"))?;
    let grippers = tree.gripper_joints();

    // Chains to every leaf, and the candidates among them.
    let mut chains = Vec::new();
    let mut candidates = Vec::new();
    let mut models: Vec<Option<RobotModel>> = Vec::new();
    for leaf in (0..robot.links.len()).filter(|&l| tree.children[l].is_empty()) {
        let path = tree.path(leaf);
        let actuated = path.iter().filter(|&&ji| tree.actuated(ji)).count();
        let name = robot.links[leaf].name.clone();
        chains.push(ListedChain {
            leaf: name.clone(),
            joints: path
                .iter()
                .map(|&ji| ListedJoint {
                    name: robot.joints[ji].name.clone(),
                    kind: type_name(&robot.joints[ji].joint_type).into(),
                })
                .collect(),
            actuated,
        });
        if actuated < 6 {
            continue;
        }
        let (model, unusable) = match RobotModel::parse(&text, &file, &dir, &name) {
            Ok(m) => (Some(m), None),
            Err(e) => (None, Some(e.to_string())),
        };
        candidates.push(Candidate {
            link: name,
            actuated,
            gripper_joints: path
                .iter()
                .filter(|ji| grippers.contains(ji))
                .map(|&ji| robot.joints[ji].name.clone())
                .collect(),
            unusable,
            default: false,
        });
        models.push(model);
    }
    let best = (0..candidates.len())
        .filter(|&i| models[i].is_some())
        .max_by_key(|&i| {
            let c = &candidates[i];
            (
                c.gripper_joints.is_empty(),
                c.actuated,
                preference(&c.link),
                std::cmp::Reverse(i),
            )
        });
    if let Some(i) = best {
        candidates[i].default = true;
    }

    let model = match (&a.camera_link, best) {
        (Some(l), _) => match candidates.iter().position(|c| &c.link == l) {
            Some(i) if models[i].is_some() => models[i].take().unwrap(),
            _ => RobotModel::parse(&text, &file, &dir, l).map_err(|e| robot_input(&file, &e))?,
        },
        (None, Some(i)) => models[i].take().unwrap(),
        (None, None) => {
            let listing = RobotListing::partial(&file, &robot, &tree, chains, candidates);
            print_listing(&listing, a.json)?;
            return Err(input(
                &file,
                "no link ends a chain of at least 6 actuated joints that can steer the camera \
                 (see the chains above); name one with --camera-link",
            ));
        }
    };

    let mut listing = RobotListing::partial(&file, &robot, &tree, chains, candidates);
    listing.camera_link = robot.links[model.camera_link].name.clone();
    listing.warnings = model.warnings.clone();
    listing.actuated_joints = actuated_joints(&model);
    listing.fixed_joints = fixed_joints(&model);

    if let Some(out) = &a.scenario_out {
        listing.scenario = Some(write_scenario(&model, &a.urdf, out)?);
    }
    print_listing(&listing, a.json)
}

impl RobotListing {
    /// The listing without the parts that depend on the chosen camera link.
    fn partial(
        file: &str,
        robot: &urdf_rs::Robot,
        tree: &Tree,
        chains: Vec<ListedChain>,
        candidates: Vec<Candidate>,
    ) -> Self {
        Self {
            file: file.to_string(),
            robot: robot.name.clone(),
            links: robot.links.len(),
            joints: robot.joints.len(),
            root: robot.links[tree.root].name.clone(),
            chains,
            camera_link: String::new(),
            actuated_joints: Vec::new(),
            fixed_joints: Vec::new(),
            candidates,
            warnings: Vec::new(),
            scenario: None,
        }
    }
}

/// The actuated joints of `model`: the chain's in order, then the held ones.
fn actuated_joints(model: &RobotModel) -> Vec<ActuatedJoint> {
    let urdf = |name: &str| model.robot.joints.iter().find(|j| j.name == name);
    let (_, host) = model.physics_robot();
    let host_of = |link: &str| {
        let i = model.robot.links.iter().position(|l| l.name == link)?;
        host.get(i).map(|&(h, _)| model.robot.links[h].name.clone())
    };
    let mut out = Vec::new();
    for (k, &ji) in model.chain.actuated.iter().enumerate() {
        let j = &model.chain.joints[ji];
        let u = urdf(&j.name);
        let continuous = u.is_some_and(|u| u.joint_type == urdf_rs::JointType::Continuous);
        out.push(ActuatedJoint {
            name: j.name.clone(),
            kind: u.map_or("revolute", |u| type_name(&u.joint_type)).into(),
            lower: (!continuous).then(|| shown(j.kind, j.lower)),
            upper: (!continuous).then(|| shown(j.kind, j.upper)),
            unit: if j.kind == JointKind::Prismatic {
                "m"
            } else {
                "deg"
            },
            effort: j.effort,
            velocity: j.velocity,
            chain_index: Some(k),
            held_at: None,
            mimics: u.and_then(|u| u.mimic.as_ref().map(|m| m.joint.clone())),
            folded_into: None,
        });
    }
    for h in &model.held {
        let Some(u) = urdf(&h.name) else { continue };
        let continuous = u.joint_type == urdf_rs::JointType::Continuous;
        out.push(ActuatedJoint {
            name: h.name.clone(),
            kind: type_name(&u.joint_type).into(),
            lower: (!continuous).then(|| shown(h.kind, u.limit.lower)),
            upper: (!continuous).then(|| shown(h.kind, u.limit.upper)),
            unit: if h.kind == JointKind::Prismatic {
                "m"
            } else {
                "deg"
            },
            effort: u.limit.effort,
            velocity: u.limit.velocity,
            chain_index: None,
            held_at: Some(shown(h.kind, h.value)),
            mimics: u.mimic.as_ref().map(|m| m.joint.clone()),
            folded_into: host_of(&u.child.link),
        });
    }
    out
}

/// The fixed joints of the file with the link the physics folds each
/// child into ([`RobotModel::physics_robot`]).
fn fixed_joints(model: &RobotModel) -> Vec<FixedJoint> {
    let (_, host) = model.physics_robot();
    let index: HashMap<&str, usize> = model
        .robot
        .links
        .iter()
        .enumerate()
        .map(|(i, l)| (l.name.as_str(), i))
        .collect();
    model
        .robot
        .joints
        .iter()
        .filter(|j| j.joint_type == urdf_rs::JointType::Fixed)
        .map(|j| {
            let child = index.get(j.child.link.as_str()).copied();
            FixedJoint {
                name: j.name.clone(),
                parent: j.parent.link.clone(),
                child: j.child.link.clone(),
                folded_into: child
                    .and_then(|c| host.get(c))
                    .map_or(j.parent.link.clone(), |&(h, _)| {
                        model.robot.links[h].name.clone()
                    }),
            }
        })
        .collect()
}

/// Prints the listing as text or JSON (warnings on stderr).
fn print_listing(l: &RobotListing, json: bool) -> Result<(), RunError> {
    for w in &l.warnings {
        eprintln!("warning: {w}");
    }
    if json {
        let text = serde_json::to_string_pretty(l).map_err(|e| RunError::Failed(e.to_string()))?;
        println!("{text}");
    } else {
        print!("{l}");
    }
    Ok(())
}

/// Pads `s` to `w` characters (not bytes: names and units are Unicode).
fn pad(s: &str, w: usize) -> String {
    let n = s.chars().count();
    format!("{s}{}", " ".repeat(w.saturating_sub(n)))
}

/// `s` right-aligned in `w` characters.
fn rpad(s: &str, w: usize) -> String {
    let n = s.chars().count();
    format!("{}{s}", " ".repeat(w.saturating_sub(n)))
}

/// A limit or position in its unit, for the table.
fn value(v: Option<f64>, unit: &str) -> String {
    match v {
        None => "-".into(),
        Some(v) if unit == "deg" => format!("{v:.1}°"),
        Some(v) => format!("{v:.3} m"),
    }
}

/// A limit of the URDF rounded to 0.001 for the table (`87`, `2.175`,
/// `3.142`).
fn compact(v: f64) -> f64 {
    (v * 1e3).round() / 1e3
}

/// Joints `a → b → …` wrapped at about 96 columns, each line indented.
fn wrapped(items: &[String], indent: usize) -> String {
    let mut out = String::new();
    let mut line = String::new();
    for (i, it) in items.iter().enumerate() {
        let piece = if i == 0 {
            it.clone()
        } else {
            format!(" → {it}")
        };
        if !line.is_empty() && indent + line.chars().count() + piece.chars().count() > 96 {
            out += &format!("{}{line}\n", " ".repeat(indent));
            line = piece.trim_start().to_string();
        } else {
            line += &piece;
        }
    }
    if !line.is_empty() {
        out += &format!("{}{line}\n", " ".repeat(indent));
    }
    out
}

impl fmt::Display for RobotListing {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "{}: robot `{}`, {} links, {} joints, root link `{}`",
            self.file, self.robot, self.links, self.joints, self.root
        )?;
        writeln!(f, "\nChains (root → leaf):")?;
        let w = self
            .chains
            .iter()
            .map(|c| c.leaf.chars().count())
            .max()
            .unwrap_or(0);
        for c in &self.chains {
            let fixed = c.joints.len() - c.actuated;
            writeln!(
                f,
                "  {}  {} actuated, {} fixed",
                pad(&c.leaf, w),
                c.actuated,
                fixed
            )?;
            if !c.joints.is_empty() {
                let items: Vec<String> = c
                    .joints
                    .iter()
                    .map(|j| format!("{} ({})", j.name, j.kind))
                    .collect();
                f.write_str(&wrapped(&items, 6))?;
            }
        }
        if !self.actuated_joints.is_empty() {
            let chain = self
                .actuated_joints
                .iter()
                .filter(|j| j.chain_index.is_some())
                .count();
            writeln!(
                f,
                "\nActuated joints ({} on the chain to `{}`, {} held):",
                chain,
                self.camera_link,
                self.actuated_joints.len() - chain
            )?;
            let rows: Vec<[String; 7]> = self
                .actuated_joints
                .iter()
                .map(|j| {
                    let vel = if j.unit == "m" { "m/s" } else { "rad/s" };
                    let eff = if j.unit == "m" { "N" } else { "N·m" };
                    [
                        j.chain_index.map_or("held".into(), |k| format!("q{k}")),
                        j.name.clone(),
                        j.kind.clone(),
                        value(j.lower, j.unit),
                        value(j.upper, j.unit),
                        format!("{} {eff}", compact(j.effort)),
                        format!("{} {vel}", compact(j.velocity)),
                    ]
                })
                .collect();
            let head = ["", "joint", "type", "lower", "upper", "effort", "velocity"];
            let mut width = head.map(|h| h.chars().count());
            for r in &rows {
                for (k, c) in r.iter().enumerate() {
                    width[k] = width[k].max(c.chars().count());
                }
            }
            let line = |cells: &[String]| {
                let mut s = String::from("  ");
                for (k, c) in cells.iter().enumerate() {
                    let cell = if (3..7).contains(&k) {
                        rpad(c, width[k])
                    } else {
                        pad(c, width[k])
                    };
                    s += &cell;
                    s += "  ";
                }
                s.trim_end().to_string()
            };
            writeln!(f, "{}", line(&head.map(String::from)))?;
            for r in &rows {
                writeln!(f, "{}", line(r))?;
            }
        }
        if !self.fixed_joints.is_empty() {
            writeln!(
                f,
                "\nFixed joints ({}), each child link folded by the physics into the moving link that carries it:",
                self.fixed_joints.len()
            )?;
            let wn = self
                .fixed_joints
                .iter()
                .map(|j| j.name.chars().count())
                .max()
                .unwrap_or(0);
            let wc = self
                .fixed_joints
                .iter()
                .map(|j| j.child.chars().count())
                .max()
                .unwrap_or(0);
            for j in &self.fixed_joints {
                writeln!(
                    f,
                    "  {}  {} → into {}",
                    pad(&j.name, wn),
                    pad(&j.child, wc),
                    j.folded_into
                )?;
            }
        }
        if !self.actuated_joints.is_empty() {
            let held: Vec<&ActuatedJoint> = self
                .actuated_joints
                .iter()
                .filter(|j| j.chain_index.is_none())
                .collect();
            if held.is_empty() {
                writeln!(
                    f,
                    "\nHeld joints: none (every actuated joint is on the chain)"
                )?;
            } else {
                writeln!(
                    f,
                    "\nHeld joints (off the chain to `{}`: fixed at a position, `[robot] hold` sets it):",
                    self.camera_link
                )?;
                let wn = held
                    .iter()
                    .map(|j| j.name.chars().count())
                    .max()
                    .unwrap_or(0);
                for j in held {
                    let mimic = j
                        .mimics
                        .as_ref()
                        .map_or(String::new(), |m| format!(", mimics {m}"));
                    let folded = j
                        .folded_into
                        .as_ref()
                        .map_or(String::new(), |h| format!(", folded into {h}"));
                    writeln!(
                        f,
                        "  {}  held at {}{folded}{mimic}",
                        pad(&j.name, wn),
                        value(j.held_at, j.unit)
                    )?;
                }
            }
        }
        writeln!(
            f,
            "\nCamera link candidates (leaves of chains with ≥ 6 actuated joints):"
        )?;
        if self.candidates.is_empty() {
            writeln!(f, "  none")?;
        }
        let wl = self
            .candidates
            .iter()
            .map(|c| c.link.chars().count())
            .max()
            .unwrap_or(0);
        for c in &self.candidates {
            let mut notes = Vec::new();
            if c.default {
                notes.push("default".to_string());
            }
            if !c.gripper_joints.is_empty() {
                notes.push(format!(
                    "through gripper joint(s) {}",
                    c.gripper_joints.join(", ")
                ));
            }
            if let Some(u) = &c.unusable {
                notes.push(format!("unusable: {u}"));
            }
            let notes = if notes.is_empty() {
                String::new()
            } else {
                format!("  ({})", notes.join("; "))
            };
            writeln!(f, "  {}  {} joints{notes}", pad(&c.link, wl), c.actuated)?;
        }
        if !self.camera_link.is_empty() {
            writeln!(f, "\nCamera link: {}", self.camera_link)?;
        }
        if let Some(s) = &self.scenario {
            let q: Vec<String> = s.q_start.iter().map(|v| format!("{v:.4}")).collect();
            writeln!(f, "\nWrote {} (urdf = \"{}\"):", s.path, s.urdf)?;
            writeln!(
                f,
                "  base_xyz = [{}, {}, {}]{}",
                s.base_xyz[0],
                s.base_xyz[1],
                s.base_xyz[2],
                if s.base_xyz[2] > 0.0 {
                    " (on a pedestal)"
                } else {
                    ""
                }
            )?;
            writeln!(
                f,
                "  [robot.start] camera at [{}, {}, {}] m, {}° down, heading {}°",
                s.start.camera_position[0],
                s.start.camera_position[1],
                s.start.camera_position[2],
                s.start.look_down_deg,
                s.start.heading_deg
            )?;
            writeln!(f, "  solves to q_start = [{}]", q.join(", "))?;
            writeln!(
                f,
                "  limit distance {:.2} at the start, ≥ {:.2} over the expected {:.2} m of travel \
                 (smallest singular value {:.3}); the arm follows the path for {:.2} m",
                s.start_limit_distance,
                s.travel.min_limit_distance,
                PATH_DURATION_S * SPEED,
                s.travel.min_sigma,
                s.travel.clear_s * SPEED
            )?;
        }
        Ok(())
    }
}

/// Checks, before the search, that the scenario file can be written: not
/// a directory, its folder an existing folder.
fn check_writable(out: &Path) -> Result<(), RunError> {
    let name = out.display().to_string();
    if out.is_dir() {
        return Err(input(&name, "cannot write the scenario: it is a directory"));
    }
    let dir = out
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    if dir.exists() && !dir.is_dir() {
        return Err(input(
            &name,
            format!(
                "cannot write the scenario: {} is not a folder",
                dir.display()
            ),
        ));
    }
    if !dir.is_dir() {
        return Err(input(
            &name,
            format!(
                "cannot write the scenario: folder {} does not exist",
                dir.display()
            ),
        ));
    }
    Ok(())
}

/// `target` relative to the folder `from` (both made absolute first).
fn relative_to(target: &Path, from: &Path) -> std::io::Result<PathBuf> {
    let t = std::fs::canonicalize(target)?;
    let f = std::fs::canonicalize(from)?;
    let (tc, fc): (Vec<Component>, Vec<Component>) =
        (t.components().collect(), f.components().collect());
    let common = tc.iter().zip(&fc).take_while(|(a, b)| a == b).count();
    if common == 0 {
        return Ok(t);
    }
    let mut out = PathBuf::new();
    for _ in common..fc.len() {
        out.push("..");
    }
    for c in &tc[common..] {
        out.push(c.as_os_str());
    }
    Ok(out)
}

/// Follows the camera path a run from `q0` is expected to take: the
/// translation of `run` (speed, offset from the start's optical axis) for
/// up to [`PATH_HORIZON_S`], while the optical axis turns onto it with the
/// time constant [`ALIGNMENT_TAU_S`] about the axis perpendicular to both
/// (pan and tilt only). Joint velocities are resolved as the world resolves
/// them (damped least squares; for N > 6 the joint-limit gradient in the
/// null space), in 0.05 s steps that track the path's pose. Stops at a
/// joint limit, or once past [`PATH_DURATION_S`] when a bound of
/// [`Travel::clear_s`] no longer holds.
pub fn travel_check(chain: &Chain, q0: &[f64], run: &RobotLoopConfig) -> Travel {
    let limits = chain.limits();
    let p0 = chain.forward(q0);
    let d = run.translation_direction(&p0);
    let z0 = p0.rotation * DVec3::Z;
    let n = z0.cross(d).normalize_or_zero();
    let theta0 = z0.angle_between(d);
    let dt = 0.05;
    let required = (PATH_DURATION_S / dt).round() as usize;
    let steps = (PATH_HORIZON_S / dt).round() as usize;
    let mut q = q0.to_vec();
    let mut out = Travel {
        min_limit_distance: crate::robot::ik::limit_distance(q0, &limits),
        min_sigma: f64::INFINITY,
        max_error_m: 0.0,
        end_height_m: p0.translation.z,
        max_velocity_ratio: 0.0,
        clear_s: 0.0,
    };
    let vmax: Vec<f64> = (0..chain.dof())
        .map(|k| chain.actuated_joint(k).velocity)
        .collect();
    let mut clear = true;
    let (mut qdot, mut z, mut tmp) = (
        DVector::zeros(q.len()),
        DVector::zeros(q.len()),
        DVector::zeros(q.len()),
    );
    let nominal = |t: f64| Pose {
        rotation: (DQuat::from_axis_angle(n, theta0 * (1.0 - (-t / ALIGNMENT_TAU_S).exp()))
            * p0.rotation)
            .normalize(),
        translation: p0.translation + d * (run.speed * t),
    };
    for i in 0..steps {
        let target = nominal((i + 1) as f64 * dt);
        let cur = chain.forward(&q);
        let dp = (target.translation - cur.translation) / dt;
        let dw = rotation_log(cur.rotation.inverse() * target.rotation) / dt;
        let x = nalgebra::Vector6::new(dp.x, dp.y, dp.z, dw.x, dw.y, dw.z);
        let jac = chain.jacobian(&q);
        let inv = DampedInverse::new(&jac, 0.05, 0.05);
        inv.apply(&jac, &x, &mut qdot);
        if q.len() > 6 {
            limit_avoidance(&q, &limits, 0.0, 0.5, &mut z);
            inv.add_null_space(&jac, &z, &mut qdot, &mut tmp);
        }
        for (k, v) in q.iter_mut().enumerate() {
            *v += qdot[k] * dt;
        }
        let inside = q
            .iter()
            .zip(&limits)
            .all(|(&v, &(lo, hi))| v >= lo && v <= hi);
        let (ld, sigma) = (
            crate::robot::ik::limit_distance(&q, &limits),
            inv.sigma_min(),
        );
        let error = (chain.forward(&q).translation - target.translation).length();
        if i < required {
            out.min_limit_distance = out.min_limit_distance.min(if inside { ld } else { 0.0 });
            out.min_sigma = out.min_sigma.min(sigma);
            out.max_error_m = out.max_error_m.max(error);
            out.end_height_m = target.translation.z;
            for (k, &v) in vmax.iter().enumerate() {
                if v > 0.0 {
                    out.max_velocity_ratio = out.max_velocity_ratio.max(qdot[k].abs() / v);
                }
            }
        }
        clear = clear
            && inside
            && ld >= MIN_PATH_LIMIT_DISTANCE
            && sigma >= MIN_PATH_SIGMA
            && error <= 5e-3;
        if clear {
            out.clear_s = (i + 1) as f64 * dt;
        }
        if !inside || (!clear && i + 1 >= required) {
            break;
        }
    }
    out
}

/// A start the search found.
#[derive(Debug, Clone)]
pub struct FoundStart {
    /// `[robot] base_xyz`.
    pub base_xyz: [f64; 3],
    /// `[robot.start]`.
    pub start: CameraStart,
    /// The joint positions [`solve_start`] gives for it.
    pub q: Vec<f64>,
    /// Their smallest normalised limit distance.
    pub limit_distance: f64,
    /// The expected path from there.
    pub travel: Travel,
}

impl FoundStart {
    /// Preference among the starts of one tier (each term capped, so that
    /// comfortable starts tie and the first in search order is kept).
    fn score(&self) -> f64 {
        2.0 * self.travel.min_limit_distance.min(0.25)
            + self.limit_distance.min(0.25)
            + 0.25 * (self.travel.min_sigma / 0.1).min(1.0)
            + 0.5 * (self.travel.clear_s - PATH_DURATION_S) / (PATH_HORIZON_S - PATH_DURATION_S)
    }
}

/// Rounds to 0.1 mm (and −0 to 0), the precision written in the scenario.
fn round4(v: f64) -> f64 {
    let r = (v * 1e4).round() / 1e4;
    if r == 0.0 {
        0.0
    } else {
        r
    }
}

/// Searches a start for the starter scenario, deterministically: tiers of
/// (pedestal height, camera height) in order of their distance from the
/// camera [`TARGET_HEIGHT_M`] above a floor-standing base; in the first
/// tier with any usable start, headings 0°, 180°, 90°, 270° and horizontal
/// distances of the camera from the base (along the heading, negative:
/// behind it) are tried, each solved by [`solve_start`] on `model` placed
/// on that pedestal, kept when [`MIN_START_LIMIT_DISTANCE`] from every
/// limit and its [`travel_check`] passes; the best [`FoundStart::score`]
/// wins. A tier where no pose of the grid is reached at all rules out the
/// tiers whose camera is as high or higher above the base. `None` when no
/// tier has a start.
pub fn find_start(model: &RobotModel, run: &RobotLoopConfig) -> Option<FoundStart> {
    let pedestals = [0.0, 0.25, 0.5, 0.75, 1.0];
    let heights = [1.2, 1.1, 1.3, 1.0, 1.4, 0.9, 0.8];
    let mut tiers: Vec<(f64, f64)> = pedestals
        .iter()
        .flat_map(|&p| heights.iter().map(move |&h| (p, h)))
        .collect();
    let cost = |(p, h): (f64, f64)| (h - TARGET_HEIGHT_M).abs() + 0.2 * p;
    tiers.sort_by(|a, b| cost(*a).total_cmp(&cost(*b)).then(a.0.total_cmp(&b.0)));
    let headings = [0.0, 180.0, 90.0, 270.0];
    let distances = [0.3, 0.15, 0.45, 0.0, 0.6, -0.2, -0.4];
    let grid: Vec<(f64, f64)> = headings
        .iter()
        .flat_map(|&h| distances.iter().map(move |&r| (h, r)))
        .collect();
    let default_q = model.default_q_start.as_slice();
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(grid.len());
    // The smallest camera height above the base at which nothing of the
    // grid was reached: higher ones are not tried.
    let mut out_of_reach = f64::INFINITY;
    for (pedestal, height) in tiers {
        if height - pedestal >= out_of_reach - 1e-9 {
            continue;
        }
        let cfg = RobotConfig {
            base_xyz: [0.0, 0.0, pedestal],
            ..RobotConfig::default()
        };
        let mut chain = model.chain.clone();
        chain.base = cfg.base_pose();
        // (reached, kept): whether the pose was reached, and the start when
        // it also passes the limit and travel checks.
        let try_one = |&(heading, r): &(f64, f64)| -> (bool, Option<FoundStart>) {
            let hr = heading.to_radians();
            let start = CameraStart {
                camera_position: [round4(r * hr.cos()), round4(r * hr.sin()), height],
                look_down_deg: LOOK_DOWN_DEG,
                heading_deg: heading,
                roll_deg: 0.0,
            };
            let Ok(s) = solve_start(&chain, default_q, &start.pose()) else {
                return (false, None);
            };
            if s.limit_distance < MIN_START_LIMIT_DISTANCE {
                return (true, None);
            }
            let travel = travel_check(&chain, &s.q, run);
            let kept = travel.ok().then_some(FoundStart {
                base_xyz: cfg.base_xyz,
                start,
                q: s.q,
                limit_distance: s.limit_distance,
                travel,
            });
            (true, kept)
        };
        // The grid in contiguous slices, one per thread; the results in
        // grid order, so the choice does not depend on the threads.
        let per = grid.len().div_ceil(threads);
        let found: Vec<(bool, Option<FoundStart>)> = std::thread::scope(|sc| {
            let handles: Vec<_> = grid
                .chunks(per)
                .map(|part| sc.spawn(|| part.iter().map(try_one).collect::<Vec<_>>()))
                .collect();
            handles
                .into_iter()
                .flat_map(|h| h.join().unwrap_or_default())
                .collect()
        });
        if !found.iter().any(|f| f.0) {
            out_of_reach = out_of_reach.min(height - pedestal);
        }
        let mut best: Option<FoundStart> = None;
        for f in found.into_iter().filter_map(|f| f.1) {
            if best.as_ref().is_none_or(|b| f.score() > b.score() + 1e-9) {
                best = Some(f);
            }
        }
        if best.is_some() {
            return best;
        }
    }
    None
}

/// A TOML number that reads back as the same f64 (always with a point).
fn num(v: f64) -> String {
    let s = format!("{v}");
    if s.contains(['.', 'e', 'E']) {
        s
    } else {
        format!("{s}.0")
    }
}

/// A TOML basic string.
fn toml_str(s: &str) -> String {
    toml::Value::String(s.to_string()).to_string()
}

/// The scenario name for a robot name: letters, digits, `-`, `_` only.
fn scenario_name(robot: &str) -> String {
    let mut s: String = robot
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c.to_ascii_lowercase()
            } else {
                '-'
            }
        })
        .collect();
    if s.is_empty() {
        s = "arm".into();
    }
    format!("robot-{s}-vel22-discrete")
}

/// The text of the starter scenario.
fn scenario_text(model: &RobotModel, urdf: &str, found: &FoundStart) -> String {
    let camera = &model.robot.links[model.camera_link].name;
    let name = scenario_name(&model.robot.name);
    let s = &found.start;
    let n = model.chain.dof();
    let pedestal = found.base_xyz[2];
    let held: Vec<String> = model.held.iter().map(|h| h.name.clone()).collect();
    let mut t = String::new();
    let _ = writeln!(
        t,
        "# Robot (§6.2.2) on `{}`: Eq. 22 on least-squares affine parameters, discrete control.",
        model.robot.name
    );
    let _ = writeln!(
        t,
        "# Written by `dynservo robot` (a starter scenario: check it with `dynservo validate`)."
    );
    let _ = writeln!(t, "[scenario]");
    let _ = writeln!(t, "name = {}", toml_str(&name));
    let place = if pedestal > 0.0 {
        format!(" standing on a {} m pedestal", num(pedestal))
    } else {
        String::new()
    };
    let desc = format!(
        "Robot (§6.2.2) on the {n}-joint arm `{}`{place}: Eq. 22 on plain least-squares affine \
         parameters, discrete control, camera on `{camera}` {} m above the floor looking {} degrees \
         down, translation 27.9 degrees off the optical axis at the start.",
        model.robot.name,
        num(s.camera_position[2]),
        num(s.look_down_deg)
    );
    let _ = writeln!(t, "description = {}", toml_str(&desc));
    let _ = writeln!(t, "world = \"robot\"");
    let _ = writeln!(t, "seed = 1");
    let _ = writeln!(t, "\n[law]\nname = \"vel22\"\nlambda = 1.0");
    let _ = writeln!(
        t,
        "\n[control]\nmode = \"discrete\"\niterations = {ITERATIONS}\nconverged_deg = 0.5\n\
         converged_iterations = 5\nstop_when_converged = true"
    );
    let _ = writeln!(t, "\n[camera]\nwidth = 182\nheight = 128\nfov_deg = 35.0");
    let _ = writeln!(t, "\n[robot]");
    let _ = writeln!(t, "urdf = {}", toml_str(urdf));
    let _ = writeln!(
        t,
        "# The optical frame is the camera link's frame (z forward, x right, y down);\n\
         # `camera_mount` would move it on the link."
    );
    let _ = writeln!(t, "camera_link = {}", toml_str(camera));
    if pedestal > 0.0 {
        let _ = writeln!(
            t,
            "# On a {} m pedestal: standing on the floor the arm cannot reach the start below.",
            num(pedestal)
        );
    }
    let _ = writeln!(
        t,
        "base_xyz = [{}, {}, {}]",
        num(found.base_xyz[0]),
        num(found.base_xyz[1]),
        num(found.base_xyz[2])
    );
    if !held.is_empty() {
        let _ = writeln!(
            t,
            "# Held at 0 (within their limits) off the camera chain: {}.\n# Set with e.g. hold = {{ {} = 0.0 }}.",
            held.join(", "),
            held[0]
        );
    }
    let _ = writeln!(t, "drive = \"motor\"");
    let q: Vec<String> = found.q.iter().map(|v| format!("{v:.4}")).collect();
    let _ = writeln!(t, "\n[robot.start]");
    let _ = writeln!(
        t,
        "# Solved by inverse kinematics at validation:\n\
         # q_start = [{}]\n\
         # ({}),\n\
         # at least {:.2} of each joint's range from its limits; over the expected {:.2} m\n\
         # of travel to convergence they stay {:.2} from them (the arm follows that path\n\
         # for {:.2} m).",
        q.join(", "),
        model.chain.actuated_names().join(", "),
        found.limit_distance,
        PATH_DURATION_S * SPEED,
        found.travel.min_limit_distance,
        found.travel.clear_s * SPEED
    );
    let _ = writeln!(
        t,
        "camera_position = [{}, {}, {}]",
        num(s.camera_position[0]),
        num(s.camera_position[1]),
        num(s.camera_position[2])
    );
    let _ = writeln!(t, "look_down_deg = {}", num(s.look_down_deg));
    let _ = writeln!(t, "heading_deg = {}", num(s.heading_deg));
    let _ = writeln!(t, "roll_deg = {}", num(s.roll_deg));
    let _ = writeln!(
        t,
        "\n[robot_loop]\nspeed = 0.05\noffset_deg = [20.0, 20.0]\nframe_interval = 0.1\ncontrol_period = 0.1"
    );
    let _ = writeln!(t, "\n[estimator]\nmethod = \"affine\"");
    let _ = writeln!(t, "\n[scene.moving_box]\nenabled = false");
    t
}

/// The loop settings of the starter scenario (those of
/// [`scenario_text`]).
fn starter_loop() -> RobotLoopConfig {
    RobotLoopConfig {
        speed: SPEED,
        offset_deg: [20.0, 20.0],
        frame_interval: 0.1,
        control_period: 0.1,
        ..RobotLoopConfig::default()
    }
}

/// Searches the start ([`find_start`]), writes the starter scenario to
/// `out` and checks it as `dynservo validate` would.
fn write_scenario(
    model: &RobotModel,
    urdf: &Path,
    out: &Path,
) -> Result<WrittenScenario, RunError> {
    let name = out.display().to_string();
    let found = find_start(model, &starter_loop()).ok_or_else(|| {
        input(
            &model.file,
            format!(
                "no start found for `{}`: the camera {} m above the floor (or 0.4 m lower or \
                 higher, the base on a pedestal of up to 1 m) looking {}° down, with the arm \
                 {MIN_START_LIMIT_DISTANCE} of each range from its limits and room for the run's \
                 travel; write [robot.start] by hand",
                model.robot.links[model.camera_link].name, TARGET_HEIGHT_M, LOOK_DOWN_DEG
            ),
        )
    })?;
    let folder = out
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let rel = relative_to(urdf, folder).map_err(|e| input(&name, e.to_string()))?;
    let rel = rel
        .to_str()
        .ok_or_else(|| input(&name, "the URDF's path is not UTF-8"))?
        .to_string();
    let text = scenario_text(model, &rel, &found);
    std::fs::write(out, &text)
        .map_err(|e| input(&name, format!("cannot write the scenario: {e}")))?;
    // What `validate` and `run` will do with it.
    let loaded = crate::scenario::load(&name)?;
    let v = crate::scenario::validate(loaded)?;
    let q = v.robot().map(|(_, q)| q.to_vec()).unwrap_or_default();
    Ok(WrittenScenario {
        path: name,
        urdf: rel,
        base_xyz: found.base_xyz,
        start: found.start,
        q_start: q,
        start_limit_distance: found.limit_distance,
        travel: found.travel,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_and_numbers_are_written_so_they_read_back() {
        assert_eq!(scenario_name("UR5 arm"), "robot-ur5-arm-vel22-discrete");
        assert_eq!(num(1.0), "1.0");
        assert_eq!(num(-0.15), "-0.15");
        assert_eq!(round4(-1e-17), 0.0);
        assert_eq!(preference("panda_hand"), 1);
        assert!(preference("camera") > preference("tool0"));
        let rel = relative_to(
            Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/assets/afma6.urdf")),
            Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios")),
        )
        .unwrap();
        assert_eq!(rel, Path::new("../assets/afma6.urdf"));
    }
}
