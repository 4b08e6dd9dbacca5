//! The links' visual geometry, read from the URDF `<visual>` elements, for the
//! recording (the lead logs each link's shapes once and its pose each step).
//! Mesh file names are resolved here, relative to the URDF file, without ROS:
//! `package://PKG/REST` is looked up in the URDF's directory and its
//! ancestors (never through `rospack`) in the folder layouts ROS packages
//! come in (see [`package_candidates`]), `file://` is stripped, and relative
//! paths are taken from the URDF's directory.

use super::chain::pose_from_xyz_rpy;
use crate::camera::Pose;
use rapier3d_urdf::urdf_rs;
use std::path::{Path, PathBuf};

/// A visual shape in its link frame, URDF conventions (cylinders and
/// capsules along their local z).
#[derive(Debug, Clone, PartialEq)]
pub enum VisualShape {
    /// A box with full side lengths `size` (metres).
    Box {
        /// Full sizes along x, y, z.
        size: [f64; 3],
    },
    /// A cylinder along local z.
    Cylinder {
        /// Radius.
        radius: f64,
        /// Full length.
        length: f64,
    },
    /// A capsule along local z (`length` between the sphere centres).
    Capsule {
        /// Radius.
        radius: f64,
        /// Length of the cylindrical part.
        length: f64,
    },
    /// A sphere.
    Sphere {
        /// Radius.
        radius: f64,
    },
    /// A mesh file.
    Mesh {
        /// The resolved path.
        path: PathBuf,
        /// Per-axis scale.
        scale: [f64; 3],
        /// Whether the resolved file exists (always true in the output of
        /// `link_visuals`, which replaces a missing mesh, with a warning).
        exists: bool,
    },
}

/// One `<visual>` of a link.
#[derive(Debug, Clone, PartialEq)]
pub struct VisualGeom {
    /// The shape.
    pub shape: VisualShape,
    /// `link_from_visual` (the `<origin>`).
    pub origin: Pose,
    /// RGBA colour from the visual's material or the robot's named material.
    pub rgba: Option<[f32; 4]>,
}

/// The visuals of one URDF link.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkVisuals {
    /// The link's name.
    pub name: String,
    /// Its visuals (possibly none, e.g. the camera frame).
    pub visuals: Vec<VisualGeom>,
}

/// Where `package://PKG/TAIL` may be, in the order it is looked for, from
/// the URDF's directory `urdf_dir` and each of its ancestors, nearest first
/// (a relative `urdf_dir` is walked up to the file-system root through its
/// absolute form):
///
/// 1. `DIR/TAIL` where `DIR` is itself named `PKG` or `PKG_description`
///    (the URDF inside its own package: `PKG/urdf/robot.urdf`, meshes in
///    `PKG/meshes/`);
/// 2. `DIR/PKG/TAIL`, `DIR/PKG_description/TAIL` (a source checkout, a
///    repository folder with the `_description` suffix) and
///    `DIR/share/PKG/TAIL` (an installed catkin or colcon prefix,
///    `install/share/PKG/`);
/// 3. `DIR/TAIL` for every `DIR` (a URDF copied out of its package with
///    the meshes folder beside it).
pub fn package_candidates(pkg: &str, tail: &str, urdf_dir: &Path) -> Vec<PathBuf> {
    let mut dirs: Vec<PathBuf> = urdf_dir.ancestors().map(Path::to_path_buf).collect();
    if urdf_dir.is_relative() {
        if let Ok(abs) = std::path::absolute(urdf_dir) {
            dirs.extend(abs.ancestors().skip(1).map(Path::to_path_buf));
        }
    }
    let described = format!("{pkg}_description");
    let mut out = Vec::with_capacity(5 * dirs.len());
    for dir in &dirs {
        if dir
            .file_name()
            .is_some_and(|n| n == pkg || n == described.as_str())
        {
            out.push(dir.join(tail));
        }
    }
    for dir in &dirs {
        out.push(dir.join(pkg).join(tail));
        out.push(dir.join(&described).join(tail));
        out.push(dir.join("share").join(pkg).join(tail));
    }
    out.extend(dirs.iter().map(|d| d.join(tail)));
    out
}

/// Resolves a URDF mesh file name against the URDF's directory (see the
/// module doc). Returns the path and whether it exists.
pub fn resolve_mesh_path(filename: &str, urdf_dir: &Path) -> (PathBuf, bool) {
    if urdf_dir.to_string_lossy().starts_with("builtin:") {
        // An embedded robot: its files are looked up in its table.
        // `package://PKG/REST`: REST inside the robot's folder, or PKG/REST
        // (the Panda's package is its `meshes` folder).
        let candidates: Vec<&str> = match filename.strip_prefix("package://") {
            Some(r) => vec![r.split_once('/').map_or(r, |(_, t)| t), r],
            None => vec![filename],
        };
        for rel in &candidates {
            let path = PathBuf::from(format!("{}/{rel}", urdf_dir.display()));
            if super::builtin::file(&path.to_string_lossy()).is_some() {
                return (path, true);
            }
        }
        return (
            PathBuf::from(format!("{}/{}", urdf_dir.display(), candidates[0])),
            false,
        );
    }
    if let Some(rest) = filename.strip_prefix("package://") {
        let (pkg, tail) = rest.split_once('/').unwrap_or((rest, ""));
        if let Some(c) = package_candidates(pkg, tail, urdf_dir)
            .into_iter()
            .find(|c| c.is_file())
        {
            return (c, true);
        }
        return (urdf_dir.join(tail), false);
    }
    let plain = filename.strip_prefix("file://").unwrap_or(filename);
    let p = Path::new(plain);
    let path = if p.is_absolute() {
        p.to_path_buf()
    } else {
        urdf_dir.join(p)
    };
    let exists = path.is_file();
    (path, exists)
}

fn colour_of(m: &Option<urdf_rs::Material>, robot: &urdf_rs::Robot) -> Option<[f32; 4]> {
    let m = m.as_ref()?;
    let c = m.color.as_ref().or_else(|| {
        robot
            .materials
            .iter()
            .find(|n| n.name == m.name)
            .and_then(|n| n.color.as_ref())
    })?;
    let v = c.rgba.0;
    Some([v[0] as f32, v[1] as f32, v[2] as f32, v[3] as f32])
}

/// A URDF geometry as a [`VisualShape`]; `Err` carries the resolved path of
/// a mesh file that does not exist.
/// Why a URDF geometry cannot be drawn.
enum Unusable {
    /// The mesh file does not exist (resolved path).
    Missing(PathBuf),
    /// A COLLADA file: not read, the collision shape is drawn instead.
    Collada(PathBuf),
}

fn is_collada(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("dae"))
}

fn shape_of(g: &urdf_rs::Geometry, urdf_dir: &Path) -> Result<VisualShape, Unusable> {
    Ok(match g {
        urdf_rs::Geometry::Box { size } => VisualShape::Box { size: size.0 },
        urdf_rs::Geometry::Cylinder { radius, length } => VisualShape::Cylinder {
            radius: *radius,
            length: *length,
        },
        urdf_rs::Geometry::Capsule { radius, length } => VisualShape::Capsule {
            radius: *radius,
            length: *length,
        },
        urdf_rs::Geometry::Sphere { radius } => VisualShape::Sphere { radius: *radius },
        urdf_rs::Geometry::Mesh { filename, scale } => {
            let (path, exists) = resolve_mesh_path(filename, urdf_dir);
            if is_collada(&path) {
                return Err(Unusable::Collada(path));
            }
            if !exists {
                return Err(Unusable::Missing(path));
            }
            VisualShape::Mesh {
                path,
                scale: scale.map(|s| s.0).unwrap_or([1.0; 3]),
                exists,
            }
        }
    })
}

/// The visuals of every link of `robot`, in the order of `robot.links`.
///
/// A visual mesh that cannot be found is not an error: it is dropped with a
/// warning in `warnings` naming the link, the file as written and where it
/// was looked for. A link left without any visual then falls back to its
/// collision shapes (those that can be drawn), or to nothing.
pub fn link_visuals(
    robot: &urdf_rs::Robot,
    urdf_dir: &Path,
    warnings: &mut Vec<String>,
) -> Vec<LinkVisuals> {
    let mut out = Vec::with_capacity(robot.links.len());
    for link in &robot.links {
        let mut visuals = Vec::new();
        // (file as written, resolved path, colour) of each missing mesh.
        let mut missing = Vec::new();
        for v in &link.visual {
            let rgba = colour_of(&v.material, robot);
            match shape_of(&v.geometry, urdf_dir) {
                Ok(shape) => visuals.push(VisualGeom {
                    shape,
                    origin: pose_from_xyz_rpy(v.origin.xyz.0, v.origin.rpy.0),
                    rgba,
                }),
                Err(why) => {
                    let written = match &v.geometry {
                        urdf_rs::Geometry::Mesh { filename, .. } => filename.clone(),
                        _ => String::new(),
                    };
                    missing.push((written, why, rgba));
                }
            }
        }
        let fallback = if visuals.is_empty() && !missing.is_empty() {
            let rgba = missing[0].2;
            link.collision
                .iter()
                .filter_map(|c| {
                    Some(VisualGeom {
                        shape: shape_of(&c.geometry, urdf_dir).ok()?,
                        origin: pose_from_xyz_rpy(c.origin.xyz.0, c.origin.rpy.0),
                        rgba,
                    })
                })
                .collect()
        } else {
            Vec::new()
        };
        for (written, why, _) in &missing {
            let (path, problem) = match why {
                Unusable::Missing(p) => (p, "not found"),
                Unusable::Collada(p) => (p, "is COLLADA (.dae), which is not read"),
            };
            let shown = std::path::absolute(path).unwrap_or_else(|_| path.clone());
            let consequence = if !visuals.is_empty() {
                "drawing its other visuals".to_string()
            } else if fallback.len() == 1 {
                "using its collision shape".to_string()
            } else if !fallback.is_empty() {
                format!("using its {} collision shapes", fallback.len())
            } else {
                "the link has no visual".to_string()
            };
            warnings.push(format!(
                "link `{}`: visual mesh `{written}` {problem} (resolved to {}); {consequence}",
                link.name,
                shown.display()
            ));
        }
        visuals.extend(fallback);
        out.push(LinkVisuals {
            name: link.name.clone(),
            visuals,
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mesh_paths_resolve_without_ros() {
        let root = std::env::temp_dir().join(format!("dynservo-robot-mesh-{}", std::process::id()));
        let urdf_dir = root.join("my_robot").join("urdf");
        std::fs::create_dir_all(urdf_dir.join("meshes")).unwrap();
        std::fs::create_dir_all(root.join("my_robot").join("meshes")).unwrap();
        std::fs::write(root.join("my_robot/meshes/a.stl"), b"solid").unwrap();
        std::fs::write(urdf_dir.join("meshes/b.stl"), b"solid").unwrap();
        let (p, ok) = resolve_mesh_path("package://my_robot/meshes/a.stl", &urdf_dir);
        assert!(ok && p == root.join("my_robot/meshes/a.stl"), "{p:?}");
        let (p, ok) = resolve_mesh_path("meshes/b.stl", &urdf_dir);
        assert!(ok && p == urdf_dir.join("meshes/b.stl"));
        let (p, ok) = resolve_mesh_path("package://other/none.stl", &urdf_dir);
        assert!(!ok && p == urdf_dir.join("none.stl"));
        let abs = urdf_dir.join("meshes/b.stl");
        let (p, ok) =
            resolve_mesh_path(&format!("file://{}", abs.display()), Path::new("/nowhere"));
        assert!(ok && p == abs);
        std::fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn package_meshes_resolve_in_share_and_description_layouts() {
        let root =
            std::env::temp_dir().join(format!("dynservo-robot-layouts-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let write = |rel: &str| {
            let p = root.join(rel);
            std::fs::create_dir_all(p.parent().unwrap()).unwrap();
            std::fs::write(&p, b"solid").unwrap();
            p
        };
        // An installed prefix: `install/share/PKG/...`, the URDF elsewhere
        // under `install/` (or in the prefix itself).
        let share = write("install/share/arm_support/meshes/visual/link_1.stl");
        let urdf_dir = root.join("install/lib/my_cell/urdf");
        std::fs::create_dir_all(&urdf_dir).unwrap();
        let file = "package://arm_support/meshes/visual/link_1.stl";
        assert_eq!(resolve_mesh_path(file, &urdf_dir), (share.clone(), true));
        assert_eq!(
            resolve_mesh_path(file, &root.join("install")),
            (share, true)
        );
        // A source checkout whose folder carries `_description`: package
        // `arm` in `src/arm_description/`, the URDF inside it or beside it.
        let desc = write("src/arm_description/meshes/link_2.stl");
        let inside = root.join("src/arm_description/urdf");
        std::fs::create_dir_all(&inside).unwrap();
        let file = "package://arm/meshes/link_2.stl";
        assert_eq!(resolve_mesh_path(file, &inside), (desc.clone(), true));
        assert_eq!(resolve_mesh_path(file, &root.join("src")), (desc, true));
        // The package folder containing the URDF wins over a farther
        // `share/PKG` of the same name.
        let own = write("src/arm_description/meshes/visual/link_1.stl");
        let _far = write("share/arm_description/meshes/visual/link_1.stl");
        let file = "package://arm_description/meshes/visual/link_1.stl";
        assert_eq!(resolve_mesh_path(file, &inside), (own, true));
        // Nothing there: not found, reported against the URDF's directory.
        let (p, ok) = resolve_mesh_path("package://nothing/meshes/x.stl", &inside);
        assert!(!ok && p == inside.join("meshes/x.stl"), "{p:?}");
        // A relative URDF directory is walked up through its absolute form.
        let cands = package_candidates("p", "m.stl", Path::new("rel/dir"));
        assert!(cands.contains(&Path::new("rel/dir/share/p/m.stl").to_path_buf()));
        assert!(cands.iter().any(|c| c.is_absolute()), "{cands:?}");
        std::fs::remove_dir_all(&root).unwrap();
    }
}
