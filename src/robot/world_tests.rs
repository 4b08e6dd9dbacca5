//! Tests of [`super::RobotWorld`]: rapier against the independent chain,
//! exactness of the kinematic drive, tracking of the motor drive, limits,
//! the pulled box and determinism.

use super::*;
use crate::robot::model::tests::urdf6;

/// SplitMix64, for seeded random joint positions.
struct SplitMix(u64);
impl SplitMix {
    fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn world(drive: Drive) -> RobotWorld {
    let cfg = RobotConfig {
        drive,
        ..Default::default()
    };
    RobotWorld::new(&cfg, Path::new(".")).unwrap()
}

fn random_q(w: &RobotWorld, rng: &mut SplitMix) -> [f64; 6] {
    // Keep the tilt away from the straight-down singularity (q4 = π/2).
    let lim = w.joint_limits();
    let mut q = [0.0; 6];
    for k in 0..6 {
        let (lo, hi) = if k == 4 { (0.1, 1.3) } else { lim[k] };
        q[k] = lo + (hi - lo) * (0.05 + 0.9 * rng.next_f64());
    }
    q
}

fn angle_between(a: &Pose, b: &Pose) -> f64 {
    rotation_log(a.rotation.inverse() * b.rotation).length()
}

#[test]
fn rapier_forward_kinematics_matches_the_urdf_chain() {
    let mut w = world(Drive::Kinematic);
    let mut rng = SplitMix(7);
    for _ in 0..10 {
        let q = random_q(&w, &mut rng);
        w.set_joint_positions(&q).unwrap();
        let rapier = w.camera_pose_physics();
        let chain = w.forward_kinematics_camera(&q);
        assert!(
            (rapier.translation - chain.translation).length() < 1e-5,
            "q = {q:?}"
        );
        assert!(angle_between(&rapier, &chain) < 1e-5, "q = {q:?}");
        // The multibody Jacobian against the geometric chain Jacobian.
        let jr = w.camera_jacobian();
        let jc = w.model().chain.jacobian(&q);
        assert!((&jr - &jc).abs().max() < 1e-5, "q = {q:?}\n{jr}\n{jc}");
    }
}

#[test]
fn any_six_dof_urdf_with_a_camera_link_works() {
    let model =
        RobotModel::parse(&urdf6("", "revolute"), "t.urdf", Path::new("."), "camera").unwrap();
    // This toy arm is close to singular here (σ_min ≈ 0.012): exact inverse.
    let cfg = RobotConfig {
        drive: Drive::Kinematic,
        q_start: Some(vec![0.1, -0.2, 0.3, 0.4, -0.5, 0.6]),
        pinv_threshold: 1e-3,
        ..Default::default()
    };
    let mut w = RobotWorld::from_model(&cfg, model).unwrap();
    let q = cfg.q_start.clone().unwrap();
    assert!(
        (w.camera_pose_physics().translation - w.forward_kinematics_camera(&q).translation)
            .length()
            < 1e-5
    );
    let r = w
        .step(
            CameraTwist {
                linear_world: [0.01, 0.0, 0.0],
                angular_camera: [0.0, 0.02, 0.0],
            },
            1e-4,
        )
        .unwrap();
    assert!(
        r.mean_linear_error < 1e-6 && r.mean_angular_error < 1e-6,
        "{r:?}"
    );
}

/// Fixed joints before the first moving joint (a `world` link, as in the
/// published UR5 and xArm6 descriptions), between two moving joints and
/// after the last, and moving links without `<inertial>`: the world builds
/// (it used to panic inside rapier3d-urdf on a moving joint whose parent
/// was folded), the massless links are named in warnings, and rapier's
/// camera pose is the chain's.
#[test]
fn fixed_joints_anywhere_and_massless_links_build_a_world() {
    let text = urdf6("", "revolute")
        // A world link and a fixed joint first.
        .replace(
            "<link name=\"l0\"/>",
            "<link name=\"world\"/><joint name=\"world_joint\" type=\"fixed\"><parent link=\"world\"/><child link=\"l0\"/><origin xyz=\"0.1 0 0.2\" rpy=\"0 0 0.3\"/></joint><link name=\"l0\"/>",
        )
        // A fixed flange between joints 3 and 4 (j3 hangs from it).
        .replace(
            "<parent link=\"l3\"/><child link=\"l4\"/>",
            "<parent link=\"flange3\"/><child link=\"l4\"/>",
        )
        .replace(
            "</robot>",
            "<link name=\"flange3\"/><joint name=\"f3\" type=\"fixed\"><parent link=\"l3\"/><child link=\"flange3\"/><origin xyz=\"0 0.05 0\" rpy=\"0.2 0 0\"/></joint></robot>",
        )
        // Link 5 without mass.
        .replacen(
            "<link name=\"l5\"><inertial><mass value=\"1\"/><inertia ixx=\"0.01\" ixy=\"0\" ixz=\"0\" iyy=\"0.01\" iyz=\"0\" izz=\"0.01\"/></inertial></link>",
            "<link name=\"l5\"/>",
            1,
        );
    let model = RobotModel::parse(&text, "t.urdf", Path::new("."), "camera").unwrap();
    assert_eq!(model.chain.dof(), 6);
    assert!(
        model
            .warnings
            .iter()
            .any(|w| w.contains("`l5`") && w.contains("no mass")),
        "{:?}",
        model.warnings
    );
    for drive in [Drive::Kinematic, Drive::Motor] {
        let cfg = RobotConfig {
            drive,
            q_start: Some(vec![0.1, -0.2, 0.3, 0.4, -0.5, 0.6]),
            pinv_threshold: 1e-3,
            gravity: false,
            ..Default::default()
        };
        let w = RobotWorld::from_model(&cfg, model.clone()).unwrap();
        let q = w.joint_positions();
        let d = (w.camera_pose_physics().translation - w.forward_kinematics_camera(&q).translation)
            .length();
        assert!(d < 1e-5, "{drive:?}: {d}");
        assert!(angle_between(&w.camera_pose_physics(), &w.forward_kinematics_camera(&q)) < 1e-5);
    }
}

#[test]
fn kinematic_drive_produces_the_commanded_twist() {
    // Without the free roll (which, near a limit, leaves ω_z to the arm).
    let cfg = RobotConfig {
        drive: Drive::Kinematic,
        free_roll: false,
        ..Default::default()
    };
    let mut w = RobotWorld::new(&cfg, Path::new(".")).unwrap();
    let mut rng = SplitMix(11);
    let twists = [
        CameraTwist {
            linear_world: [0.05, -0.03, -0.04],
            angular_camera: [0.02, -0.03, 0.01],
        },
        CameraTwist {
            linear_world: [0.0, 0.0, 0.0],
            angular_camera: [0.0, 0.1, 0.0],
        },
        CameraTwist {
            linear_world: [-0.1, 0.02, 0.0],
            angular_camera: [0.0, 0.0, 0.0],
        },
    ];
    for t in twists {
        let q = random_q(&w, &mut rng);
        w.set_joint_positions(&q).unwrap();
        let p0 = w.camera_pose();
        let r = w.step(t, 1e-4).unwrap();
        let (v, om) = achieved_twist(&p0, &w.camera_pose(), 1e-4);
        let ev = (v - DVec3::from_array(t.linear_world)).length();
        let ew = (om - DVec3::from_array(t.angular_camera)).length();
        assert!(
            ev < 1e-6 && ew < 1e-6,
            "twist {t:?}: errors {ev:e} m/s, {ew:e} rad/s"
        );
        assert!(
            r.mean_linear_error < 1e-6 && r.max_angular_error < 1e-6,
            "{r:?}"
        );
        assert_eq!(r.limit_scale, 1.0);
    }
}

/// Mean twist-tracking error of the motor drive over control periods
/// `from..to` of 0.1 s, for a fixed twist.
fn motor_tracking(t: CameraTwist, periods: usize, from: usize) -> (f64, f64, f64, f64) {
    let mut w = world(Drive::Motor);
    let (mut lin, mut ang, mut max_lin, mut max_ang) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for i in 0..periods {
        let r = w.step(t, 0.1).unwrap();
        if i >= from {
            lin = lin.max(r.mean_linear_error);
            ang = ang.max(r.mean_angular_error);
            max_lin = max_lin.max(r.max_linear_error);
            max_ang = max_ang.max(r.max_angular_error);
        }
    }
    (lin, ang, max_lin, max_ang)
}

#[test]
fn motor_drive_follows_the_twist_after_settling() {
    // 0.1 m/s translation and 0.1 rad/s rotation; from the third period on,
    // the average over each 0.1 s period is within 2 % of the command and
    // every physics sub-step (1/120 s by default) within 5 %.
    let t = CameraTwist {
        linear_world: [0.06, 0.05, -0.06],
        angular_camera: [0.05, -0.08, 0.03],
    };
    let (lin, ang, max_lin, max_ang) = motor_tracking(t, 8, 2);
    eprintln!("motor tracking: period {lin:e} m/s {ang:e} rad/s, sub-step {max_lin:e} m/s {max_ang:e} rad/s");
    assert!(
        lin < 2e-3 && ang < 2e-3,
        "period errors {lin:e} m/s, {ang:e} rad/s"
    );
    assert!(
        max_lin < 5e-3 && max_ang < 5e-3,
        "sub-step errors {max_lin:e} m/s, {max_ang:e} rad/s"
    );
}

#[test]
fn motor_drive_lags_a_new_command() {
    // The first period after a step change of command is not tracked
    // exactly: the motion comes from the physics.
    let mut w = world(Drive::Motor);
    let r = w
        .step(
            CameraTwist {
                linear_world: [0.1, 0.0, 0.0],
                angular_camera: [0.0; 3],
            },
            0.1,
        )
        .unwrap();
    eprintln!("first period after a step command: {r:?}");
    assert!(r.max_linear_error > 1e-3, "{r:?}");
    // ... but over the period the camera has nearly made the commanded move.
    assert!(r.mean_linear_error < 0.01, "{r:?}");
}

#[test]
fn joint_limits_stop_the_motion_and_are_reported() {
    let mut w = world(Drive::Kinematic);
    let mut q = w.joint_positions();
    q[0] = 0.59;
    w.set_joint_positions(&q).unwrap();
    let r = w
        .step(
            CameraTwist {
                linear_world: [0.2, 0.0, 0.0],
                angular_camera: [0.0; 3],
            },
            0.1,
        )
        .unwrap();
    assert_eq!(r.limit_reached, Some(0));
    assert!(r.limit_scale < 0.6 && r.limit_scale > 0.4, "{r:?}");
    let q = w.joint_positions();
    assert!(q[0] <= 0.6001 + 1e-12 && q[0] > 0.6, "{q:?}");
    let r = w
        .step(
            CameraTwist {
                linear_world: [0.2, 0.0, 0.0],
                angular_camera: [0.0; 3],
            },
            0.1,
        )
        .unwrap();
    assert_eq!(r.limit_reached, Some(0));
    assert!(r.limit_scale < 1e-9, "{r:?}");
}

#[test]
fn bad_inputs_are_typed_errors() {
    let mut w = world(Drive::Kinematic);
    let nan = CameraTwist {
        linear_world: [f64::NAN, 0.0, 0.0],
        angular_camera: [0.0; 3],
    };
    assert!(matches!(w.step(nan, 0.1), Err(RobotError::BadCommand(_))));
    assert!(matches!(
        w.step(CameraTwist::default(), 0.0),
        Err(RobotError::BadCommand(_))
    ));
    assert!(matches!(
        w.set_joint_positions(&[0.0, 0.0, 0.0, 0.0, 3.0, 0.0]),
        Err(RobotError::StartOutsideLimits { index: 4, .. })
    ));
    let cfg = RobotConfig {
        q_start: Some(vec![0.7, 0.0, 0.0, 0.0, 0.5, 0.0]),
        ..Default::default()
    };
    let e = RobotWorld::new(&cfg, Path::new(".")).err().unwrap();
    assert!(
        matches!(&e, RobotError::StartOutsideLimits { index: 0, joint, .. } if joint == "joint1_x"),
        "{e}"
    );
    let cfg = RobotConfig {
        camera_link: "eye".into(),
        ..Default::default()
    };
    assert!(matches!(
        RobotWorld::new(&cfg, Path::new(".")),
        Err(RobotError::NoCameraLink { .. })
    ));
    let cfg = RobotConfig {
        physics_dt: -1.0,
        ..Default::default()
    };
    assert!(matches!(
        RobotWorld::new(&cfg, Path::new(".")),
        Err(RobotError::Config(_))
    ));
    assert!(w
        .add_pulled_box(
            [0.1, -0.1, 0.1],
            Pose::IDENTITY,
            1.0,
            0.5,
            [0.0; 3],
            [0.0; 3],
            1.0
        )
        .is_err());
    assert!(w
        .add_static_cylinder(0.1, 0.2, Pose::IDENTITY, -1.0)
        .is_err());
}

fn add_box(w: &mut RobotWorld) {
    let start = Pose {
        rotation: DQuat::IDENTITY,
        translation: DVec3::new(1.5, 0.0, 0.1),
    };
    w.add_pulled_box(
        [0.15, 0.1, 0.1],
        start,
        2.0,
        0.5,
        [1.5, 0.4, 0.1],
        [0.0, 0.15, 0.0],
        0.5,
    )
    .unwrap();
}

#[test]
fn pulled_box_follows_the_anchor_on_the_floor() {
    let mut w = world(Drive::Motor);
    add_box(&mut w);
    w.add_static_box(
        [0.2, 0.2, 0.05],
        Pose {
            rotation: DQuat::IDENTITY,
            translation: DVec3::new(1.0, -1.0, 0.05),
        },
        0.5,
    )
    .unwrap();
    w.add_static_cylinder(
        0.1,
        0.15,
        Pose {
            rotation: DQuat::IDENTITY,
            translation: DVec3::new(1.0, 1.0, 0.15),
        },
        0.5,
    )
    .unwrap();
    let p0 = w.moving_box_pose().unwrap();
    let mut prev = p0;
    for i in 0..40 {
        w.step(CameraTwist::default(), 0.1).unwrap();
        let p = w.moving_box_pose().unwrap();
        assert!(
            (p.translation.z - 0.1).abs() < 3e-3,
            "box left the floor: {p:?}"
        );
        if i >= 20 {
            // Taut cord: the box moves at the anchor's velocity.
            let v = (p.translation - prev.translation) / 0.1;
            assert!(
                (v - DVec3::new(0.0, 0.15, 0.0)).length() < 0.03,
                "velocity {v:?} at {i}"
            );
        }
        prev = p;
    }
    let a = DVec3::from_array(w.anchor_position().unwrap());
    let p = w.moving_box_pose().unwrap().translation;
    assert!(
        (a - p).length() <= 0.5 + 2e-3 && (a - p).length() > 0.45,
        "cord {}",
        (a - p).length()
    );
    assert!(p.y - p0.translation.y > 0.3, "box did not move: {p:?}");
    assert!(
        (p.x - p0.translation.x).abs() < 0.01,
        "box left the anchor's line: {p:?}"
    );
}

#[test]
fn same_inputs_give_bit_identical_poses() {
    let run = || {
        let mut w = world(Drive::Motor);
        add_box(&mut w);
        let mut out = Vec::new();
        for i in 0..10 {
            let s = i as f64 * 0.01;
            w.step(
                CameraTwist {
                    linear_world: [0.05, s, -0.02],
                    angular_camera: [s, -0.03, 0.0],
                },
                0.1,
            )
            .unwrap();
            out.push((
                w.camera_pose(),
                w.moving_box_pose().unwrap(),
                w.joint_velocities(),
            ));
        }
        out
    };
    let (a, b) = (run(), run());
    for ((ca, ba, va), (cb, bb, vb)) in a.iter().zip(&b) {
        assert_eq!(
            ca.translation.to_array().map(f64::to_bits),
            cb.translation.to_array().map(f64::to_bits)
        );
        assert_eq!(
            ca.rotation.to_array().map(f64::to_bits),
            cb.rotation.to_array().map(f64::to_bits)
        );
        assert_eq!(
            ba.translation.to_array().map(f64::to_bits),
            bb.translation.to_array().map(f64::to_bits)
        );
        assert_eq!(
            va.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            vb.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
        );
    }
}

#[test]
fn link_poses_and_visuals_line_up() {
    let w = world(Drive::Motor);
    let mut poses = Vec::new();
    w.link_poses_into(&mut poses);
    assert_eq!(poses.len(), w.link_visuals().len());
    let cam = w.model().camera_link;
    assert!((poses[cam].translation - w.camera_pose().translation).length() < 1e-4);
    // The camera at the default start: 0.8–1.2 m up, 20–70° below horizontal.
    let p = w.camera_pose();
    let tilt = (-p.optical_axis().z).asin().to_degrees();
    assert!(p.translation.z > 0.8 && p.translation.z < 1.2, "{p:?}");
    assert!(tilt > 20.0 && tilt < 70.0, "tilt {tilt}");
    // Optical frame: image "down" (camera +y) points downwards in the world.
    assert!((p.rotation * DVec3::Y).z < 0.0);
}

#[test]
fn arm_collision_shapes_are_optional() {
    let cfg = RobotConfig {
        arm_collisions: true,
        ..Default::default()
    };
    let mut with = RobotWorld::new(&cfg, Path::new(".")).unwrap();
    let without = world(Drive::Motor);
    // The AFMA6 has 11 collision shapes (4 gantry posts, 7 moving links).
    assert_eq!(
        with.physics.colliders.len(),
        without.physics.colliders.len() + 11
    );
    let r = with
        .step(
            CameraTwist {
                linear_world: [0.05, 0.0, 0.0],
                angular_camera: [0.0; 3],
            },
            0.1,
        )
        .unwrap();
    assert!(r.mean_linear_error < 0.01, "{r:?}");
}

/// A URDF whose visual meshes cannot be found still loads: each missing mesh
/// is a warning naming the link and the file, and the link falls back to
/// its collision shape or to nothing.
#[test]
fn missing_visual_meshes_are_warnings_with_a_fallback() {
    use crate::robot::VisualShape;
    let dir = std::env::temp_dir().join(format!("dynservo-robot-missing-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("meshes")).unwrap();
    std::fs::write(dir.join("meshes/present.stl"), b"solid x\nendsolid x\n").unwrap();
    let link = |name: &str, body: &str| {
        format!(
            "  <link name=\"{name}\">{body}</link>\n  <joint name=\"fix_{name}\" type=\"fixed\"><parent link=\"l6\"/><child link=\"{name}\"/></joint>\n"
        )
    };
    let mesh = |f: &str| format!("<geometry><mesh filename=\"{f}\"/></geometry>");
    let extra = [
        link(
            "wrist",
            &format!(
                "<visual>{}</visual><collision><origin xyz=\"0 0 0.05\"/><geometry><box size=\"0.1 0.2 0.3\"/></geometry></collision>",
                mesh("meshes/x.stl")
            ),
        ),
        link("bare", &format!("<visual>{}</visual>", mesh("package://nopkg/y.stl"))),
        link(
            "mixed",
            &format!(
                "<visual>{}</visual><visual>{}</visual>",
                mesh("meshes/present.stl"),
                mesh("meshes/gone.stl")
            ),
        ),
        link(
            "shown",
            &format!("<visual>{}</visual>", mesh("meshes/present.stl")),
        ),
        link(
            "collada",
            &format!(
                "<visual>{}</visual><collision><geometry><sphere radius=\"0.04\"/></geometry></collision>",
                mesh("meshes/present.dae")
            ),
        ),
    ]
    .concat();
    std::fs::write(dir.join("meshes/present.dae"), b"<COLLADA/>").unwrap();
    std::fs::write(dir.join("arm.urdf"), urdf6(&extra, "revolute")).unwrap();
    let cfg = RobotConfig {
        urdf: "arm.urdf".into(),
        drive: Drive::Kinematic,
        q_start: Some(vec![0.1, -0.2, 0.3, 0.4, -0.5, 0.6]),
        ..Default::default()
    };
    let w = RobotWorld::new(&cfg, &dir).unwrap();
    let warnings = w.warnings();
    assert_eq!(warnings.len(), 4, "{warnings:?}");
    // COLLADA is not read: a warning, and the collision shape instead.
    assert!(
        warnings[3].starts_with(
            "link `collada`: visual mesh `meshes/present.dae` is COLLADA (.dae), which is not read"
        ) && warnings[3].ends_with("; using its collision shape"),
        "{}",
        warnings[3]
    );
    let abs = std::path::absolute(&dir).unwrap();
    assert_eq!(
        warnings[0],
        format!(
            "link `wrist`: visual mesh `meshes/x.stl` not found (resolved to {}); using its collision shape",
            abs.join("meshes/x.stl").display()
        )
    );
    assert!(
        warnings[1].starts_with("link `bare`: visual mesh `package://nopkg/y.stl` not found")
            && warnings[1].ends_with("; the link has no visual"),
        "{}",
        warnings[1]
    );
    assert!(
        warnings[2].starts_with("link `mixed`: visual mesh `meshes/gone.stl` not found")
            && warnings[2].ends_with("; drawing its other visuals"),
        "{}",
        warnings[2]
    );
    let visuals = |name: &str| {
        &w.link_visuals()
            .iter()
            .find(|l| l.name == name)
            .unwrap()
            .visuals
    };
    let wrist = visuals("wrist");
    assert_eq!(wrist.len(), 1);
    assert_eq!(
        wrist[0].shape,
        VisualShape::Box {
            size: [0.1, 0.2, 0.3]
        }
    );
    assert!((wrist[0].origin.translation.z - 0.05).abs() < 1e-12);
    assert!(visuals("bare").is_empty());
    for name in ["mixed", "shown"] {
        let v = visuals(name);
        assert_eq!(v.len(), 1, "{name}");
        assert!(
            matches!(&v[0].shape, VisualShape::Mesh { path, exists: true, .. } if path.ends_with("meshes/present.stl")),
            "{name}: {:?}",
            v[0].shape
        );
    }
    assert_eq!(
        visuals("collada")[0].shape,
        VisualShape::Sphere { radius: 0.04 }
    );
    // The built-in arm has no meshes: nothing to warn about.
    assert!(world(Drive::Kinematic).warnings().is_empty());
    std::fs::remove_dir_all(&dir).ok();
}
