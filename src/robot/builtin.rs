//! The robots compiled into the binary, so that built-in scenarios run from
//! any directory: each has its URDF text, the mesh files it refers to (by
//! the path written in the URDF, relative to it) and a default start pose.
//!
//! A built-in's meshes are resolved inside this table: the URDF directory of
//! a built-in model is `builtin:NAME`, and [`file`] finds
//! `builtin:NAME/<relative path>`.

/// One embedded robot.
#[derive(Debug)]
pub struct BuiltinRobot {
    /// The value of `[robot] urdf` that selects it, `builtin:NAME`.
    pub name: &'static str,
    /// The URDF text.
    pub urdf: &'static str,
    /// Mesh files by their path relative to the URDF.
    pub files: &'static [(&'static str, &'static [u8])],
    /// The start pose used when `q_start` is not given.
    pub q_start: &'static [f64],
    /// Where the files came from, for `dynservo validate` and the docs.
    pub source: &'static str,
}

/// Every built-in robot.
pub static BUILTINS: &[BuiltinRobot] = &[
    BuiltinRobot {
        name: super::config::BUILTIN_AFMA6,
        urdf: include_str!("../../assets/afma6.urdf"),
        files: &[],
        q_start: &[-0.3, 0.0, 0.0, 0.0, 0.55, 0.0],
        source: "assets/afma6.urdf (this project's model of the Irisa AFMA6 gantry)",
    },
    BuiltinRobot {
        name: "builtin:panda",
        urdf: include_str!("../../assets/robots/franka_panda/panda.urdf"),
        files: &[
        ("meshes/collision/finger.obj", include_bytes!("../../assets/robots/franka_panda/meshes/collision/finger.obj")),
        ("meshes/collision/hand.obj", include_bytes!("../../assets/robots/franka_panda/meshes/collision/hand.obj")),
        ("meshes/collision/link0.obj", include_bytes!("../../assets/robots/franka_panda/meshes/collision/link0.obj")),
        ("meshes/collision/link1.obj", include_bytes!("../../assets/robots/franka_panda/meshes/collision/link1.obj")),
        ("meshes/collision/link2.obj", include_bytes!("../../assets/robots/franka_panda/meshes/collision/link2.obj")),
        ("meshes/collision/link3.obj", include_bytes!("../../assets/robots/franka_panda/meshes/collision/link3.obj")),
        ("meshes/collision/link4.obj", include_bytes!("../../assets/robots/franka_panda/meshes/collision/link4.obj")),
        ("meshes/collision/link5.obj", include_bytes!("../../assets/robots/franka_panda/meshes/collision/link5.obj")),
        ("meshes/collision/link6.mtl", include_bytes!("../../assets/robots/franka_panda/meshes/collision/link6.mtl")),
        ("meshes/collision/link6.obj", include_bytes!("../../assets/robots/franka_panda/meshes/collision/link6.obj")),
        ("meshes/collision/link7.obj", include_bytes!("../../assets/robots/franka_panda/meshes/collision/link7.obj")),
        ("meshes/visual/finger.mtl", include_bytes!("../../assets/robots/franka_panda/meshes/visual/finger.mtl")),
        ("meshes/visual/finger.obj", include_bytes!("../../assets/robots/franka_panda/meshes/visual/finger.obj")),
        ("meshes/visual/hand.mtl", include_bytes!("../../assets/robots/franka_panda/meshes/visual/hand.mtl")),
        ("meshes/visual/hand.obj", include_bytes!("../../assets/robots/franka_panda/meshes/visual/hand.obj")),
        ("meshes/visual/link1.mtl", include_bytes!("../../assets/robots/franka_panda/meshes/visual/link1.mtl")),
        ("meshes/visual/link1.obj", include_bytes!("../../assets/robots/franka_panda/meshes/visual/link1.obj")),
        ("meshes/visual/link2.mtl", include_bytes!("../../assets/robots/franka_panda/meshes/visual/link2.mtl")),
        ("meshes/visual/link2.obj", include_bytes!("../../assets/robots/franka_panda/meshes/visual/link2.obj")),
        ("meshes/visual/link3.mtl", include_bytes!("../../assets/robots/franka_panda/meshes/visual/link3.mtl")),
        ("meshes/visual/link3.obj", include_bytes!("../../assets/robots/franka_panda/meshes/visual/link3.obj")),
        ("meshes/visual/link4.mtl", include_bytes!("../../assets/robots/franka_panda/meshes/visual/link4.mtl")),
        ("meshes/visual/link4.obj", include_bytes!("../../assets/robots/franka_panda/meshes/visual/link4.obj")),
        ("meshes/visual/link5.mtl", include_bytes!("../../assets/robots/franka_panda/meshes/visual/link5.mtl")),
        ("meshes/visual/link5.obj", include_bytes!("../../assets/robots/franka_panda/meshes/visual/link5.obj")),
        ("meshes/visual/link6.mtl", include_bytes!("../../assets/robots/franka_panda/meshes/visual/link6.mtl")),
        ("meshes/visual/link6.obj", include_bytes!("../../assets/robots/franka_panda/meshes/visual/link6.obj")),
        ],
        q_start: &[-0.3435, -0.6857, 0.1567, -1.7956, 0.1695, 1.4627, 1.4139],
        source: "assets/robots/franka_panda (pybullet 3.2.7 pybullet_data/franka_panda, Apache-2.0 + zlib)",
    },
    BuiltinRobot {
        name: "builtin:iiwa",
        urdf: include_str!("../../assets/robots/kuka_iiwa/model.urdf"),
        files: &[
        ("meshes/link_0.mtl", include_bytes!("../../assets/robots/kuka_iiwa/meshes/link_0.mtl")),
        ("meshes/link_0.obj", include_bytes!("../../assets/robots/kuka_iiwa/meshes/link_0.obj")),
        ("meshes/link_0.stl", include_bytes!("../../assets/robots/kuka_iiwa/meshes/link_0.stl")),
        ("meshes/link_1.mtl", include_bytes!("../../assets/robots/kuka_iiwa/meshes/link_1.mtl")),
        ("meshes/link_1.obj", include_bytes!("../../assets/robots/kuka_iiwa/meshes/link_1.obj")),
        ("meshes/link_1.stl", include_bytes!("../../assets/robots/kuka_iiwa/meshes/link_1.stl")),
        ("meshes/link_2.mtl", include_bytes!("../../assets/robots/kuka_iiwa/meshes/link_2.mtl")),
        ("meshes/link_2.obj", include_bytes!("../../assets/robots/kuka_iiwa/meshes/link_2.obj")),
        ("meshes/link_2.stl", include_bytes!("../../assets/robots/kuka_iiwa/meshes/link_2.stl")),
        ("meshes/link_3.mtl", include_bytes!("../../assets/robots/kuka_iiwa/meshes/link_3.mtl")),
        ("meshes/link_3.obj", include_bytes!("../../assets/robots/kuka_iiwa/meshes/link_3.obj")),
        ("meshes/link_3.stl", include_bytes!("../../assets/robots/kuka_iiwa/meshes/link_3.stl")),
        ("meshes/link_4.mtl", include_bytes!("../../assets/robots/kuka_iiwa/meshes/link_4.mtl")),
        ("meshes/link_4.obj", include_bytes!("../../assets/robots/kuka_iiwa/meshes/link_4.obj")),
        ("meshes/link_4.stl", include_bytes!("../../assets/robots/kuka_iiwa/meshes/link_4.stl")),
        ("meshes/link_5.mtl", include_bytes!("../../assets/robots/kuka_iiwa/meshes/link_5.mtl")),
        ("meshes/link_5.obj", include_bytes!("../../assets/robots/kuka_iiwa/meshes/link_5.obj")),
        ("meshes/link_5.stl", include_bytes!("../../assets/robots/kuka_iiwa/meshes/link_5.stl")),
        ("meshes/link_6.mtl", include_bytes!("../../assets/robots/kuka_iiwa/meshes/link_6.mtl")),
        ("meshes/link_6.obj", include_bytes!("../../assets/robots/kuka_iiwa/meshes/link_6.obj")),
        ("meshes/link_6.stl", include_bytes!("../../assets/robots/kuka_iiwa/meshes/link_6.stl")),
        ("meshes/link_7.mtl", include_bytes!("../../assets/robots/kuka_iiwa/meshes/link_7.mtl")),
        ("meshes/link_7.obj", include_bytes!("../../assets/robots/kuka_iiwa/meshes/link_7.obj")),
        ("meshes/link_7.stl", include_bytes!("../../assets/robots/kuka_iiwa/meshes/link_7.stl")),
        ],
        q_start: &[0.2352, -0.2748, -0.1593, -1.5585, -0.0686, 1.506, -1.5042],
        source: "assets/robots/kuka_iiwa (pybullet 3.2.7 pybullet_data/kuka_iiwa, BSD-2-Clause + zlib)",
    },
];

/// The built-in robot called `name` (`builtin:NAME`).
pub fn find(name: &str) -> Option<&'static BuiltinRobot> {
    BUILTINS.iter().find(|b| b.name == name)
}

/// The names of all built-in robots, for messages.
pub fn names() -> Vec<String> {
    BUILTINS.iter().map(|b| format!("`{}`", b.name)).collect()
}

/// The bytes of an embedded file `builtin:NAME/relative/path` (a mesh).
pub fn file(path: &str) -> Option<&'static [u8]> {
    let rest = path.strip_prefix("builtin:")?;
    let (name, rel) = rest.split_once('/')?;
    let robot = BUILTINS
        .iter()
        .find(|b| b.name.strip_prefix("builtin:") == Some(name))?;
    let rel = rel.trim_start_matches("./");
    robot.files.iter().find(|(p, _)| *p == rel).map(|(_, b)| *b)
}
