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
use super::texture::{fast_log2, MipTexture, LANES};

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
    /// Per-sample index of the nearest setup ([`NO_TRI`] = none).
    pub sid: Vec<u32>,
    /// Per-sample colour.
    pub scol: Vec<f32>,
}

/// Sample owner of an uncovered sample.
pub const NO_TRI: u32 = u32::MAX;

impl TileBuf {
    /// Buffers for `samples` colour samples per pixel.
    pub fn new(samples: usize) -> Self {
        Self {
            cq: vec![0.0; TILE * TILE],
            cid: vec![0; TILE * TILE],
            sq: vec![0.0; TILE * TILE * samples],
            sid: vec![NO_TRI; TILE * TILE * samples],
            scol: vec![0.0; TILE * TILE * samples],
        }
    }

    /// Clears to "no surface" with the given background id and gray.
    pub fn clear(&mut self, bg_id: u16, bg_gray: f32) {
        self.cq.fill(0.0);
        self.cid.fill(bg_id);
        self.sq.fill(0.0);
        self.sid.fill(NO_TRI);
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

/// Bin-item flag: the triangle covers the whole tile (see [`classify`]).
pub const FULL_TILE: u32 = 1 << 31;

/// How triangle `t` meets the pixel rectangle `[x0, x1) × [y0, y1)`:
/// `None` when no pixel centre or sample of it can be inside, `Some(true)`
/// when every pixel centre and sample is inside (with a margin of 1/8 pixel
/// times the edge's gradient, far above the rounding of the tile-local
/// edge functions), `Some(false)` otherwise.
pub fn classify(t: &Setup, x0: f64, y0: f64, x1: f64, y1: f64) -> Option<bool> {
    let mut full = true;
    for [a, b, c] in t.edge {
        let (xmax, xmin) = if a >= 0.0 { (x1, x0) } else { (x0, x1) };
        let (ymax, ymin) = if b >= 0.0 { (y1, y0) } else { (y0, y1) };
        if a * xmax + b * ymax + c < 0.0 {
            return None;
        }
        full &= a * xmin + b * ymin + c > 0.0;
    }
    Some(full)
}

/// `floor(x)` for |x| < 2³¹ without a libm call.
#[inline(always)]
fn floorf(x: f32) -> f32 {
    let i = x as i32 as f32;
    if x < i {
        i - 1.0
    } else {
        i
    }
}

/// `ceil(x)` for |x| < 2³¹ without a libm call.
#[inline(always)]
fn ceilf(x: f32) -> f32 {
    -floorf(-x)
}

/// One triangle's tile-local edge functions, sample offsets and attribute
/// planes (shared by the coverage and the shading pass).
struct Local<const S: usize> {
    ea: [f32; 3],
    eb: [f32; 3],
    ec: [f32; 3],
    margin: [f32; 3],
    d: [[f32; S]; 3],
    pq: [f32; 3],
    pu: [f32; 3],
    pv: [f32; 3],
    ps: [f32; 3],
    dq: [f32; S],
    x_lo: i32,
    x_hi: i32,
    y_lo: i32,
    y_hi: i32,
}

/// The part of a row a triangle may touch.
struct Row {
    lo: i32,
    hi: i32,
    r: [f32; 3],
    yl: f32,
}

impl<const S: usize> Local<S> {
    #[allow(clippy::needless_range_loop)]
    #[inline(always)]
    fn new(t: &Setup, tx: i32, ty: i32, tw: i32, th: i32, offsets: &[[f32; 2]; S]) -> Self {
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
        let mut dq = [0f32; S];
        for k in 0..S {
            dq[k] = pq[1] * offsets[k][0] + pq[2] * offsets[k][1];
        }
        Local {
            ea,
            eb,
            ec,
            margin,
            d,
            pq,
            pu: local(&t.plane[1]),
            pv: local(&t.plane[2]),
            ps: local(&t.plane[3]),
            dq,
            x_lo: (t.bbox[0] - tx).max(0),
            x_hi: (t.bbox[2] - tx).min(tw),
            y_lo: (t.bbox[1] - ty).max(0),
            y_hi: (t.bbox[3] - ty).min(th),
        }
    }

    /// Conservative span of pixel centres of row `j` where any sample may be inside.
    #[inline(always)]
    fn row(&self, j: i32) -> Option<Row> {
        let (ea, eb, ec) = (&self.ea, &self.eb, &self.ec);
        let yl = j as f32 + 0.5;
        let r = [eb[0] * yl + ec[0], eb[1] * yl + ec[1], eb[2] * yl + ec[2]];
        let mut lo = self.x_lo as f32;
        let mut hi = self.x_hi as f32 - 1.0;
        for e in 0..3 {
            let lim = -self.margin[e] - 1e-3 - r[e];
            if ea[e] > 0.0 {
                lo = lo.max(floorf(lim / ea[e] - 0.5) - 1.0);
            } else if ea[e] < 0.0 {
                hi = hi.min(ceilf(lim / ea[e] - 0.5) + 1.0);
            } else if lim > 0.0 {
                hi = -1.0;
            }
        }
        if hi < lo {
            return None;
        }
        Some(Row {
            lo: lo.max(self.x_lo as f32) as i32,
            hi: hi.min(self.x_hi as f32 - 1.0) as i32,
            r,
            yl,
        })
    }

    /// The whole row `j` (the triangle covers the tile).
    #[inline(always)]
    fn full_row(&self, j: i32) -> Row {
        let yl = j as f32 + 0.5;
        let (eb, ec) = (&self.eb, &self.ec);
        Row {
            lo: self.x_lo,
            hi: self.x_hi - 1,
            r: [eb[0] * yl + ec[0], eb[1] * yl + ec[1], eb[2] * yl + ec[2]],
            yl,
        }
    }

    /// Exact tests at pixel centre `xl` of a row: (centre inside, sample mask).
    #[inline(always)]
    fn test(&self, r: &[f32; 3], xl: f32) -> (bool, u32) {
        let e0 = self.ea[0] * xl + r[0];
        let e1 = self.ea[1] * xl + r[1];
        let e2 = self.ea[2] * xl + r[2];
        let centre = (e0 >= 0.0) & (e1 >= 0.0) & (e2 >= 0.0);
        let mut mask = 0u32;
        for k in 0..S {
            let pass = (e0 + self.d[0][k] >= 0.0)
                & (e1 + self.d[1][k] >= 0.0)
                & (e2 + self.d[2][k] >= 0.0);
            mask |= (pass as u32) << k;
        }
        (centre, mask)
    }

    /// Whether the centre and every sample of pixel `i` are inside (exact tests).
    #[inline(always)]
    fn full(&self, r: &[f32; 3], i: i32) -> bool {
        let (c, m) = self.test(r, i as f32 + 0.5);
        c & (m == (1u32 << S) - 1)
    }

    /// The pixels `[a, b)` of the span `row` whose centre and samples are all
    /// inside. The analytic estimate is shrunk by one pixel and checked with
    /// the exact tests at both ends; the tests are monotone along a row
    /// (`a x + r` rounds monotonically in `x`), so the whole range passes them.
    #[inline(always)]
    fn interior(&self, row: &Row) -> (i32, i32) {
        let mut a = row.lo as f32;
        let mut b = row.hi as f32;
        for e in 0..3 {
            let lim = self.margin[e] - row.r[e];
            let ea = self.ea[e];
            if ea > 0.0 {
                a = a.max(ceilf(lim / ea - 0.5) + 1.0);
            } else if ea < 0.0 {
                b = b.min(floorf(lim / ea - 0.5) - 1.0);
            } else if lim > 0.0 {
                b = -1.0;
            }
        }
        if b < a {
            return (row.hi + 1, row.hi + 1);
        }
        let (mut a, mut b) = (a as i32, b as i32);
        while a <= b && !self.full(&row.r, a) {
            a += 1;
        }
        while a <= b && !self.full(&row.r, b) {
            b -= 1;
        }
        if a > b {
            (row.hi + 1, row.hi + 1)
        } else {
            (a, b + 1)
        }
    }
}

/// Coverage pass: depth-tests triangle `t` (setup number `index`) into the
/// tile at pixel origin `(tx, ty)` of size `tw × th`: the centre depth and
/// id, and the `S` samples' depth and owner. Pixels whose centre and samples
/// are all inside skip the edge tests.
#[allow(clippy::too_many_arguments, clippy::needless_range_loop)]
#[inline(never)]
pub fn cover_tile<const S: usize>(
    t: &Setup,
    index: u32,
    tx: i32,
    ty: i32,
    tw: i32,
    th: i32,
    offsets: &[[f32; 2]; S],
    full: bool,
    buf: &mut TileBuf,
) {
    let l = Local::<S>::new(t, tx, ty, tw, th, offsets);
    let TileBuf {
        cq, cid, sq, sid, ..
    } = buf;
    let (cq, cid, sq, sid) = (&mut cq[..], &mut cid[..], &mut sq[..], &mut sid[..]);
    let id = t.id;
    let (pq, dq) = (l.pq, l.dq);
    for j in l.y_lo..l.y_hi {
        let row = if full {
            l.full_row(j)
        } else {
            let Some(row) = l.row(j) else {
                continue;
            };
            row
        };
        let q_row = pq[0] + pq[2] * row.yl;
        let rowp = j as usize * TILE;
        let (a, b) = if full {
            (row.lo, row.hi + 1)
        } else {
            l.interior(&row)
        };
        let mut edge_px = |i: i32| {
            let xl = i as f32 + 0.5;
            let (centre, mask) = l.test(&row.r, xl);
            let qc = pq[1] * xl + q_row;
            let p = rowp + i as usize;
            if centre & (qc > cq[p]) {
                cq[p] = qc;
                cid[p] = id;
            }
            let sb = p * S;
            for k in 0..S {
                let qk = qc + dq[k];
                if (mask >> k) & 1 != 0 && qk > sq[sb + k] {
                    sq[sb + k] = qk;
                    sid[sb + k] = index;
                }
            }
        };
        for i in row.lo..a {
            edge_px(i);
        }
        for i in b..=row.hi {
            edge_px(i);
        }
        for i in a..b {
            let xl = i as f32 + 0.5;
            let qc = pq[1] * xl + q_row;
            let p = rowp + i as usize;
            if qc > cq[p] {
                cq[p] = qc;
                cid[p] = id;
            }
            let sb = p * S;
            let sqp = &mut sq[sb..sb + S];
            let sip = &mut sid[sb..sb + S];
            for k in 0..S {
                let qk = qc + dq[k];
                let pass = qk > sqp[k];
                sqp[k] = if pass { qk } else { sqp[k] };
                sip[k] = if pass { index } else { sip[k] };
            }
        }
    }
}

/// Shading pass: shades triangle `t` (setup number `index`) once per pixel
/// of the tile where it owns a sample, at the pixel centre
/// (perspective-correct texture coordinates, trilinear mip level per row),
/// and writes the colour to its samples.
#[allow(clippy::too_many_arguments, clippy::needless_range_loop)]
#[inline(never)]
pub fn shade_tile<const S: usize>(
    t: &Setup,
    index: u32,
    tx: i32,
    ty: i32,
    tw: i32,
    th: i32,
    offsets: &[[f32; 2]; S],
    full: bool,
    buf: &mut TileBuf,
    sh: &Shading,
) {
    let l = Local::<S>::new(t, tx, ty, tw, th, offsets);
    let (pq, pu, pv, ps) = (l.pq, l.pu, l.pv, l.ps);
    let tex = &sh.textures[t.tex as usize];
    let contrast = t.contrast;
    let lod_bias = sh.lod_bias;
    let TileBuf { sid, scol, .. } = buf;
    let (sid, scol) = (&sid[..], &mut scol[..]);
    for j in l.y_lo..l.y_hi {
        let Row { lo, hi, yl, .. } = if full {
            l.full_row(j)
        } else {
            let Some(row) = l.row(j) else {
                continue;
            };
            row
        };
        let q_row = pq[0] + pq[2] * yl;
        let u_row = pu[0] + pu[2] * yl;
        let v_row = pv[0] + pv[2] * yl;
        let s_row = ps[0] + ps[2] * yl;
        let rowp = j as usize * TILE;
        let owned = |i: i32| {
            let sb = (rowp + i as usize) * S;
            let mut m = 0u32;
            for k in 0..S {
                m |= ((sid[sb + k] == index) as u32) << k;
            }
            m
        };
        // Skip rows where the triangle is hidden everywhere.
        let (span_lo, span_hi) = (lo, hi);
        let (mut lo, mut hi) = (lo, hi);
        while lo <= hi && owned(lo) == 0 {
            lo += 1;
        }
        while lo <= hi && owned(hi) == 0 {
            hi -= 1;
        }
        if lo > hi {
            continue;
        }
        // Mip level from the exact texture-coordinate derivatives at the
        // middle of the span (the footprint varies little along one tile row).
        let (slo, shi) = (span_lo, span_hi);
        let lv = {
            let xl = (slo + shi) as f32 * 0.5 + 0.5;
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
        // Shade the span in groups of LANES pixels (vectorised arithmetic).
        let mut i0 = lo;
        while i0 <= hi {
            let n = ((hi - i0 + 1) as usize).min(LANES);
            let mut masks = [0u32; LANES];
            for (k, m) in masks.iter_mut().enumerate().take(n) {
                *m = owned(i0 + k as i32);
            }
            if masks.iter().all(|&m| m == 0) {
                i0 += LANES as i32;
                continue;
            }
            let mut u = [0f32; LANES];
            let mut v = [0f32; LANES];
            let mut s = [0f32; LANES];
            for k in 0..LANES {
                let xl = (i0 + k as i32) as f32 + 0.5;
                let qc = pq[1] * xl + q_row;
                // Perspective-correct attributes at the pixel centre.
                let wz = 1.0 / qc.max(1e-6);
                u[k] = (pu[1] * xl + u_row) * wz;
                v[k] = (pv[1] * xl + v_row) * wz;
                s[k] = (ps[1] * xl + s_row) * wz;
            }
            let n_tex = tex.sample_lanes(&lv, &u, &v);
            for k in 0..n {
                let col = s[k] * (1.0 + contrast * n_tex[k]);
                let sb = (rowp + i0 as usize + k) * S;
                let cp = &mut scol[sb..sb + S];
                for (q, c) in cp.iter_mut().enumerate() {
                    if masks[k] & (1 << q) != 0 {
                        *c = col;
                    }
                }
            }
            i0 += LANES as i32;
        }
    }
}
