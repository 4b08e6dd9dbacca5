//! Grouping of a mesh's triangles into surfaces: maximal sets of coplanar
//! triangles whose attributes (texture coordinates, shade, normal) are one
//! affine function of the position. A pixel whose samples are owned by
//! triangles of one surface is shaded once, as an interior pixel: the
//! attribute planes of those triangles are the same function, so the
//! shading does not depend on which of them is used (up to rounding).

/// Attribute values per vertex compared when grouping.
pub const ATTRS: usize = 5;

/// One triangle's plane and affine attribute functions `f(p) = g · p + c`.
struct Key {
    n: [f64; 3],
    d: f64,
    grad: [[f64; 3]; ATTRS],
    c: [f64; ATTRS],
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn key(p: [[f64; 3]; 3], a: [[f32; ATTRS]; 3]) -> Option<Key> {
    let (e1, e2) = (sub(p[1], p[0]), sub(p[2], p[0]));
    let n = [
        e1[1] * e2[2] - e1[2] * e2[1],
        e1[2] * e2[0] - e1[0] * e2[2],
        e1[0] * e2[1] - e1[1] * e2[0],
    ];
    let len = dot(n, n).sqrt();
    let (g11, g12, g22) = (dot(e1, e1), dot(e1, e2), dot(e2, e2));
    let det = g11 * g22 - g12 * g12;
    if !(len > 1e-12 && det > 1e-24) {
        return None;
    }
    let n = n.map(|v| v / len);
    let mut grad = [[0.0; 3]; ATTRS];
    let mut c = [0.0; ATTRS];
    for k in 0..ATTRS {
        let f0 = a[0][k] as f64;
        let (d1, d2) = (a[1][k] as f64 - f0, a[2][k] as f64 - f0);
        // grad = α e1 + β e2 with grad · e1 = d1, grad · e2 = d2.
        let al = (d1 * g22 - d2 * g12) / det;
        let be = (d2 * g11 - d1 * g12) / det;
        grad[k] = [0, 1, 2].map(|i| al * e1[i] + be * e2[i]);
        c[k] = f0 - dot(grad[k], p[0]);
    }
    Some(Key {
        n,
        d: -dot(n, p[0]),
        grad,
        c,
    })
}

fn close(a: f64, b: f64, scale: f64) -> bool {
    (a - b).abs() <= 1e-5 * (scale + a.abs().max(b.abs()))
}

fn same(a: &Key, b: &Key) -> bool {
    let plane = (0..3).all(|i| (a.n[i] - b.n[i]).abs() < 1e-6) && (a.d - b.d).abs() < 1e-6;
    plane
        && (0..ATTRS).all(|k| {
            let s = (0..3).map(|i| a.grad[k][i].abs()).fold(1.0, f64::max);
            (0..3).all(|i| close(a.grad[k][i], b.grad[k][i], s)) && close(a.c[k], b.c[k], s)
        })
}

/// Surface id of every triangle of a mesh (positions and per-vertex
/// attributes), numbered from `first`; returns the ids and the next free id.
/// Degenerate triangles get surfaces of their own.
pub fn surface_ids(
    pos: &[[f32; 3]],
    attrs: &[[f32; ATTRS]],
    tris: &[[u32; 3]],
    first: u32,
) -> (Vec<u32>, u32) {
    let mut reps: Vec<(Key, u32)> = Vec::new();
    let mut next = first;
    let mut ids = Vec::with_capacity(tris.len());
    for t in tris {
        let p = t.map(|i| pos[i as usize].map(|v| v as f64));
        let a = t.map(|i| attrs[i as usize]);
        let id = match key(p, a) {
            Some(k) => match reps.iter().find(|(r, _)| same(r, &k)) {
                Some(&(_, id)) => id,
                None => {
                    reps.push((k, next));
                    next += 1;
                    next - 1
                }
            },
            None => {
                next += 1;
                next - 1
            }
        };
        ids.push(id);
    }
    (ids, next)
}

/// When `tris` exactly tile an axis-aligned rectangle of a plane `z =
/// const` (all counter-clockwise seen from +z, total area equal to the
/// rectangle's, corners among the vertices) — the floor grid — returns two
/// triangles over the same rectangle with the same orientation, built from
/// the corner vertices. Rendering them instead of a surface's grid (whose
/// triangles share one surface, so the image is the same up to rounding)
/// removes the grid's internal edges from rasterization.
pub fn rectangle_cover(pos: &[[f32; 3]], tris: &[[u32; 3]]) -> Option<[[u32; 3]; 2]> {
    let z = pos.first()?[2];
    if tris.len() <= 2
        || pos
            .iter()
            .any(|p| p[2] != z || !p[0].is_finite() || !p[1].is_finite())
    {
        return None;
    }
    let used = || tris.iter().flatten().map(|&i| pos.get(i as usize));
    if used().any(|p| p.is_none()) {
        return None;
    }
    let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for p in used().flatten() {
        x0 = x0.min(p[0] as f64);
        y0 = y0.min(p[1] as f64);
        x1 = x1.max(p[0] as f64);
        y1 = y1.max(p[1] as f64);
    }
    let mut area = 0.0;
    for t in tris {
        let [a, b, c] = t.map(|i| pos[i as usize].map(|v| v as f64));
        let cross = (b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1]);
        if cross <= 0.0 {
            return None;
        }
        area += 0.5 * cross;
    }
    let rect = (x1 - x0) * (y1 - y0);
    if !(rect > 0.0 && (area - rect).abs() <= 1e-9 * rect) {
        return None;
    }
    let corner = |x: f64, y: f64| {
        tris.iter()
            .flatten()
            .copied()
            .find(|&i| pos[i as usize][0] as f64 == x && pos[i as usize][1] as f64 == y)
    };
    let (a, b, c, d) = (
        corner(x0, y0)?,
        corner(x1, y0)?,
        corner(x1, y1)?,
        corner(x0, y1)?,
    );
    Some([[a, b, c], [a, c, d]])
}

/// When the triangles `tris` (of one surface: coplanar, attributes affine)
/// exactly tile a convex polygon of at most `max_vertices` boundary
/// vertices — a cylinder cap's fan, a box face's two triangles, the floor's
/// cover — returns the polygon's boundary loop in the triangles' winding
/// order. Rasterizing it as one convex polygon gives the same coverage
/// (its boundary edges are the triangles' boundary edges) without the
/// internal edges, whose pixels the triangles would each test.
pub fn convex_polygon(
    pos: &[[f32; 3]],
    tris: &[[u32; 3]],
    max_vertices: usize,
) -> Option<Vec<u32>> {
    if tris.len() < 2 {
        return None;
    }
    let p = |i: u32| pos.get(i as usize).map(|v| v.map(|c| c as f64));
    // Directed edges; the boundary is those whose reverse is absent.
    let mut directed: Vec<(u32, u32)> = Vec::with_capacity(3 * tris.len());
    for t in tris {
        for k in 0..3 {
            directed.push((t[k], t[(k + 1) % 3]));
        }
    }
    let boundary: Vec<(u32, u32)> = directed
        .iter()
        .copied()
        .filter(|&(a, b)| !directed.contains(&(b, a)))
        .collect();
    if boundary.len() < 3 || boundary.len() > max_vertices {
        return None;
    }
    // One closed loop through every boundary edge.
    let mut lp = vec![boundary[0].0];
    let mut cur = boundary[0].1;
    while cur != lp[0] {
        if lp.len() > boundary.len() {
            return None;
        }
        let mut next = boundary.iter().filter(|e| e.0 == cur);
        let (Some(&(_, b)), None) = (next.next(), next.next()) else {
            return None;
        };
        lp.push(cur);
        cur = b;
    }
    if lp.len() != boundary.len() {
        return None;
    }
    // Plane normal from the triangles (area-weighted), all the same winding.
    let sub = |a: [f64; 3], b: [f64; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    let cross = |a: [f64; 3], b: [f64; 3]| {
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    };
    let mut nrm = [0.0; 3];
    let mut crosses = Vec::with_capacity(tris.len());
    for t in tris {
        let [a, b, c] = [p(t[0])?, p(t[1])?, p(t[2])?];
        let n = cross(sub(b, a), sub(c, a));
        crosses.push(n);
        nrm = [nrm[0] + n[0], nrm[1] + n[1], nrm[2] + n[2]];
    }
    let len = dot(nrm, nrm).sqrt();
    // (`is_nan` too: a NaN length fails the test.)
    if len.is_nan() || len <= 1e-12 {
        return None;
    }
    let nrm = nrm.map(|v| v / len);
    // Twice the triangles' total area, each counted positive along the normal.
    let mut tri_area = 0.0;
    for n in &crosses {
        let a = dot(*n, nrm);
        if a <= 0.0 {
            return None;
        }
        tri_area += a;
    }
    // The loop turns the same way at every vertex (convex) and encloses
    // the same area (the triangles tile it, no overlap).
    let m = lp.len();
    let v: Vec<[f64; 3]> = lp.iter().map(|&i| p(i)).collect::<Option<_>>()?;
    for k in 0..m {
        let (a, b, c) = (v[k], v[(k + 1) % m], v[(k + 2) % m]);
        if dot(cross(sub(b, a), sub(c, b)), nrm) < -1e-12 * tri_area {
            return None;
        }
    }
    let mut loop_area = 0.0;
    for k in 1..m - 1 {
        loop_area += dot(cross(sub(v[k], v[0]), sub(v[k + 1], v[0])), nrm);
    }
    let mismatch = (loop_area - tri_area).abs();
    if mismatch.is_nan() || mismatch > 1e-6 * tri_area {
        return None;
    }
    Some(lp)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coplanar_affine_triangles_share_a_surface() {
        // A unit square in z = 0 with u = 2x, split in two; a third triangle
        // in the same plane with a different texture mapping; a fourth in
        // another plane.
        let pos = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
        ];
        let at = |u: f32| [u, 0.0, 1.0, 0.0, 0.0];
        let attrs = [at(0.0), at(2.0), at(2.0), at(0.0), at(0.0)];
        let (ids, next) = surface_ids(&pos, &attrs, &[[0, 1, 2], [0, 2, 3]], 7);
        assert_eq!((ids[0], ids[1], next), (7, 7, 8));
        let attrs2 = [at(0.0), at(2.0), at(2.0), at(5.0), at(0.0)];
        let (ids, _) = surface_ids(&pos, &attrs2, &[[0, 1, 2], [0, 2, 3], [0, 1, 4]], 0);
        assert_ne!(ids[0], ids[1]);
        assert_ne!(ids[0], ids[2]);
    }

    #[test]
    fn a_convex_fan_becomes_its_boundary_loop_and_other_shapes_do_not() {
        // A hexagon fan around a centre vertex (index 6), counter-clockwise.
        let mut pos: Vec<[f32; 3]> = (0..6)
            .map(|k| {
                let a = std::f32::consts::TAU * k as f32 / 6.0;
                [a.cos(), a.sin(), 0.25]
            })
            .collect();
        pos.push([0.0, 0.0, 0.25]);
        let fan: Vec<[u32; 3]> = (0..6).map(|k| [6, k, (k + 1) % 6]).collect();
        assert_eq!(convex_polygon(&pos, &fan, 27), Some(vec![0, 1, 2, 3, 4, 5]));
        assert_eq!(convex_polygon(&pos, &fan, 5), None, "too many vertices");
        // A missing triangle leaves a non-convex (notched) outline.
        assert_eq!(convex_polygon(&pos, &fan[..5], 27), None);
        // A flipped triangle, a single triangle: no polygon.
        let mut flipped = fan.clone();
        flipped[2] = [6, 3, 2];
        assert_eq!(convex_polygon(&pos, &flipped, 27), None);
        assert_eq!(convex_polygon(&pos, &fan[..1], 27), None);
        // An L-shaped union of three unit squares is not convex.
        let l: Vec<[f32; 3]> = [
            [0.0, 0.0],
            [1.0, 0.0],
            [2.0, 0.0],
            [0.0, 1.0],
            [1.0, 1.0],
            [2.0, 1.0],
            [0.0, 2.0],
            [1.0, 2.0],
        ]
        .iter()
        .map(|p| [p[0], p[1], 0.0])
        .collect();
        let lt = [
            [0, 1, 4],
            [0, 4, 3],
            [1, 2, 5],
            [1, 5, 4],
            [3, 4, 7],
            [3, 7, 6],
        ];
        assert_eq!(convex_polygon(&l, &lt, 27), None);
        // Two squares side by side: a convex rectangle (collinear boundary vertices kept).
        assert_eq!(convex_polygon(&l, &lt[..4], 27).map(|v| v.len()), Some(6));
    }

    #[test]
    fn a_tiled_rectangle_is_covered_by_two_triangles() {
        // A 2×1 grid of unit quads on z = 0.5.
        let pos: Vec<[f32; 3]> = (0..6)
            .map(|k| [(k % 3) as f32, (k / 3) as f32, 0.5])
            .collect();
        let tris = [[0, 1, 4], [0, 4, 3], [1, 2, 5], [1, 5, 4]];
        assert_eq!(rectangle_cover(&pos, &tris), Some([[0, 2, 5], [0, 5, 3]]));
        // A hole (one triangle missing) or a flipped triangle: no cover.
        assert_eq!(rectangle_cover(&pos, &tris[..3]), None);
        let flipped = [[0, 1, 4], [0, 3, 4], [1, 2, 5], [1, 5, 4]];
        assert_eq!(rectangle_cover(&pos, &flipped), None);
    }
}
