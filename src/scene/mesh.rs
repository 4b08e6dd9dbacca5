//! Triangle meshes of the scene's shapes: the floor grid, boxes and upright
//! cylinders. Used by the renderer (with normals and surface coordinates for
//! texturing) and by the recorder (static geometry in the 3D view).
//!
//! Winding: triangles are counter-clockwise seen from outside (the right-hand
//! normal points out of the solid / up from the floor).

use glam::{DQuat, DVec3};

/// A triangle mesh with per-vertex attributes.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MeshData {
    /// Entity-like name (`floor`, `clutter/3`, `moving_box`).
    pub name: String,
    /// Object id of every pixel this mesh covers in the id buffer
    /// (see [`crate::scene::FLOOR_ID`], [`crate::scene::MOVING_BOX_ID`]).
    pub object_id: u16,
    /// Vertex positions in metres (world frame, except the moving box: its local frame).
    pub positions: Vec<[f32; 3]>,
    /// Unit vertex normals, same frame as the positions.
    pub normals: Vec<[f32; 3]>,
    /// Surface coordinates in metres (texture mapping: a face-local 2D chart).
    pub surface_m: Vec<[f32; 2]>,
    /// Per-vertex gray level (0–255), the object's albedo.
    pub gray: Vec<f32>,
    /// Triangles as vertex indices, counter-clockwise seen from outside.
    pub triangles: Vec<[u32; 3]>,
}

impl MeshData {
    fn empty(name: &str, object_id: u16) -> Self {
        Self {
            name: name.to_string(),
            object_id,
            ..Default::default()
        }
    }

    fn push(&mut self, p: DVec3, n: DVec3, s: [f64; 2], gray: f64) -> u32 {
        self.positions.push([p.x as f32, p.y as f32, p.z as f32]);
        self.normals.push([n.x as f32, n.y as f32, n.z as f32]);
        self.surface_m.push([s[0] as f32, s[1] as f32]);
        self.gray.push(gray as f32);
        (self.positions.len() - 1) as u32
    }

    /// Applies a rigid transform (positions and normals) in place.
    pub fn transform(&mut self, rotation: DQuat, translation: DVec3) {
        for (p, n) in self.positions.iter_mut().zip(self.normals.iter_mut()) {
            let q = rotation * DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64) + translation;
            let m = rotation * DVec3::new(n[0] as f64, n[1] as f64, n[2] as f64);
            *p = [q.x as f32, q.y as f32, q.z as f32];
            *n = [m.x as f32, m.y as f32, m.z as f32];
        }
    }
}

/// The floor square `[-h, h]²` on z = 0 as a grid of `cells × cells` quads
/// (a grid keeps triangles small enough to be culled and clipped cheaply).
pub fn floor_mesh(half_size: f64, cells: u32, gray: f64, object_id: u16) -> MeshData {
    let mut m = MeshData::empty("floor", object_id);
    let n = cells.max(1);
    let step = 2.0 * half_size / n as f64;
    for j in 0..=n {
        for i in 0..=n {
            let (x, y) = (-half_size + i as f64 * step, -half_size + j as f64 * step);
            m.push(DVec3::new(x, y, 0.0), DVec3::Z, [x, y], gray);
        }
    }
    let w = n + 1;
    for j in 0..n {
        for i in 0..n {
            let a = j * w + i;
            let (b, c, d) = (a + 1, a + w + 1, a + w);
            m.triangles.push([a, b, c]);
            m.triangles.push([a, c, d]);
        }
    }
    m
}

/// An axis-aligned box centred on the origin of its local frame.
pub fn box_mesh(name: &str, half: DVec3, gray: f64, object_id: u16) -> MeshData {
    let mut m = MeshData::empty(name, object_id);
    // For each face: outward normal and two in-face axes (u, v) with u × v = n.
    let faces = [
        (DVec3::X, DVec3::Y, DVec3::Z),
        (DVec3::NEG_X, DVec3::Z, DVec3::Y),
        (DVec3::Y, DVec3::Z, DVec3::X),
        (DVec3::NEG_Y, DVec3::X, DVec3::Z),
        (DVec3::Z, DVec3::X, DVec3::Y),
        (DVec3::NEG_Z, DVec3::Y, DVec3::X),
    ];
    for (n, u, v) in faces {
        let c = n * half.dot(n.abs());
        let hu = half.dot(u.abs());
        let hv = half.dot(v.abs());
        let base = m.positions.len() as u32;
        for (su, sv) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
            let p = c + u * (su * hu) + v * (sv * hv);
            m.push(p, n, [su * hu, sv * hv], gray);
        }
        m.triangles.push([base, base + 1, base + 2]);
        m.triangles.push([base, base + 2, base + 3]);
    }
    m
}

/// An upright cylinder (axis = local z) centred on its local origin, with
/// `segments` side facets (smooth normals) and both caps.
pub fn cylinder_mesh(
    name: &str,
    radius: f64,
    half_height: f64,
    segments: u32,
    gray: f64,
    object_id: u16,
) -> MeshData {
    let mut m = MeshData::empty(name, object_id);
    let s = segments.max(3);
    for k in 0..=s {
        let a = std::f64::consts::TAU * k as f64 / s as f64;
        let n = DVec3::new(a.cos(), a.sin(), 0.0);
        let arc = a * radius;
        m.push(
            n * radius - DVec3::Z * half_height,
            n,
            [arc, -half_height],
            gray,
        );
        m.push(
            n * radius + DVec3::Z * half_height,
            n,
            [arc, half_height],
            gray,
        );
    }
    for k in 0..s {
        let (b0, t0, b1, t1) = (2 * k, 2 * k + 1, 2 * k + 2, 2 * k + 3);
        m.triangles.push([b0, b1, t1]);
        m.triangles.push([b0, t1, t0]);
    }
    for (z, n) in [(half_height, DVec3::Z), (-half_height, DVec3::NEG_Z)] {
        let centre = m.push(DVec3::new(0.0, 0.0, z), n, [0.0, 0.0], gray);
        let ring = m.positions.len() as u32;
        for k in 0..s {
            let a = std::f64::consts::TAU * k as f64 / s as f64;
            let (x, y) = (radius * a.cos(), radius * a.sin());
            m.push(DVec3::new(x, y, z), n, [x, y], gray);
        }
        for k in 0..s {
            let (p, q) = (ring + k, ring + (k + 1) % s);
            if n.z > 0.0 {
                m.triangles.push([centre, p, q]);
            } else {
                m.triangles.push([centre, q, p]);
            }
        }
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(p: [f32; 3]) -> DVec3 {
        DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64)
    }

    /// Every triangle's right-hand normal agrees with its vertex normals.
    fn assert_outward(m: &MeshData) {
        for t in &m.triangles {
            let (a, b, c) = (
                v(m.positions[t[0] as usize]),
                v(m.positions[t[1] as usize]),
                v(m.positions[t[2] as usize]),
            );
            let face = (b - a).cross(c - a);
            assert!(face.length() > 0.0);
            for &i in t {
                assert!(
                    face.dot(v(m.normals[i as usize])) > 0.0,
                    "{} triangle {t:?} inward",
                    m.name
                );
            }
        }
    }

    #[test]
    fn meshes_are_closed_outward_and_sized() {
        let b = box_mesh("b", DVec3::new(0.1, 0.2, 0.3), 100.0, 1);
        assert_eq!((b.positions.len(), b.triangles.len()), (24, 12));
        assert_outward(&b);
        let max_z = b.positions.iter().map(|p| p[2]).fold(f32::MIN, f32::max);
        assert!((max_z - 0.3).abs() < 1e-7);
        let c = cylinder_mesh("c", 0.05, 0.1, 16, 100.0, 2);
        assert_eq!(c.triangles.len(), 16 * 4);
        assert_outward(&c);
        let f = floor_mesh(2.0, 4, 100.0, 0);
        assert_eq!(f.triangles.len(), 32);
        assert_outward(&f);
        let area: f64 = f
            .triangles
            .iter()
            .map(|t| {
                let (a, b, c) = (
                    v(f.positions[t[0] as usize]),
                    v(f.positions[t[1] as usize]),
                    v(f.positions[t[2] as usize]),
                );
                0.5 * (b - a).cross(c - a).length()
            })
            .sum();
        assert!((area - 16.0).abs() < 1e-9);
    }
}
