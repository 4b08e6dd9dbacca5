//! Triangle setup and tiled rasterization with multisampled coverage.
//!
//! The image is processed in [`TILE`]×[`TILE`] tiles whose sample buffers stay
//! in cache. Per triangle and tile, every pixel of each row's conservative
//! span is tested with exact edge functions:
//! - at the pixel centre, for the depth and object-id buffers (ground truth
//!   at `(i + 0.5, j + 0.5)`);
//! - at `S` colour samples (1 = centre, 4 = rotated grid), each with its own
//!   depth; the shaded colour, computed once per pixel and triangle at the
//!   pixel centre (perspective-correct texture coordinates, trilinear mip
//!   level from the analytic derivatives of the texture coordinates), is
//!   written to the covered samples. The pixel value is the mean of its
//!   samples, which anti-aliases silhouettes.
//!
//! Edge functions are evaluated directly (not incrementally) with
//! sign-symmetric formulas, so a shared edge gives exactly opposite values in
//! its two triangles and inclusive tests leave no cracks. Depth is tested on
//! `q = 1/z` (affine in screen space; larger = nearer).

use super::clip::CamVert;
use super::texture::{fast_log2, MipTexture};

/// Tile side in pixels.
pub const TILE: usize = 32;

/// Rotated-grid 4× sample offsets from the pixel centre.
pub const RGSS4: [[f32; 2]; 4] = [
    [-0.125, -0.375],
    [0.375, -0.125],
    [0.125, 0.375],
    [-0.375, 0.125],
];

/// A projected triangle ready for rasterization.
#[derive(Debug, Clone, Copy, Default)]
pub struct Setup {
    /// Pixel bounding box `[x0, y0, x1, y1)` clipped to the image.
    pub bbox: [i32; 4],
    /// Edge functions `a x + b y + c` (continuous pixel coordinates), ≥ 0 inside.
    pub edge: [[f64; 3]; 3],
    /// Attribute planes `p0 + px x + py y` for q = 1/z, u q, v q, s q.
    pub plane: [[f64; 3]; 4],
    /// Texture index.
    pub tex: u8,
    /// Texture contrast.
    pub contrast: f32,
    /// Object id.
    pub id: u16,
}

/// Projects a camera-space triangle and builds its setup; `None` when it is
/// back-facing, degenerate or off-screen.
#[allow(clippy::too_many_arguments)]
pub fn setup(
    v: [&CamVert; 3],
    k: [f32; 4],
    w: i32,
    h: i32,
    tex: u8,
    contrast: f32,
    id: u16,
) -> Option<Setup> {
    let [fx, fy, cx, cy] = k;
    let mut x = [0f32; 3];
    let mut y = [0f32; 3];
    let mut at = [[0f64; 3]; 4];
    for i in 0..3 {
        let q = 1.0 / v[i].p[2];
        x[i] = fx * v[i].p[0] * q + cx;
        y[i] = fy * v[i].p[1] * q + cy;
        at[0][i] = q as f64;
        at[1][i] = (v[i].u * q) as f64;
        at[2][i] = (v[i].v * q) as f64;
        at[3][i] = (v[i].s * q) as f64;
    }
    let (x0, y0, x1, y1, x2, y2) = (
        x[0] as f64,
        y[0] as f64,
        x[1] as f64,
        y[1] as f64,
        x[2] as f64,
        y[2] as f64,
    );
    let area = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0);
    // Front faces (counter-clockwise seen from outside) have negative area in
    // the y-down image; flip them to positive orientation.
    if area.is_nan() || area >= -1e-9 {
        return None;
    }
    let order = [0usize, 2, 1];
    let area = -area;
    let bx0 = (x.iter().cloned().fold(f32::MAX, f32::min).floor() as i32).max(0);
    let by0 = (y.iter().cloned().fold(f32::MAX, f32::min).floor() as i32).max(0);
    let bx1 = (x.iter().cloned().fold(f32::MIN, f32::max).ceil() as i32 + 1).min(w);
    let by1 = (y.iter().cloned().fold(f32::MIN, f32::max).ceil() as i32 + 1).min(h);
    if bx0 >= bx1 || by0 >= by1 {
        return None;
    }
    let mut edge = [[0f64; 3]; 3];
    for e in 0..3 {
        let a = order[e];
        let b = order[(e + 1) % 3];
        let (xa, ya, xb, yb) = (x[a] as f64, y[a] as f64, x[b] as f64, y[b] as f64);
        edge[e] = [ya - yb, xb - xa, xa * yb - xb * ya];
    }
    let mut plane = [[0f64; 3]; 4];
    for (p, f) in plane.iter_mut().zip(at.iter()) {
        // Plane through the three (x, y, f) points (orientation-independent).
        let s = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0);
        let px = ((f[1] - f[0]) * (y2 - y0) - (f[2] - f[0]) * (y1 - y0)) / s;
        let py = ((f[2] - f[0]) * (x1 - x0) - (f[1] - f[0]) * (x2 - x0)) / s;
        *p = [f[0] - px * x0 - py * y0, px, py];
    }
    let _ = area;
    Some(Setup {
        bbox: [bx0, by0, bx1, by1],
        edge,
        plane,
        tex,
        contrast,
        id,
    })
}

/// Sample buffers of one tile.
#[derive(Debug, Clone)]
pub struct TileBuf {
    /// Centre q (1/z, 0 = empty).
    pub cq: Vec<f32>,
    /// Centre object id.
    pub cid: Vec<u16>,
    /// Per-sample q.
    pub sq: Vec<f32>,
    /// Per-sample colour.
    pub scol: Vec<f32>,
}

impl TileBuf {
    /// Buffers for `samples` colour samples per pixel.
    pub fn new(samples: usize) -> Self {
        Self {
            cq: vec![0.0; TILE * TILE],
            cid: vec![0; TILE * TILE],
            sq: vec![0.0; TILE * TILE * samples],
            scol: vec![0.0; TILE * TILE * samples],
        }
    }

    /// Clears to "no surface" with the given background id and gray.
    pub fn clear(&mut self, bg_id: u16, bg_gray: f32) {
        self.cq.fill(0.0);
        self.cid.fill(bg_id);
        self.sq.fill(0.0);
        self.scol.fill(bg_gray);
    }
}

/// Per-frame shading constants.
pub struct Shading<'a> {
    /// Textures by index.
    pub textures: &'a [MipTexture],
    /// Level-of-detail bias (log2 of the footprint scale).
    pub lod_bias: f32,
}

/// Rasterizes triangle `t` into the tile at pixel origin `(tx, ty)` of size
/// `tw × th`, with `S` colour samples at `offsets`.
#[allow(clippy::too_many_arguments, clippy::needless_range_loop)]
pub fn raster_tile<const S: usize>(
    t: &Setup,
    tx: i32,
    ty: i32,
    tw: i32,
    th: i32,
    offsets: &[[f32; 2]; S],
    buf: &mut TileBuf,
    sh: &Shading,
) {
    let (txf, tyf) = (tx as f64, ty as f64);
    // Tile-local edge functions (sign-symmetric: shared edges stay exact).
    let mut ea = [0f32; 3];
    let mut eb = [0f32; 3];
    let mut ec = [0f32; 3];
    let mut margin = [0f32; 3];
    let mut d = [[0f32; S]; 3];
    for e in 0..3 {
        let [a, b, c] = t.edge[e];
        ea[e] = a as f32;
        eb[e] = b as f32;
        ec[e] = (a * txf + b * tyf + c) as f32;
        for k in 0..S {
            d[e][k] = ea[e] * offsets[k][0] + eb[e] * offsets[k][1];
            margin[e] = margin[e].max(-d[e][k]);
        }
    }
    let local = |p: &[f64; 3]| -> [f32; 3] {
        [
            (p[0] + p[1] * txf + p[2] * tyf) as f32,
            p[1] as f32,
            p[2] as f32,
        ]
    };
    let pq = local(&t.plane[0]);
    let pu = local(&t.plane[1]);
    let pv = local(&t.plane[2]);
    let ps = local(&t.plane[3]);
    let mut dq = [0f32; S];
    for k in 0..S {
        dq[k] = pq[1] * offsets[k][0] + pq[2] * offsets[k][1];
    }
    let tex = &sh.textures[t.tex as usize];
    let contrast = t.contrast;
    let lod_bias = sh.lod_bias;
    let x_lo = (t.bbox[0] - tx).max(0);
    let x_hi = (t.bbox[2] - tx).min(tw);
    let y_lo = (t.bbox[1] - ty).max(0);
    let y_hi = (t.bbox[3] - ty).min(th);
    let TileBuf { cq, cid, sq, scol } = buf;
    let (cq, cid, sq, scol) = (&mut cq[..], &mut cid[..], &mut sq[..], &mut scol[..]);
    let id = t.id;
    for j in y_lo..y_hi {
        let yl = j as f32 + 0.5;
        let r = [eb[0] * yl + ec[0], eb[1] * yl + ec[1], eb[2] * yl + ec[2]];
        // Conservative span of pixel centres where any sample may be inside.
        let mut lo = x_lo as f32;
        let mut hi = x_hi as f32 - 1.0;
        for e in 0..3 {
            let lim = -margin[e] - 1e-3 - r[e];
            if ea[e] > 0.0 {
                lo = lo.max((lim / ea[e] - 0.5).floor() - 1.0);
            } else if ea[e] < 0.0 {
                hi = hi.min((lim / ea[e] - 0.5).ceil() + 1.0);
            } else if lim > 0.0 {
                hi = -1.0;
            }
        }
        if hi < lo {
            continue;
        }
        let (lo, hi) = (lo.max(x_lo as f32) as i32, hi.min(x_hi as f32 - 1.0) as i32);
        let q_row = pq[0] + pq[2] * yl;
        let u_row = pu[0] + pu[2] * yl;
        let v_row = pv[0] + pv[2] * yl;
        let s_row = ps[0] + ps[2] * yl;
        // Mip level from the exact texture-coordinate derivatives at the
        // middle of the span (the footprint varies little along one tile row).
        let lv = {
            let xl = (lo + hi) as f32 * 0.5 + 0.5;
            let wz = 1.0 / (pq[1] * xl + q_row).max(1e-6);
            let u = (pu[1] * xl + u_row) * wz;
            let v = (pv[1] * xl + v_row) * wz;
            let dudx = (pu[1] - u * pq[1]) * wz;
            let dvdx = (pv[1] - v * pq[1]) * wz;
            let dudy = (pu[2] - u * pq[2]) * wz;
            let dvdy = (pv[2] - v * pq[2]) * wz;
            let rho2 = (dudx * dudx + dvdx * dvdx).max(dudy * dudy + dvdy * dvdy);
            tex.levels(0.5 * fast_log2(rho2.max(1e-12)) + lod_bias)
        };
        let row = j as usize * TILE;
        for i in lo..=hi {
            let xl = i as f32 + 0.5;
            let e0 = ea[0] * xl + r[0];
            let e1 = ea[1] * xl + r[1];
            let e2 = ea[2] * xl + r[2];
            let qc = pq[1] * xl + q_row;
            let p = row + i as usize;
            if (e0 >= 0.0) & (e1 >= 0.0) & (e2 >= 0.0) & (qc > cq[p]) {
                cq[p] = qc;
                cid[p] = id;
            }
            let mut mask = 0u32;
            let sb = p * S;
            let sqp = &mut sq[sb..sb + S];
            for k in 0..S {
                let qk = qc + dq[k];
                let pass = (e0 + d[0][k] >= 0.0)
                    & (e1 + d[1][k] >= 0.0)
                    & (e2 + d[2][k] >= 0.0)
                    & (qk > sqp[k]);
                sqp[k] = if pass { qk } else { sqp[k] };
                mask |= (pass as u32) << k;
            }
            if mask == 0 {
                continue;
            }
            // Perspective-correct attributes at the pixel centre.
            let wz = 1.0 / qc.max(1e-6);
            let u = (pu[1] * xl + u_row) * wz;
            let v = (pv[1] * xl + v_row) * wz;
            let s = (ps[1] * xl + s_row) * wz;
            let col = s * (1.0 + contrast * tex.sample(&lv, u, v));
            let cp = &mut scol[sb..sb + S];
            for k in 0..S {
                cp[k] = if mask & (1 << k) != 0 { col } else { cp[k] };
            }
        }
    }
}
