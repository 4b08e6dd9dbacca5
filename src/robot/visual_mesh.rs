//! The URDF visuals as solid triangle meshes, for the recording's 3D view:
//! boxes, cylinders, capsules and spheres are tessellated here (with outward
//! normals), mesh files (STL, COLLADA, OBJ) are read with `mesh-loader` and
//! scaled by the URDF `scale`.
//!
//! Frames: every mesh is in its visual frame (URDF conventions, cylinders and
//! capsules along local z); the caller places it with the visual's `origin`.

use super::visuals::VisualShape;
use std::f64::consts::{PI, TAU};

/// A triangle mesh of one visual, in its visual frame.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct VisualMesh {
    /// Vertex positions, metres.
    pub positions: Vec<[f32; 3]>,
    /// Unit vertex normals (outward).
    pub normals: Vec<[f32; 3]>,
    /// Triangles, counter-clockwise seen from outside.
    pub triangles: Vec<[u32; 3]>,
    /// The file's own colour (an OBJ's MTL diffuse colour), RGBA in [0, 1],
    /// when it has one; the URDF material, when given, takes precedence.
    pub rgba: Option<[f32; 4]>,
}

/// Reads a file for `mesh-loader`: embedded files of the built-in robots
/// (`builtin:NAME/...`, see [`super::builtin`]) or the file system.
fn read_mesh_file(path: &std::path::Path) -> std::io::Result<Vec<u8>> {
    let text = path.to_string_lossy();
    if text.starts_with("builtin:") {
        return super::builtin::file(&text)
            .map(<[u8]>::to_vec)
            .ok_or_else(|| {
                std::io::Error::new(std::io::ErrorKind::NotFound, "no such built-in file")
            });
    }
    std::fs::read(path)
}

/// Segments around a cylinder, capsule or sphere.
const SEGMENTS: usize = 32;
/// Rings from pole to pole of a sphere (and of both capsule caps together).
const RINGS: usize = 16;

impl VisualMesh {
    fn vertex(&mut self, p: [f64; 3], n: [f64; 3]) -> u32 {
        self.positions.push(p.map(|x| x as f32));
        self.normals.push(n.map(|x| x as f32));
        (self.positions.len() - 1) as u32
    }

    /// A box of full side lengths `size`, centred on the origin: 24 vertices
    /// (flat normals per face), 12 triangles.
    pub fn cuboid(size: [f64; 3]) -> Self {
        let h = size.map(|s| 0.5 * s);
        let mut m = Self::default();
        // For each axis and sign: the face normal, then two in-face axes
        // (u, v) with u × v = n, so that (0, 1, 2), (0, 2, 3) wind outward.
        for axis in 0..3 {
            for sign in [1.0, -1.0] {
                let (u_axis, v_axis) = ((axis + 1) % 3, (axis + 2) % 3);
                let mut n = [0.0; 3];
                n[axis] = sign;
                let corner = |a: f64, b: f64| {
                    let mut p = [0.0; 3];
                    p[axis] = sign * h[axis];
                    p[u_axis] = a * h[u_axis];
                    p[v_axis] = b * h[v_axis] * sign;
                    p
                };
                let i = m.vertex(corner(-1.0, -1.0), n);
                m.vertex(corner(1.0, -1.0), n);
                m.vertex(corner(1.0, 1.0), n);
                m.vertex(corner(-1.0, 1.0), n);
                m.triangles.push([i, i + 1, i + 2]);
                m.triangles.push([i, i + 2, i + 3]);
            }
        }
        m
    }

    /// A cylinder of `radius` and full `length` along z, centred on the
    /// origin, with flat caps.
    pub fn cylinder(radius: f64, length: f64) -> Self {
        let mut m = Self::default();
        let h = 0.5 * length;
        let ring = |k: usize| {
            let t = TAU * k as f64 / SEGMENTS as f64;
            (t.cos(), t.sin())
        };
        // The side: a strip of quads with radial normals.
        let base = m.positions.len() as u32;
        for k in 0..=SEGMENTS {
            let (c, s) = ring(k);
            m.vertex([radius * c, radius * s, -h], [c, s, 0.0]);
            m.vertex([radius * c, radius * s, h], [c, s, 0.0]);
        }
        for k in 0..SEGMENTS as u32 {
            let (b0, t0, b1, t1) = (
                base + 2 * k,
                base + 2 * k + 1,
                base + 2 * k + 2,
                base + 2 * k + 3,
            );
            m.triangles.push([b0, b1, t1]);
            m.triangles.push([b0, t1, t0]);
        }
        // The caps: fans around their centres.
        for (z, nz) in [(h, 1.0), (-h, -1.0)] {
            let centre = m.vertex([0.0, 0.0, z], [0.0, 0.0, nz]);
            let first = m.positions.len() as u32;
            for k in 0..SEGMENTS {
                let (c, s) = ring(k);
                m.vertex([radius * c, radius * s, z], [0.0, 0.0, nz]);
            }
            for k in 0..SEGMENTS as u32 {
                let (a, b) = (first + k, first + (k + 1) % SEGMENTS as u32);
                m.triangles.push(if nz > 0.0 {
                    [centre, a, b]
                } else {
                    [centre, b, a]
                });
            }
        }
        m
    }

    /// A capsule along z: a cylinder of `length` between the centres of two
    /// hemispheres of `radius` (a sphere when `length` is 0).
    pub fn capsule(radius: f64, length: f64) -> Self {
        let mut m = Self::default();
        let h = 0.5 * length;
        // Rings from the south pole (i = 0) to the north pole (i = RINGS);
        // the lower half is shifted by −h, the upper half by +h, and the
        // equator is doubled so the cylinder part gets its own band.
        let mut rows = Vec::with_capacity(RINGS + 2);
        for i in 0..=RINGS {
            let phi = -0.5 * PI + PI * i as f64 / RINGS as f64;
            if i == RINGS / 2 {
                rows.push((phi, -h));
                rows.push((phi, h));
            } else {
                rows.push((phi, if i < RINGS / 2 { -h } else { h }));
            }
        }
        for &(phi, dz) in &rows {
            for k in 0..=SEGMENTS {
                let t = TAU * k as f64 / SEGMENTS as f64;
                let n = [phi.cos() * t.cos(), phi.cos() * t.sin(), phi.sin()];
                m.vertex([radius * n[0], radius * n[1], radius * n[2] + dz], n);
            }
        }
        let stride = (SEGMENTS + 1) as u32;
        for r in 0..(rows.len() - 1) as u32 {
            for k in 0..SEGMENTS as u32 {
                let (a, b) = (r * stride + k, r * stride + k + 1);
                let (c, d) = (a + stride, b + stride);
                // Skip the degenerate triangles at the poles.
                if r != 0 {
                    m.triangles.push([a, b, d]);
                }
                if r + 2 != rows.len() as u32 {
                    m.triangles.push([a, d, c]);
                }
            }
        }
        m
    }

    /// A sphere of `radius` centred on the origin.
    pub fn sphere(radius: f64) -> Self {
        Self::capsule(radius, 0.0)
    }

    /// Reads a mesh file (STL, binary or ASCII, or OBJ with its MTL, by
    /// extension; COLLADA too, though the URDF loader does not hand `.dae`
    /// visuals here) and scales it per axis. All the file's meshes are
    /// merged; missing normals are computed from the faces. Paths
    /// `builtin:NAME/...` are read from the embedded robots.
    pub fn from_file(path: &std::path::Path, scale: [f64; 3]) -> Result<Self, String> {
        let scene = mesh_loader::Loader::default()
            .load_with_reader(path, read_mesh_file)
            .map_err(|e| format!("cannot read mesh {}: {e}", path.display()))?;
        Self::from_scene(&scene, scale)
            .map_err(|e| format!("cannot read mesh {}: {e}", path.display()))
    }

    /// Reads mesh bytes whose format is given by `name`'s extension (see
    /// [`VisualMesh::from_file`]).
    pub fn from_bytes(bytes: &[u8], name: &str, scale: [f64; 3]) -> Result<Self, String> {
        let scene = mesh_loader::Loader::default()
            .load_from_slice(bytes, name)
            .map_err(|e| format!("cannot read mesh {name}: {e}"))?;
        Self::from_scene(&scene, scale).map_err(|e| format!("cannot read mesh {name}: {e}"))
    }

    fn from_scene(scene: &mesh_loader::Scene, scale: [f64; 3]) -> Result<Self, String> {
        let mut m = Self::default();
        for mesh in &scene.meshes {
            let base = m.positions.len() as u32;
            let n = mesh.vertices.len() as u32;
            for v in &mesh.vertices {
                m.positions
                    .push([0, 1, 2].map(|i| (v[i] as f64 * scale[i]) as f32));
            }
            for f in &mesh.faces {
                if f.iter().any(|&i| i >= n) {
                    return Err(format!("face {f:?} indexes past {n} vertices"));
                }
                m.triangles.push(f.map(|i| base + i));
            }
            if mesh.normals.len() == mesh.vertices.len() {
                // A negative scale mirrors the mesh: normals follow the
                // inverse transpose, which for a diagonal scale is 1/s.
                for nv in &mesh.normals {
                    let v = [0, 1, 2].map(|i| nv[i] as f64 / scale[i]);
                    m.normals.push(normalized(v));
                }
            } else {
                m.normals
                    .extend(std::iter::repeat_n([0.0; 3], mesh.vertices.len()));
                m.face_normals_from(base as usize);
            }
        }
        if m.positions.iter().flatten().any(|x| !x.is_finite()) {
            return Err("non-finite vertex coordinates".into());
        }
        if m.triangles.is_empty() {
            return Err("no triangles".into());
        }
        m.rgba = scene
            .materials
            .iter()
            .find_map(|mat| mat.color.diffuse)
            .filter(|c| c.iter().all(|x| x.is_finite()))
            .map(|c| c.map(|x| x.clamp(0.0, 1.0)));
        Ok(m)
    }

    /// Area-weighted vertex normals from the faces, for vertices `first..`.
    fn face_normals_from(&mut self, first: usize) {
        let mut acc = vec![[0.0f64; 3]; self.positions.len() - first];
        for t in &self.triangles {
            if (t[0] as usize) < first {
                continue;
            }
            let p = t.map(|i| self.positions[i as usize].map(|x| x as f64));
            let e1 = [0, 1, 2].map(|i| p[1][i] - p[0][i]);
            let e2 = [0, 1, 2].map(|i| p[2][i] - p[0][i]);
            let c = [
                e1[1] * e2[2] - e1[2] * e2[1],
                e1[2] * e2[0] - e1[0] * e2[2],
                e1[0] * e2[1] - e1[1] * e2[0],
            ];
            for &i in t {
                let a = &mut acc[i as usize - first];
                for k in 0..3 {
                    a[k] += c[k];
                }
            }
        }
        for (i, a) in acc.into_iter().enumerate() {
            self.normals[first + i] = normalized(a);
        }
    }
}

fn normalized(v: [f64; 3]) -> [f32; 3] {
    let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    if l > 0.0 && l.is_finite() {
        v.map(|x| (x / l) as f32)
    } else {
        [0.0, 0.0, 1.0]
    }
}

impl VisualShape {
    /// This shape as a solid triangle mesh in its visual frame (mesh files
    /// are read here).
    pub fn tessellate(&self) -> Result<VisualMesh, String> {
        Ok(match self {
            VisualShape::Box { size } => VisualMesh::cuboid(*size),
            VisualShape::Cylinder { radius, length } => VisualMesh::cylinder(*radius, *length),
            VisualShape::Capsule { radius, length } => VisualMesh::capsule(*radius, *length),
            VisualShape::Sphere { radius } => VisualMesh::sphere(*radius),
            VisualShape::Mesh { path, scale, .. } => VisualMesh::from_file(path, *scale)?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Volume by the divergence theorem: positive only if every triangle
    /// winds outward, and equal to the solid's volume if the mesh is closed.
    fn volume(m: &VisualMesh) -> f64 {
        m.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| m.positions[i as usize].map(|x| x as f64));
                (a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
                    + a[2] * (b[0] * c[1] - b[1] * c[0]))
                    / 6.0
            })
            .sum()
    }

    /// Every normal points away from the centre of the shape (convex solids).
    fn normals_point_out(m: &VisualMesh) -> bool {
        m.positions.iter().zip(&m.normals).all(|(p, n)| {
            let d = p[0] * n[0] + p[1] * n[1] + p[2] * n[2];
            let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            d >= -1e-6 && (len - 1.0).abs() < 1e-5
        })
    }

    #[test]
    fn primitives_are_closed_outward_solids_of_the_right_volume() {
        let b = VisualMesh::cuboid([0.3, 0.2, 0.1]);
        assert_eq!((b.positions.len(), b.triangles.len()), (24, 12));
        assert!((volume(&b) - 0.006).abs() < 1e-9, "{}", volume(&b));
        assert!(normals_point_out(&b));

        let c = VisualMesh::cylinder(0.05, 0.12);
        // A 32-gon prism: area (n/2) r² sin(2π/n).
        let prism = 16.0 * 0.05f64.powi(2) * (TAU / 32.0).sin() * 0.12;
        assert!(
            (volume(&c) - prism).abs() < 1e-7,
            "{} vs {prism}",
            volume(&c)
        );
        assert!(normals_point_out(&c));

        let s = VisualMesh::sphere(0.1);
        let ball = 4.0 / 3.0 * PI * 1e-3;
        assert!(
            volume(&s) > 0.95 * ball && volume(&s) < ball,
            "{}",
            volume(&s)
        );
        assert!(normals_point_out(&s));

        let k = VisualMesh::capsule(0.1, 0.3);
        let pill = ball + PI * 0.01 * 0.3;
        assert!(
            volume(&k) > 0.95 * pill && volume(&k) < pill,
            "{}",
            volume(&k)
        );
        let z = k.positions.iter().map(|p| p[2]).fold(f32::MIN, f32::max);
        assert!((z - 0.25).abs() < 1e-6);
    }

    #[test]
    fn mesh_files_are_read_scaled_with_normals() {
        // An ASCII STL tetrahedron without usable normals, and an OBJ quad.
        let stl = b"solid t
facet normal 0 0 0
outer loop
vertex 0 0 0
vertex 0 1 0
vertex 1 0 0
endloop
endfacet
facet normal 0 0 0
outer loop
vertex 0 0 0
vertex 1 0 0
vertex 0 0 1
endloop
endfacet
facet normal 0 0 0
outer loop
vertex 0 0 0
vertex 0 0 1
vertex 0 1 0
endloop
endfacet
facet normal 0 0 0
outer loop
vertex 1 0 0
vertex 0 1 0
vertex 0 0 1
endloop
endfacet
endsolid t
";
        let m = VisualMesh::from_bytes(stl, "t.stl", [2.0, 2.0, 2.0]).unwrap();
        assert_eq!(m.triangles.len(), 4);
        assert!((volume(&m) - 8.0 / 6.0).abs() < 1e-5, "{}", volume(&m));
        assert!(m
            .normals
            .iter()
            .all(|n| (n[0] * n[0] + n[1] * n[1] + n[2] * n[2] - 1.0).abs() < 1e-5));
        let obj = b"v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n";
        let q = VisualMesh::from_bytes(obj, "q.obj", [1.0, 3.0, 1.0]).unwrap();
        assert_eq!(q.triangles.len(), 2);
        assert!(q.positions.iter().any(|p| p[1] == 3.0));
        let err = VisualMesh::from_bytes(b"\x00\x01garbage", "g.dae", [1.0; 3]).unwrap_err();
        assert!(err.contains("g.dae"), "{err}");
    }

    #[test]
    fn obj_files_bring_their_mtl_colour_and_stl_may_be_binary() {
        let dir = std::env::temp_dir().join(format!("dynservo-obj-mtl-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("red.mtl"), "newmtl red\nKd 0.8 0.1 0.2\n").unwrap();
        std::fs::write(
            dir.join("q.obj"),
            "mtllib red.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nusemtl red\nf 1 2 3\n",
        )
        .unwrap();
        let m = VisualMesh::from_file(&dir.join("q.obj"), [1.0; 3]).unwrap();
        let c = m.rgba.unwrap();
        assert!(
            (c[0] - 0.8).abs() < 1e-6 && (c[1] - 0.1).abs() < 1e-6 && (c[2] - 0.2).abs() < 1e-6,
            "{c:?}"
        );
        // Binary STL: 80-byte header, a count, 50 bytes a triangle.
        let mut stl = vec![0u8; 80];
        stl.extend_from_slice(&1u32.to_le_bytes());
        for v in [
            [0.0f32, 0.0, 1.0],
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
        ] {
            for x in v {
                stl.extend_from_slice(&x.to_le_bytes());
            }
        }
        stl.extend_from_slice(&[0, 0]);
        std::fs::write(dir.join("b.stl"), &stl).unwrap();
        let b = VisualMesh::from_file(&dir.join("b.stl"), [2.0; 3]).unwrap();
        assert_eq!(b.triangles.len(), 1);
        assert!(b.positions.iter().any(|p| p[0] == 2.0));
        assert!(b.rgba.is_none());
        // An embedded robot's mesh, through its own reader (OBJ + MTL).
        let panda = VisualMesh::from_file(
            std::path::Path::new("builtin:panda/meshes/visual/link1.obj"),
            [1.0; 3],
        )
        .unwrap();
        assert!(panda.triangles.len() > 1000 && panda.rgba.is_some());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
