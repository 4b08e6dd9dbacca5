//! Loading a URDF: reading the file (or an embedded robot, [`super::builtin`]),
//! parsing it with urdf-rs, and checking everything the world relies on — a
//! single tree, the camera link present, at least six actuated joints on the
//! path from the root to the camera link, a chain that can steer the camera.
//! The result, [`RobotModel`], holds the parsed robot, its f64 [`Chain`]
//! (with the base pose and the camera mount), the joints off the chain that
//! are held still, and the visuals. Works for any serial arm: fixed joints
//! anywhere on the chain (a `world` link first, flanges between moving
//! joints, `tool0` and camera links last) are folded into their parents for
//! the physics, moving links without mass get [`default_inertial`] (with a
//! warning), and `mimic` joints off the chain are held like every other
//! joint off it (at 0 or `[robot] hold`), not made to follow their leader.

use super::chain::{pose_from_xyz_rpy, set_urdf_origin, Chain, ChainJoint, JointKind};
use super::config::RobotConfig;
use super::error::RobotError;
use super::visuals::{link_visuals, LinkVisuals};
use crate::camera::Pose;
use glam::DVec3;
use rapier3d_urdf::urdf_rs;
use std::collections::{BTreeMap, HashMap, HashSet};
use std::io::Read;
use std::path::{Path, PathBuf};

/// A joint off the camera chain (a gripper finger), held at a position.
#[derive(Debug, Clone, PartialEq)]
pub struct HeldJoint {
    /// The URDF joint name.
    pub name: String,
    /// Its kind (prismatic or revolute).
    pub kind: JointKind,
    /// The position it is held at (`[robot] hold`, default 0 clamped into
    /// its limits).
    pub value: f64,
}

/// The largest URDF file [`RobotModel::load`] reads, bytes (16 MiB; the
/// AFMA6's is 11 kB).
pub const MAX_URDF_BYTES: u64 = 16 << 20;

/// A parsed and validated robot description.
#[derive(Debug, Clone)]
pub struct RobotModel {
    /// The robot as parsed by urdf-rs.
    pub robot: urdf_rs::Robot,
    /// The file name used in messages (`builtin:afma6` for the embedded one).
    pub file: String,
    /// Directory against which mesh paths are resolved.
    pub urdf_dir: PathBuf,
    /// The chain root → camera in f64.
    pub chain: Chain,
    /// Index of the camera link in `robot.links`.
    pub camera_link: usize,
    /// Index of the root link in `robot.links`.
    pub root_link: usize,
    /// Actuated joints off the chain, held still.
    pub held: Vec<HeldJoint>,
    /// The start pose used when the scenario gives no `q_start`.
    pub default_q_start: Vec<f64>,
    /// Visuals of every link, in the order of `robot.links`.
    pub visuals: Vec<LinkVisuals>,
    /// Problems found while loading that do not stop the run (a visual mesh
    /// that cannot be found, see `link_visuals`), one sentence each.
    pub warnings: Vec<String>,
}

/// Reads a URDF file: a regular file (not a device or a FIFO: `/dev/zero`
/// would be read forever, `/dev/stdin` would block), at most
/// [`MAX_URDF_BYTES`]. `file` names it in the error.
pub fn read_urdf_file(path: &Path, file: &str) -> Result<String, RobotError> {
    let io = |message: String| RobotError::Io {
        file: file.to_string(),
        message,
    };
    let meta = std::fs::metadata(path).map_err(|e| io(e.to_string()))?;
    if !meta.is_file() {
        return Err(io("not a regular file".into()));
    }
    let mut text = String::new();
    std::fs::File::open(path)
        .and_then(|f| f.take(MAX_URDF_BYTES + 1).read_to_string(&mut text))
        .map_err(|e| io(e.to_string()))?;
    if text.len() as u64 > MAX_URDF_BYTES {
        return Err(io(format!(
            "larger than {MAX_URDF_BYTES} bytes, too large for a URDF"
        )));
    }
    Ok(text)
}

/// Extracts `Line: N, Column: M` from an XML parser message, when present.
fn xml_position(message: &str) -> (Option<u32>, Option<u32>) {
    let num_after = |key: &str| -> Option<u32> {
        let i = message.find(key)? + key.len();
        let digits: String = message[i..]
            .trim_start()
            .chars()
            .take_while(|c| c.is_ascii_digit())
            .collect();
        digits.parse().ok()
    };
    (num_after("Line:"), num_after("Column:"))
}

impl RobotModel {
    /// Loads the URDF named by `cfg.urdf` (relative paths from `base_dir`,
    /// the scenario file's directory) with `cfg.camera_link` as the camera.
    /// Base pose, camera mount and held joints come from `cfg` and are
    /// checked here; `q_start` is checked by [`Self::start_pose`].
    pub fn load(cfg: &RobotConfig, base_dir: &Path) -> Result<Self, RobotError> {
        let mut model = Self::load_urdf(cfg, base_dir)?;
        model.place(cfg)?;
        Ok(model)
    }

    /// Applies the `[robot]` placement to a parsed model: base pose, camera
    /// mount, held joint values (checked: each names an actuated joint off
    /// the chain, inside its limits).
    pub fn place(&mut self, cfg: &RobotConfig) -> Result<(), RobotError> {
        self.chain.base = cfg.base_pose();
        self.chain.mount = cfg.camera_mount.pose();
        self.set_holds(&cfg.hold)
    }

    fn load_urdf(cfg: &RobotConfig, base_dir: &Path) -> Result<Self, RobotError> {
        if let Some(b) = super::builtin::find(&cfg.urdf) {
            let mut m = Self::parse(b.urdf, b.name, Path::new(b.name), &cfg.camera_link)?;
            if b.q_start.len() == m.chain.dof() {
                m.default_q_start = b.q_start.to_vec();
            }
            return Ok(m);
        }
        let path = base_dir.join(&cfg.urdf);
        let file = path.display().to_string();
        let text = read_urdf_file(&path, &file)?;
        let dir = path
            .parent()
            .map(Path::to_path_buf)
            .unwrap_or_else(|| base_dir.to_path_buf());
        Self::parse(&text, &file, &dir, &cfg.camera_link)
    }

    /// Parses and validates URDF text. `file` is used in messages and
    /// `urdf_dir` to resolve mesh paths.
    pub fn parse(
        text: &str,
        file: &str,
        urdf_dir: &Path,
        camera: &str,
    ) -> Result<Self, RobotError> {
        let robot = urdf_rs::read_from_string(text).map_err(|e| {
            let message = e.to_string();
            let (line, column) = xml_position(&message);
            RobotError::Xml {
                file: file.to_string(),
                line,
                column,
                message,
            }
        })?;
        let structure = |message: String| RobotError::Structure {
            file: file.to_string(),
            message,
        };

        // Names unique, joints referring to existing links, one parent per link.
        let mut link_index = HashMap::new();
        for (i, l) in robot.links.iter().enumerate() {
            if link_index.insert(l.name.as_str(), i).is_some() {
                return Err(structure(format!("duplicate link name `{}`", l.name)));
            }
        }
        if robot.links.is_empty() {
            return Err(structure("the robot has no link".into()));
        }
        let mut joint_names = HashSet::new();
        let mut parent_joint: HashMap<&str, usize> = HashMap::new();
        for (i, j) in robot.joints.iter().enumerate() {
            if !joint_names.insert(j.name.as_str()) {
                return Err(structure(format!("duplicate joint name `{}`", j.name)));
            }
            for end in [&j.parent.link, &j.child.link] {
                if !link_index.contains_key(end.as_str()) {
                    return Err(structure(format!(
                        "joint `{}` refers to unknown link `{end}`",
                        j.name
                    )));
                }
            }
            if parent_joint.insert(j.child.link.as_str(), i).is_some() {
                return Err(structure(format!(
                    "link `{}` is the child of two joints",
                    j.child.link
                )));
            }
        }
        let roots: Vec<&str> = robot
            .links
            .iter()
            .map(|l| l.name.as_str())
            .filter(|n| !parent_joint.contains_key(n))
            .collect();
        if roots.len() != 1 {
            return Err(structure(format!(
                "the links must form one tree with a single root, found roots: {}",
                if roots.is_empty() {
                    "none (a cycle)".to_string()
                } else {
                    roots.join(", ")
                }
            )));
        }
        let root_link = link_index[roots[0]];

        // Supported joint types everywhere in the tree.
        for j in &robot.joints {
            match j.joint_type {
                urdf_rs::JointType::Fixed
                | urdf_rs::JointType::Revolute
                | urdf_rs::JointType::Continuous
                | urdf_rs::JointType::Prismatic => {}
                ref t => {
                    return Err(structure(format!(
                        "joint `{}` has type {t:?}; only revolute, continuous, prismatic and fixed are supported",
                        j.name
                    )))
                }
            }
        }

        check_numbers(&robot).map_err(structure)?;

        // The camera link and the path root → camera.
        let Some(&camera_link) = link_index.get(camera) else {
            return Err(RobotError::NoCameraLink {
                file: file.to_string(),
                camera_link: camera.to_string(),
                available: robot.links.iter().map(|l| l.name.clone()).collect(),
            });
        };
        let mut path = Vec::new();
        let mut link = camera;
        while let Some(&ji) = parent_joint.get(link) {
            if path.len() > robot.joints.len() {
                return Err(structure("the joints form a cycle".into()));
            }
            path.push(ji);
            link = robot.joints[ji].parent.link.as_str();
        }
        path.reverse();
        let on_path: HashSet<usize> = path.iter().copied().collect();

        let mut joints = Vec::with_capacity(path.len());
        let mut act = Vec::with_capacity(6);
        for &ji in &path {
            let j = &robot.joints[ji];
            let kind = match j.joint_type {
                urdf_rs::JointType::Prismatic => JointKind::Prismatic,
                urdf_rs::JointType::Fixed => JointKind::Fixed,
                _ => JointKind::Revolute,
            };
            let axis = DVec3::from_array(j.axis.xyz.0);
            if kind != JointKind::Fixed && !(axis.is_finite() && axis.length() > 1e-9) {
                return Err(structure(format!(
                    "joint `{}` has a zero or invalid axis",
                    j.name
                )));
            }
            let (lower, upper) = joint_range(j);
            if kind != JointKind::Fixed && (lower.is_nan() || upper.is_nan() || lower > upper) {
                return Err(structure(format!(
                    "joint `{}` has limits lower = {lower} > upper = {upper} (or not numbers)",
                    j.name
                )));
            }
            if kind != JointKind::Fixed {
                act.push(joints.len());
            }
            joints.push(ChainJoint {
                name: j.name.clone(),
                kind,
                origin: pose_from_xyz_rpy(j.origin.xyz.0, j.origin.rpy.0),
                axis: if kind == JointKind::Fixed {
                    DVec3::X
                } else {
                    axis.normalize()
                },
                lower,
                upper,
                effort: j.limit.effort.max(0.0),
                velocity: j.limit.velocity.max(0.0),
            });
        }
        let chain = Chain {
            joints,
            actuated: act,
            base: Pose::IDENTITY,
            mount: Pose::IDENTITY,
        };
        if chain.dof() < 6 {
            return Err(RobotError::TooFewJoints {
                file: file.to_string(),
                camera_link: camera.to_string(),
                chain: chain.describe(),
                found: chain.dof(),
            });
        }
        let sigma = structural_sigma(&chain);
        if sigma < 1e-6 {
            return Err(RobotError::CannotSteer {
                file: file.to_string(),
                chain: chain.describe(),
                sigma_min: sigma,
            });
        }

        // Actuated joints off the chain: held (at 0 inside their limits
        // until `place` sets the configured values).
        let mut held = Vec::new();
        for (ji, j) in robot.joints.iter().enumerate() {
            if on_path.contains(&ji) || j.joint_type == urdf_rs::JointType::Fixed {
                continue;
            }
            let kind = if j.joint_type == urdf_rs::JointType::Prismatic {
                JointKind::Prismatic
            } else {
                JointKind::Revolute
            };
            let (lo, hi) = joint_range(j);
            held.push(HeldJoint {
                name: j.name.clone(),
                kind,
                value: if lo <= hi { 0.0f64.clamp(lo, hi) } else { 0.0 },
            });
        }
        let default_q_start = chain
            .limits()
            .iter()
            .map(|&(lo, hi)| {
                if lo.is_finite() && hi.is_finite() {
                    0.5 * (lo + hi)
                } else {
                    0.0f64.clamp(lo, hi)
                }
            })
            .collect();
        let mut warnings = Vec::new();
        massless_warnings(&robot, &path, &mut warnings);
        let visuals = link_visuals(&robot, urdf_dir, &mut warnings);
        Ok(Self {
            robot,
            file: file.to_string(),
            urdf_dir: urdf_dir.to_path_buf(),
            chain,
            camera_link,
            root_link,
            held,
            default_q_start,
            visuals,
            warnings,
        })
    }

    /// The parsed robot with every held joint turned into a fixed joint at
    /// its held position (its origin composed with the joint's motion), for
    /// the physics: a held joint has no degree of freedom to drive.
    fn robot_with_held_joints_fixed(&self) -> urdf_rs::Robot {
        let mut robot = self.robot.clone();
        for h in &self.held {
            let Some(j) = robot.joints.iter_mut().find(|j| j.name == h.name) else {
                continue;
            };
            let origin = pose_from_xyz_rpy(j.origin.xyz.0, j.origin.rpy.0);
            let axis = DVec3::from_array(j.axis.xyz.0).normalize_or_zero();
            let moved = ChainJoint {
                name: h.name.clone(),
                kind: h.kind,
                origin,
                axis,
                lower: f64::NEG_INFINITY,
                upper: f64::INFINITY,
                effort: 0.0,
                velocity: 0.0,
            }
            .transform(h.value);
            set_urdf_origin(&mut j.origin, &moved);
            j.joint_type = urdf_rs::JointType::Fixed;
        }
        robot
    }

    /// The robot as the physics gets it: every held joint fixed at its
    /// value ([`Self::robot_with_held_joints_fixed`]), then every fixed
    /// joint folded in, its child link merged into the parent (mass, centre
    /// of mass and inertia combined, collision shapes moved along), so that
    /// the multibody has one link per degree of freedom (plus the root).
    /// Also returns, for every link of `self.robot.links`, the index (in
    /// `self.robot.links`) of the link that carries it in the physics and
    /// the fixed `host_from_link` offset.
    pub fn physics_robot(&self) -> (urdf_rs::Robot, Vec<(usize, Pose)>) {
        let robot = self.robot_with_held_joints_fixed();
        let n = robot.links.len();
        let index: HashMap<&str, usize> = robot
            .links
            .iter()
            .enumerate()
            .map(|(i, l)| (l.name.as_str(), i))
            .collect();
        let parent_joint: HashMap<usize, usize> = robot
            .joints
            .iter()
            .enumerate()
            .filter_map(|(ji, j)| index.get(j.child.link.as_str()).map(|&c| (c, ji)))
            .collect();
        // Host of each link, by walking up fixed joints (memoised).
        let mut host: Vec<Option<(usize, Pose)>> = vec![None; n];
        fn resolve(
            i: usize,
            robot: &urdf_rs::Robot,
            index: &HashMap<&str, usize>,
            parent_joint: &HashMap<usize, usize>,
            host: &mut Vec<Option<(usize, Pose)>>,
            depth: usize,
        ) -> (usize, Pose) {
            if let Some(h) = host[i] {
                return h;
            }
            let h = match parent_joint.get(&i) {
                Some(&ji)
                    if robot.joints[ji].joint_type == urdf_rs::JointType::Fixed
                        && depth < robot.links.len() =>
                {
                    let j = &robot.joints[ji];
                    let parent = index[j.parent.link.as_str()];
                    let (ph, off) = resolve(parent, robot, index, parent_joint, host, depth + 1);
                    let origin = pose_from_xyz_rpy(j.origin.xyz.0, j.origin.rpy.0);
                    (ph, super::chain::pose_mul(&off, &origin))
                }
                _ => (i, Pose::IDENTITY),
            };
            host[i] = Some(h);
            h
        }
        for i in 0..n {
            resolve(i, &robot, &index, &parent_joint, &mut host, 0);
        }
        let host: Vec<(usize, Pose)> = host
            .into_iter()
            .enumerate()
            .map(|(i, h)| h.unwrap_or((i, Pose::IDENTITY)))
            .collect();

        // Merge each folded link's inertial and collisions into its host.
        let mut out = robot.clone();
        for (i, &(h, off)) in host.iter().enumerate() {
            if h == i {
                continue;
            }
            let child = &robot.links[i];
            for c in &child.collision {
                let p = super::chain::pose_mul(
                    &off,
                    &pose_from_xyz_rpy(c.origin.xyz.0, c.origin.rpy.0),
                );
                let mut c = c.clone();
                set_urdf_origin(&mut c.origin, &p);
                out.links[h].collision.push(c);
            }
            let merged = merge_inertial(&out.links[h].inertial, &child.inertial, &off);
            out.links[h].inertial = merged;
        }
        // A moving joint whose parent link was folded hangs from that
        // link's host instead, at the fold's offset composed with its own
        // origin (a `world` link and fixed `world_joint` before the first
        // moving joint, a flange between two moving joints).
        for j in out.joints.iter_mut() {
            if j.joint_type == urdf_rs::JointType::Fixed {
                continue;
            }
            let Some(&p) = index.get(j.parent.link.as_str()) else {
                continue;
            };
            let (h, off) = host[p];
            if h != p {
                let origin = pose_from_xyz_rpy(j.origin.xyz.0, j.origin.rpy.0);
                let moved = super::chain::pose_mul(&off, &origin);
                set_urdf_origin(&mut j.origin, &moved);
                j.parent.link = robot.links[h].name.clone();
            }
        }
        // A link that carries a degree of freedom but no mass (no
        // `<inertial>`, or mass 0, even with its folded children) gets the
        // documented default, so that the multibody's mass matrix stays
        // invertible.
        for (i, l) in out.links.iter_mut().enumerate() {
            if host[i].0 == i
                && i != self.root_link
                && (l.inertial.mass.value <= 0.0 || l.inertial.mass.value.is_nan())
            {
                l.inertial = default_inertial();
            }
        }
        let keep: Vec<bool> = (0..n).map(|i| host[i].0 == i).collect();
        out.links = out
            .links
            .into_iter()
            .enumerate()
            .filter(|(i, _)| keep[*i])
            .map(|(_, l)| l)
            .collect();
        out.joints
            .retain(|j| j.joint_type != urdf_rs::JointType::Fixed);
        (out, host)
    }

    /// Sets the positions of the held joints from `[robot] hold`.
    pub fn set_holds(&mut self, hold: &BTreeMap<String, f64>) -> Result<(), RobotError> {
        for (name, &value) in hold {
            let err = |message: String| RobotError::Hold {
                joint: name.clone(),
                message,
            };
            if self.chain.joints.iter().any(|j| &j.name == name) {
                return Err(err(format!(
                    "joint `{name}` is on the camera chain; its start is set by q_start ({})",
                    self.chain.describe()
                )));
            }
            let Some(j) = self.robot.joints.iter().find(|j| &j.name == name) else {
                return Err(err(format!(
                    "no joint named `{name}` in {}; joints off the camera chain: {}",
                    self.file,
                    self.held
                        .iter()
                        .map(|h| h.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                )));
            };
            let Some(h) = self.held.iter_mut().find(|h| &h.name == name) else {
                return Err(err(format!("joint `{name}` is fixed: it cannot be held")));
            };
            let (lo, hi) = joint_range(j);
            if !(value >= lo && value <= hi) {
                return Err(err(format!(
                    "{value} is outside the limits [{lo}, {hi}] of joint `{name}`"
                )));
            }
            h.value = value;
        }
        Ok(())
    }

    /// The start pose: `q_start` when given (checked for length, limits and
    /// singularity), else the default one.
    pub fn start_pose(&self, q_start: Option<&[f64]>) -> Result<Vec<f64>, RobotError> {
        let q = q_start.map_or_else(|| self.default_q_start.clone(), <[f64]>::to_vec);
        self.check_within_limits(&q)?;
        let sigma = super::dls::DampedInverse::new(&self.chain.jacobian(&q), 0.0, 0.0).sigma_min();
        if sigma < 1e-4 {
            return Err(RobotError::SingularStart { sigma_min: sigma });
        }
        Ok(q)
    }

    /// The start pose of `cfg`: solved from `[robot.start]` by inverse
    /// kinematics ([`super::ik::solve_start`], on this model's chain as
    /// placed), else `q_start`, else the default; checked as
    /// [`Self::start_pose`] checks it.
    pub fn start_for(&self, cfg: &RobotConfig) -> Result<Vec<f64>, RobotError> {
        let Some(start) = &cfg.start else {
            return self.start_pose(cfg.q_start.as_deref());
        };
        match super::ik::solve_start(&self.chain, &self.default_q_start, &start.pose()) {
            Ok(s) => self.start_pose(Some(&s.q)),
            Err(closest) => {
                let reached = self.chain.forward(&closest.q);
                Err(RobotError::Unreachable {
                    asked: Box::new(*start),
                    closest: Box::new(super::ik::CameraStart::from_pose(&reached)),
                    position_error_mm: closest.position_error_m * 1e3,
                    angle_error_deg: closest.angle_error_rad.to_degrees(),
                    sigma_min: closest.sigma_min,
                })
            }
        }
    }

    /// Checks that `q` has one entry per chain joint and is inside the joint
    /// limits, naming the first joint that is not.
    pub fn check_within_limits(&self, q: &[f64]) -> Result<(), RobotError> {
        if q.len() != self.chain.dof() {
            return Err(RobotError::StartLength {
                found: q.len(),
                joints: self.chain.actuated_names(),
            });
        }
        for (k, (lo, hi)) in self.chain.limits().iter().enumerate() {
            if !(q[k] >= *lo && q[k] <= *hi) {
                return Err(RobotError::StartOutsideLimits {
                    index: k,
                    joint: self.chain.actuated_joint(k).name.clone(),
                    value: q[k],
                    lower: *lo,
                    upper: *hi,
                });
            }
        }
        Ok(())
    }
}

/// Checks every number the physics and the chain read: joint origins, axes
/// and limits, link inertials (mass ≥ 0, finite inertia), visual and
/// collision origins, geometry sizes and mesh scales. A message names the
/// joint or link and the element.
fn check_numbers(robot: &urdf_rs::Robot) -> Result<(), String> {
    let finite3 = |v: &[f64; 3]| v.iter().all(|x| x.is_finite());
    let origin_ok = |o: &urdf_rs::Pose| finite3(&o.xyz.0) && finite3(&o.rpy.0);
    for j in &robot.joints {
        if !origin_ok(&j.origin) {
            return Err(format!(
                "joint `{}` has an <origin> that is not finite numbers",
                j.name
            ));
        }
        if j.joint_type == urdf_rs::JointType::Fixed {
            continue;
        }
        let a = DVec3::from_array(j.axis.xyz.0);
        if !(a.is_finite() && a.length() > 1e-9) {
            return Err(format!("joint `{}` has a zero or invalid <axis>", j.name));
        }
        let (lo, hi) = joint_range(j);
        if lo.is_nan() || hi.is_nan() || lo > hi {
            return Err(format!(
                "joint `{}` has limits lower = {lo} > upper = {hi} (or not numbers)",
                j.name
            ));
        }
        if !(j.limit.effort.is_finite() && j.limit.velocity.is_finite()) {
            return Err(format!(
                "joint `{}` has a <limit> effort or velocity that is not a finite number",
                j.name
            ));
        }
    }
    for l in &robot.links {
        let m = l.inertial.mass.value;
        if !(m.is_finite() && m >= 0.0) {
            return Err(format!(
                "link `{}` has mass {m}: it must be a finite number >= 0",
                l.name
            ));
        }
        let i = &l.inertial.inertia;
        if ![i.ixx, i.ixy, i.ixz, i.iyy, i.iyz, i.izz]
            .iter()
            .all(|x| x.is_finite())
            || !origin_ok(&l.inertial.origin)
        {
            return Err(format!(
                "link `{}` has an <inertial> with numbers that are not finite",
                l.name
            ));
        }
        let geoms = l
            .visual
            .iter()
            .map(|v| ("visual", &v.origin, &v.geometry))
            .chain(
                l.collision
                    .iter()
                    .map(|c| ("collision", &c.origin, &c.geometry)),
            );
        for (what, origin, g) in geoms {
            if !origin_ok(origin) {
                return Err(format!(
                    "link `{}` has a <{what}> <origin> that is not finite numbers",
                    l.name
                ));
            }
            let sizes_ok = match g {
                urdf_rs::Geometry::Box { size } => {
                    size.0.iter().all(|x| x.is_finite() && *x >= 0.0)
                }
                urdf_rs::Geometry::Cylinder { radius, length }
                | urdf_rs::Geometry::Capsule { radius, length } => [*radius, *length]
                    .iter()
                    .all(|x| x.is_finite() && *x >= 0.0),
                urdf_rs::Geometry::Sphere { radius } => radius.is_finite() && *radius >= 0.0,
                urdf_rs::Geometry::Mesh { scale, .. } => {
                    scale.as_ref().is_none_or(|s| finite3(&s.0))
                }
            };
            if !sizes_ok {
                return Err(format!(
                    "link `{}` has a <{what}> geometry whose size or scale is negative or not finite",
                    l.name
                ));
            }
        }
    }
    Ok(())
}

/// One warning per link that a moving joint of the camera chain (`path`,
/// joint indices) carries but that has no mass,
/// counting the links folded into it through fixed joints: the physics gives
/// it [`default_inertial`].
fn massless_warnings(robot: &urdf_rs::Robot, path: &[usize], warnings: &mut Vec<String>) {
    let mut children: HashMap<&str, Vec<&urdf_rs::Joint>> = HashMap::new();
    for j in &robot.joints {
        children.entry(j.parent.link.as_str()).or_default().push(j);
    }
    let mass_of = |name: &str| {
        robot
            .links
            .iter()
            .find(|l| l.name == name)
            .map_or(0.0, |l| l.inertial.mass.value)
    };
    for j in path.iter().map(|&ji| &robot.joints[ji]) {
        if j.joint_type == urdf_rs::JointType::Fixed {
            continue;
        }
        // The child and everything fixed below it.
        let mut total = 0.0;
        let mut stack = vec![j.child.link.as_str()];
        let mut seen = 0;
        while let Some(l) = stack.pop() {
            seen += 1;
            if seen > robot.links.len() {
                break;
            }
            total += mass_of(l);
            for c in children.get(l).into_iter().flatten() {
                if c.joint_type == urdf_rs::JointType::Fixed {
                    stack.push(c.child.link.as_str());
                }
            }
        }
        if total <= 0.0 || total.is_nan() {
            warnings.push(format!(
                "link `{}` (moved by joint `{}`) has no mass: the physics gives it {DEFAULT_LINK_MASS} kg and {DEFAULT_LINK_INERTIA} kg·m² about each axis",
                j.child.link, j.name
            ));
        }
    }
}

/// Mass given to a moving link that has none, kg (see [`default_inertial`]).
pub const DEFAULT_LINK_MASS: f64 = 0.05;

/// Principal moment of inertia given to a moving link that has no mass,
/// kg·m² (a 0.05 kg solid sphere of about 10 cm diameter).
pub const DEFAULT_LINK_INERTIA: f64 = 5e-5;

/// The inertial of a moving link without mass: [`DEFAULT_LINK_MASS`] at the
/// link origin with [`DEFAULT_LINK_INERTIA`] about each axis. The motors
/// are acceleration-based, so this small mass changes the tracking little;
/// it keeps rapier's multibody mass matrix invertible (a zero-mass link
/// makes it singular).
pub fn default_inertial() -> urdf_rs::Inertial {
    let i = DEFAULT_LINK_INERTIA;
    urdf_rs::Inertial {
        origin: urdf_rs::Pose::default(),
        mass: urdf_rs::Mass {
            value: DEFAULT_LINK_MASS,
        },
        inertia: urdf_rs::Inertia {
            ixx: i,
            ixy: 0.0,
            ixz: 0.0,
            iyy: i,
            iyz: 0.0,
            izz: i,
        },
    }
}

/// The position range of a URDF joint: infinite for a continuous one.
fn joint_range(j: &urdf_rs::Joint) -> (f64, f64) {
    if j.joint_type == urdf_rs::JointType::Continuous {
        (f64::NEG_INFINITY, f64::INFINITY)
    } else {
        (j.limit.lower, j.limit.upper)
    }
}

/// `host ⊕ child`: the inertial of a link carrying a folded child at
/// `host_from_child = off` (masses added, centre of mass the weighted mean,
/// inertias moved to it by the parallel-axis theorem), in the host's frame.
fn merge_inertial(
    host: &urdf_rs::Inertial,
    child: &urdf_rs::Inertial,
    off: &Pose,
) -> urdf_rs::Inertial {
    use glam::DMat3;
    let (mh, mc) = (host.mass.value.max(0.0), child.mass.value.max(0.0));
    if mc <= 0.0 {
        return host.clone();
    }
    let tensor = |i: &urdf_rs::Inertia| {
        DMat3::from_cols_array(&[
            i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz,
        ])
    };
    let frame = |inertial: &urdf_rs::Inertial, to_host: &Pose| -> (DVec3, DMat3) {
        let o = pose_from_xyz_rpy(inertial.origin.xyz.0, inertial.origin.rpy.0);
        let p = super::chain::pose_mul(to_host, &o);
        let r = DMat3::from_quat(p.rotation);
        (p.translation, r * tensor(&inertial.inertia) * r.transpose())
    };
    let (ph, ih) = frame(host, &Pose::IDENTITY);
    let (pc, ic) = frame(child, off);
    let m = mh + mc;
    let com = (ph * mh + pc * mc) / m;
    let shift = |d: DVec3, mass: f64| {
        (DMat3::from_diagonal(DVec3::splat(d.length_squared()))
            - DMat3::from_cols(d * d.x, d * d.y, d * d.z))
            * mass
    };
    let i = ih + shift(ph - com, mh) + ic + shift(pc - com, mc);
    let mut out = host.clone();
    out.mass.value = m;
    out.origin.xyz.0 = com.to_array();
    out.origin.rpy.0 = [0.0; 3];
    out.inertia = urdf_rs::Inertia {
        ixx: i.x_axis.x,
        ixy: i.y_axis.x,
        ixz: i.z_axis.x,
        iyy: i.y_axis.y,
        iyz: i.z_axis.y,
        izz: i.z_axis.z,
    };
    out
}

/// The largest smallest singular value of the chain's Jacobian over a few
/// seeded poses inside the joint ranges: zero (to rounding) when the chain
/// cannot produce every camera twist anywhere (fewer than six independent
/// axes, or axes that cannot pan and tilt the camera).
fn structural_sigma(chain: &Chain) -> f64 {
    let mut state = 0x2545_F491_4F6C_DD1Du64;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let limits = chain.limits();
    let mut best = 0.0f64;
    for _ in 0..8 {
        let q: Vec<f64> = limits
            .iter()
            .map(|&(lo, hi)| {
                let (lo, hi) = (lo.max(-std::f64::consts::PI), hi.min(std::f64::consts::PI));
                lo + (hi - lo) * next()
            })
            .collect();
        let s = super::dls::DampedInverse::new(&chain.jacobian(&q), 0.0, 0.0).sigma_min();
        best = best.max(s);
    }
    best
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A small six-DOF URDF; `extra` is inserted before `</robot>`, `camera`
    /// names the link the camera hangs from.
    pub(crate) fn urdf6(extra: &str, joint6_type: &str) -> String {
        let mut s =
            String::from("<?xml version=\"1.0\"?>\n<robot name=\"t\">\n  <link name=\"l0\"/>\n");
        let types = [
            "prismatic",
            "prismatic",
            "revolute",
            "revolute",
            "revolute",
            joint6_type,
        ];
        for (i, t) in types.iter().enumerate() {
            s += &format!(
                "  <link name=\"l{}\"><inertial><mass value=\"1\"/><inertia ixx=\"0.01\" ixy=\"0\" ixz=\"0\" iyy=\"0.01\" iyz=\"0\" izz=\"0.01\"/></inertial></link>\n  <joint name=\"j{}\" type=\"{t}\"><parent link=\"l{i}\"/><child link=\"l{}\"/><origin xyz=\"0 0 0.1\" rpy=\"0 0 0\"/><axis xyz=\"{}\"/><limit lower=\"-1\" upper=\"1\" effort=\"10\" velocity=\"1\"/></joint>\n",
                i + 1,
                i,
                i + 1,
                ["1 0 0", "0 1 0", "0 0 1", "1 0 0", "0 1 0", "0 0 1"][i]
            );
        }
        s += "  <link name=\"camera\"/>\n  <joint name=\"cam\" type=\"fixed\"><parent link=\"l6\"/><child link=\"camera\"/><origin xyz=\"0.1 0 0\" rpy=\"0 0 0\"/></joint>\n";
        s += extra;
        s += "</robot>\n";
        s
    }

    fn parse(text: &str, cam: &str) -> Result<RobotModel, RobotError> {
        RobotModel::parse(text, "test.urdf", Path::new("."), cam)
    }

    #[test]
    fn builtin_afma6_loads_with_six_joints_and_camera() {
        let m = RobotModel::load(&RobotConfig::default(), Path::new(".")).unwrap();
        assert_eq!(
            m.chain.actuated_names(),
            vec![
                "joint1_x",
                "joint2_y",
                "joint3_z",
                "joint4_pan",
                "joint5_tilt",
                "joint6_roll"
            ]
        );
        assert_eq!(m.robot.links[m.camera_link].name, "camera");
        let lim = m.chain.limits();
        assert_eq!(lim[0], (-0.7501, 0.6001));
        assert_eq!(lim[4], (-0.3001, 2.4801));
        assert_eq!(lim[5], (-1.5901, 1.5901));
        // The wrist offset between the last two axes.
        let j6 = m.chain.actuated_joint(5);
        assert!((j6.origin.translation.length() - 0.06924).abs() < 1e-12);
        assert!(m
            .visuals
            .iter()
            .all(|l| l.name == "camera" || !l.visuals.is_empty()));
    }

    #[test]
    fn afma6_forward_kinematics_matches_yourdfpy() {
        // Reference from `yourdfpy` 0.0.60 (get_transform('camera','base_link'))
        // on assets/afma6.urdf at q = (0.1, -0.2, 0.3, 0.7, 1.1, -0.4).
        let m = RobotModel::load(&RobotConfig::default(), Path::new(".")).unwrap();
        let p = m.chain.forward(&[0.1, -0.2, 0.3, 0.7, 1.1, -0.4]);
        let r = glam::DMat3::from_quat(p.rotation);
        let expect_r = [
            [0.858804, -0.376955, 0.346929],
            [-0.480889, -0.826654, 0.292215],
            [0.176639, -0.41779, -0.891207],
        ];
        let expect_t = [0.11872, -0.184232, 1.249264];
        for (i, row) in expect_r.iter().enumerate() {
            assert!((p.translation[i] - expect_t[i]).abs() < 2e-6);
            for (j, e) in row.iter().enumerate() {
                assert!((r.col(j)[i] - e).abs() < 2e-6, "R[{i}][{j}]");
            }
        }
    }

    #[test]
    fn generic_six_dof_urdf_loads() {
        let m = parse(&urdf6("", "revolute"), "camera").unwrap();
        assert_eq!(m.chain.joints.len(), 7);
        let c = parse(&urdf6("", "continuous"), "camera").unwrap();
        assert_eq!(c.chain.limits()[5], (f64::NEG_INFINITY, f64::INFINITY));
    }

    #[test]
    fn bad_urdfs_are_typed_errors() {
        // Invalid XML, with the position.
        let e = parse(
            "<robot name=\"x\">\n  <link name=\"a\">\n</robot>",
            "camera",
        )
        .unwrap_err();
        assert!(matches!(e, RobotError::Xml { .. }), "{e}");
        let e = parse(
            "<robot name=\"x\">\n  <link name=\"a\"/ x>\n</robot>",
            "camera",
        )
        .unwrap_err();
        match &e {
            RobotError::Xml { line, column, .. } => {
                assert_eq!((*line, *column), (Some(2), Some(18)), "{e}")
            }
            _ => panic!("{e}"),
        }
        assert!(e.to_string().starts_with("test.urdf:"), "{e}");
        // Not a URDF document (urdf-rs reads it as an empty robot).
        let e = parse("<foo/>", "camera").unwrap_err();
        assert!(
            matches!(e, RobotError::Xml { .. } | RobotError::Structure { .. }),
            "{e}"
        );
        // No such camera link.
        let e = parse(&urdf6("", "revolute"), "eye").unwrap_err();
        assert!(
            matches!(&e, RobotError::NoCameraLink { camera_link, .. } if camera_link == "eye"),
            "{e}"
        );
        // Five actuated joints: the message names the chain.
        let e = parse(&urdf6("", "fixed"), "camera").unwrap_err();
        assert!(
            matches!(&e, RobotError::TooFewJoints { found: 5, .. }),
            "{e}"
        );
        let msg = e.to_string();
        assert!(
            msg.contains("j0 (prismatic) → j1 (prismatic) → j2 (revolute)")
                && msg.contains("j5 (fixed)"),
            "{msg}"
        );
        // A seventh joint off the chain is held: the camera chain keeps six.
        let extra = "<link name=\"x\"/><joint name=\"j7\" type=\"revolute\"><parent link=\"l6\"/><child link=\"x\"/><axis xyz=\"1 0 0\"/><limit lower=\"-1\" upper=\"1\" effort=\"1\" velocity=\"1\"/></joint>\n";
        let m = parse(&urdf6(extra, "revolute"), "camera").unwrap();
        assert_eq!(m.chain.dof(), 6);
        assert_eq!(m.held.len(), 1);
        assert_eq!((m.held[0].name.as_str(), m.held[0].value), ("j7", 0.0));
        // The same joint as a seventh chain joint, camera below it.
        let t = urdf6(extra, "revolute").replace(
            "<parent link=\"l6\"/><child link=\"camera\"/>",
            "<parent link=\"x\"/><child link=\"camera\"/>",
        );
        let m = parse(&t, "camera").unwrap();
        assert_eq!(m.chain.dof(), 7);
        assert!(m.held.is_empty());
        // Camera on a branch moved by three joints: too few, the rest held.
        let t = urdf6("", "revolute").replace(
            "<parent link=\"l6\"/><child link=\"camera\"/>",
            "<parent link=\"l3\"/><child link=\"camera\"/>",
        );
        let e = parse(&t, "camera").unwrap_err();
        assert!(
            matches!(&e, RobotError::TooFewJoints { found: 3, .. }),
            "{e}"
        );
        // Six joints that cannot pan or tilt: all prismatic (three pairs
        // of parallel axes).
        let t = urdf6("", "prismatic").replace("type=\"revolute\"", "type=\"prismatic\"");
        let e = parse(&t, "camera").unwrap_err();
        assert!(matches!(&e, RobotError::CannotSteer { .. }), "{e}");
        // Unknown link, duplicate names, unsupported joint type.
        let t = urdf6("", "revolute").replace(
            "<parent link=\"l6\"/><child link=\"camera\"/>",
            "<parent link=\"nope\"/><child link=\"camera\"/>",
        );
        assert!(matches!(
            parse(&t, "camera").unwrap_err(),
            RobotError::Structure { .. }
        ));
        let t = urdf6("<link name=\"l2\"/>", "revolute");
        assert!(matches!(
            parse(&t, "camera").unwrap_err(),
            RobotError::Structure { .. }
        ));
        let e = parse(&urdf6("", "floating"), "camera").unwrap_err();
        assert!(matches!(e, RobotError::Structure { .. }), "{e}");
        // Missing file.
        let cfg = RobotConfig {
            urdf: "does/not/exist.urdf".into(),
            ..Default::default()
        };
        let e = RobotModel::load(&cfg, Path::new("/tmp")).unwrap_err();
        assert!(
            matches!(&e, RobotError::Io { file, .. } if file.ends_with("exist.urdf")),
            "{e}"
        );
        // A device is not read (`/dev/zero` never ends), nor is a directory.
        for (dev, base) in [("/dev/zero", "/"), ("src", env!("CARGO_MANIFEST_DIR"))] {
            let cfg = RobotConfig {
                urdf: dev.into(),
                ..Default::default()
            };
            let e = RobotModel::load(&cfg, Path::new(base)).unwrap_err();
            assert!(
                matches!(&e, RobotError::Io { message, .. } if message.contains("regular file")),
                "{e}"
            );
        }
    }

    #[test]
    fn start_pose_outside_limits_names_the_joint() {
        let m = RobotModel::load(&RobotConfig::default(), Path::new(".")).unwrap();
        m.start_pose(None).unwrap();
        let e = m.start_pose(Some(&[0.0; 5])).unwrap_err();
        assert!(
            matches!(&e, RobotError::StartLength { found: 5, .. }),
            "{e}"
        );
        assert_eq!(e.as_field_error().unwrap().field, "q_start");
        assert!(e.to_string().contains("joint1_x, joint2_y"), "{e}");
        let e = m
            .check_within_limits(&[0.0, 0.0, 0.0, 0.0, 2.5, 0.0])
            .unwrap_err();
        match &e {
            RobotError::StartOutsideLimits {
                index: 4,
                joint,
                upper,
                ..
            } => {
                assert_eq!(joint, "joint5_tilt");
                assert_eq!(*upper, 2.4801);
            }
            _ => panic!("{e}"),
        }
        assert_eq!(e.as_field_error().unwrap().field, "q_start[4]");
        assert!(m
            .check_within_limits(&[f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0])
            .is_err());
    }
}
