//! Camera-space clipping and triangle setup.
//!
//! Triangles are clipped in camera space (before the perspective divide)
//! against the near plane `z = near` — the floor extends behind the camera —
//! and against a guard band one image size beyond each image border, which
//! keeps projected coordinates small enough for exact-enough `f32` edge
//! functions. Intersections are always computed from the inside vertex to
//! the outside one, so an edge shared by two triangles is clipped to the same
//! point in both (no cracks).

/// A vertex in camera space with its attributes: texture coordinates
/// (level-0 texels) and shaded gray level.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CamVert {
    /// Camera-frame position (m).
    pub p: [f32; 3],
    /// Texture u (texels).
    pub u: f32,
    /// Texture v (texels).
    pub v: f32,
    /// Shaded gray level (albedo × Lambert).
    pub s: f32,
}

impl CamVert {
    #[inline]
    fn lerp(a: &CamVert, b: &CamVert, t: f32) -> CamVert {
        let l = |x: f32, y: f32| x + (y - x) * t;
        CamVert {
            p: [l(a.p[0], b.p[0]), l(a.p[1], b.p[1]), l(a.p[2], b.p[2])],
            u: l(a.u, b.u),
            v: l(a.v, b.v),
            s: l(a.s, b.s),
        }
    }
}

/// A clipping half-space `n · p + w ≥ 0` in camera space.
pub type Plane = [f32; 4];

#[inline]
fn dist(pl: &Plane, p: &[f32; 3]) -> f32 {
    pl[0] * p[0] + pl[1] * p[1] + pl[2] * p[2] + pl[3]
}

/// The clipping planes: near, then the guard band left, right, top, bottom.
#[allow(clippy::too_many_arguments)]
pub fn clip_planes(
    w: f32,
    h: f32,
    fx: f32,
    fy: f32,
    cx: f32,
    cy: f32,
    near: f32,
    guard: f32,
) -> [Plane; 5] {
    [
        [0.0, 0.0, 1.0, -near],
        [fx, 0.0, cx + guard, 0.0],
        [-fx, 0.0, w + guard - cx, 0.0],
        [0.0, fy, cy + guard, 0.0],
        [0.0, -fy, h + guard - cy, 0.0],
    ]
}

/// Bit `i` set when `p` is outside plane `i`.
#[inline]
pub fn outcode(planes: &[Plane], p: &[f32; 3]) -> u32 {
    let mut c = 0;
    for (i, pl) in planes.iter().enumerate() {
        if dist(pl, p) < 0.0 {
            c |= 1 << i;
        }
    }
    c
}

/// Maximum number of vertices of a triangle clipped by five planes.
#[cfg(test)]
pub const MAX_POLY: usize = 8;

/// Clips the polygon `poly[..n]` against the planes selected by `mask`
/// (Sutherland–Hodgman); returns the new vertex count (0 when culled).
/// Each plane adds at most one vertex to a convex polygon; beyond `N`
/// vertices are dropped.
pub fn clip_polygon<const N: usize>(
    planes: &[Plane],
    mask: u32,
    poly: &mut [CamVert; N],
    mut n: usize,
) -> usize {
    let mut tmp = [CamVert::default(); N];
    for (i, pl) in planes.iter().enumerate() {
        if mask & (1 << i) == 0 || n == 0 {
            continue;
        }
        let mut m = 0;
        for k in 0..n {
            let cur = poly[k];
            let prev = poly[(k + n - 1) % n];
            let dc = dist(pl, &cur.p);
            let dp = dist(pl, &prev.p);
            let (cin, pin) = (dc >= 0.0, dp >= 0.0);
            if cin != pin && m < N {
                // From the inside vertex towards the outside one.
                let (a, b, da, db) = if pin {
                    (prev, cur, dp, dc)
                } else {
                    (cur, prev, dc, dp)
                };
                tmp[m] = CamVert::lerp(&a, &b, da / (da - db));
                m += 1;
            }
            if cin && m < N {
                tmp[m] = cur;
                m += 1;
            }
        }
        poly[..m].copy_from_slice(&tmp[..m]);
        n = m;
    }
    n
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: f32, y: f32, z: f32) -> CamVert {
        CamVert {
            p: [x, y, z],
            u: x,
            v: y,
            s: z,
        }
    }

    #[test]
    fn near_clipping_keeps_the_front_part() {
        let planes = clip_planes(100.0, 100.0, 100.0, 100.0, 50.0, 50.0, 0.1, 100.0);
        let mut poly = [CamVert::default(); MAX_POLY];
        poly[0] = v(0.0, 0.0, -1.0);
        poly[1] = v(0.2, 0.0, 1.0);
        poly[2] = v(0.0, 0.2, 1.0);
        let n = clip_polygon(&planes, 1, &mut poly, 3);
        assert_eq!(n, 4);
        for p in &poly[..n] {
            assert!(p.p[2] >= 0.1 - 1e-6);
            // Attributes interpolate linearly with position.
            assert!((p.s - p.p[2]).abs() < 1e-6 && (p.u - p.p[0]).abs() < 1e-6);
        }
        let mut poly2 = poly;
        poly2[0] = v(0.0, 0.0, -1.0);
        poly2[1] = v(0.2, 0.0, -1.0);
        poly2[2] = v(0.0, 0.2, -1.0);
        assert_eq!(clip_polygon(&planes, 1, &mut poly2, 3), 0);
        assert_eq!(outcode(&planes, &[0.0, 0.0, -1.0]) & 1, 1);
    }
}
