//! Triangle and convex-polygon setup and tiled, deferred rasterization with
//! multisampled coverage.
//!
//! A primitive is a convex polygon of 3 to [`MAX_EDGES`] edges (a triangle,
//! or a whole planar surface such as a box face or a cylinder cap); the
//! coverage code is generic over the edge count (3, 4, 8 or [`MAX_EDGES`],
//! unused edges padded with edges that every point passes), so a triangle
//! pays for three edge tests and a 16-gon cap for sixteen instead of the
//! 3 × 14 of its fan. In the text below "triangle" means any primitive.
//!
//! The image is processed in [`TILE`]×[`TILE`] tiles whose sample buffers stay
//! in cache, in two passes per tile:
//! 1. coverage ([`cover_tile`]): per triangle binned to the tile, every pixel
//!    of each row's conservative span is tested with exact edge functions
//!    - at the pixel centre, for the depth and object-id buffers (ground
//!      truth at `(i + 0.5, j + 0.5)`);
//!    - at `S` colour samples (1 = centre, 4 = rotated grid), each with its
//!      own depth and owner (the triangle's slot in the tile).
//!
//!    Pixels whose centre and samples are all inside (most of them) skip the
//!    edge tests, and triangles covering a whole tile skip the span setup;
//! 2. shading ([`shade_tile`]): each pixel is shaded once per triangle owning
//!    one of its samples — at the pixel centre, perspective-correct texture
//!    coordinates, trilinear mip level from the analytic derivatives of the
//!    texture coordinates once per triangle and row — and its value is the
//!    mean of its samples' colours, which anti-aliases silhouettes. Runs of
//!    pixels wholly owned by one triangle (the interior) are shaded
//!    [`LANES`] at a time with vectorised arithmetic; nothing hidden is shaded.
//!
//! With AVX2 (4 samples), the interior coverage loop and the search for the
//! end of a wholly-owned run run 8 pixels per step, and an edge pixel tests
//! and depth-tests its 4 samples as one vector, with explicit intrinsics
//! (same operations, bit-identical to the portable code; checked by the
//! SIMD parity tests, `src/simd_tests.rs`).
//!
//! Edge functions are evaluated directly (not incrementally) with
//! sign-symmetric formulas, so a shared edge gives exactly opposite values in
//! its two triangles and inclusive tests leave no cracks. Depth is tested on
//! `q = 1/z` (affine in screen space; larger = nearer).

use super::clip::CamVert;
use super::texture::{fast_log2, Levels, MipTexture, LANES};

/// Tile side in pixels.
pub const TILE: usize = 64;

/// Rotated-grid 4× sample offsets from the pixel centre.
pub const RGSS4: [[f32; 2]; 4] = [
    [-0.125, -0.375],
    [0.375, -0.125],
    [0.125, 0.375],
    [-0.375, 0.125],
];

/// Most edges of a rasterized convex polygon.
pub const MAX_EDGES: usize = 32;

/// A projected triangle or convex polygon ready for rasterization.
#[derive(Debug, Clone, Copy, Default)]
pub struct Setup {
    /// Pixel bounding box `[x0, y0, x1, y1)` clipped to the image.
    pub bbox: [i32; 4],
    /// First of its edge functions in the frame's edge list (see
    /// [`Setup::edges`]).
    pub e0: u32,
    /// Number of edges (3 for a triangle, at most [`MAX_EDGES`]).
    pub ne: u8,
    /// Attribute planes `p0 + px x + py y` for q = 1/z, u q, v q, s q.
    pub plane: [[f64; 3]; 4],
    /// Texture index.
    pub tex: u8,
    /// Texture contrast.
    pub contrast: f32,
    /// Object id.
    pub id: u16,
    /// Surface id (see [`super::surface`]).
    pub surf: u32,
}

impl Setup {
    /// Its edge functions `a x + b y + c` (continuous pixel coordinates, ≥ 0
    /// inside) in the frame's edge list `all`.
    #[inline(always)]
    pub fn edges<'a>(&self, all: &'a [[f64; 3]]) -> &'a [[f64; 3]] {
        &all[self.e0 as usize..self.e0 as usize + self.ne as usize]
    }
}

/// The projection and image a primitive is set up for.
#[derive(Debug, Clone, Copy)]
pub struct Viewport {
    /// Pinhole intrinsics `[fx, fy, cx, cy]` in pixels.
    pub k: [f32; 4],
    /// Image width in pixels.
    pub w: i32,
    /// Image height in pixels.
    pub h: i32,
}

/// What a primitive carries to shading besides its geometry.
#[derive(Debug, Clone, Copy)]
pub struct Material {
    /// Texture index.
    pub tex: u8,
    /// Texture contrast.
    pub contrast: f32,
    /// Object id (the id buffer's value).
    pub id: u16,
    /// Surface index (coplanar primitives of one surface share it).
    pub surf: u32,
}

/// Projects a camera-space triangle and builds its setup, appending its 3
/// edge functions to `edges`; `None` (and nothing appended) when it is
/// back-facing, degenerate or off-screen.
pub fn setup(
    v: [&CamVert; 3],
    vp: &Viewport,
    m: Material,
    edges: &mut Vec<[f64; 3]>,
) -> Option<Setup> {
    let [fx, fy, cx, cy] = vp.k;
    let (w, h) = (vp.w, vp.h);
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
    let bbox = pixel_bbox(&x, &y, w, h)?;
    let e0 = edges.len() as u32;
    for e in 0..3 {
        let a = order[e];
        let b = order[(e + 1) % 3];
        edges.push(edge_fn(x[a], y[a], x[b], y[b]));
    }
    let pts = [(x0, y0), (x1, y1), (x2, y2)];
    let plane = at.map(|f| plane3(pts, f));
    Some(Setup {
        bbox,
        e0,
        ne: 3,
        plane,
        tex: m.tex,
        contrast: m.contrast,
        id: m.id,
        surf: m.surf,
    })
}

/// Pixel bounding box `[x0, y0, x1, y1)` of projected points, clipped to
/// the `w`×`h` image; `None` when nothing of it is on screen.
fn pixel_bbox(x: &[f32], y: &[f32], w: i32, h: i32) -> Option<[i32; 4]> {
    let bx0 = (x.iter().cloned().fold(f32::MAX, f32::min).floor() as i32).max(0);
    let by0 = (y.iter().cloned().fold(f32::MAX, f32::min).floor() as i32).max(0);
    let bx1 = (x.iter().cloned().fold(f32::MIN, f32::max).ceil() as i32 + 1).min(w);
    let by1 = (y.iter().cloned().fold(f32::MIN, f32::max).ceil() as i32 + 1).min(h);
    (bx0 < bx1 && by0 < by1).then_some([bx0, by0, bx1, by1])
}

/// The attribute plane `[p0, px, py]` (`f = p0 + px x + py y`) through the
/// three points `(x, y, f)` (orientation-independent; the points must not
/// be collinear).
#[inline]
fn plane3(p: [(f64, f64); 3], f: [f64; 3]) -> [f64; 3] {
    let [(x0, y0), (x1, y1), (x2, y2)] = p;
    let s = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0);
    let px = ((f[1] - f[0]) * (y2 - y0) - (f[2] - f[0]) * (y1 - y0)) / s;
    let py = ((f[2] - f[0]) * (x1 - x0) - (f[1] - f[0]) * (x2 - x0)) / s;
    [f[0] - px * x0 - py * y0, px, py]
}

/// The edge function of the directed edge `a → b`, sign-symmetric: the
/// edge `b → a` (a neighbour's side of a shared edge) gives exactly the
/// negated function.
#[inline(always)]
fn edge_fn(xa: f32, ya: f32, xb: f32, yb: f32) -> [f64; 3] {
    let (xa, ya, xb, yb) = (xa as f64, ya as f64, xb as f64, yb as f64);
    [ya - yb, xb - xa, xa * yb - xb * ya]
}

/// Projects a planar convex camera-space polygon `v` (counter-clockwise
/// seen from its front, at most [`MAX_EDGES`] vertices, attributes affine
/// over it) and builds its setup, appending its edge functions to `edges`;
/// `None` (and nothing appended) when it is back-facing, degenerate or
/// off-screen. Projected vertices closer than 10⁻³ pixel to the previous
/// one are merged, so that no edge is too short to have a direction.
pub fn setup_poly(
    v: &[CamVert],
    vp: &Viewport,
    m: Material,
    edges: &mut Vec<[f64; 3]>,
) -> Option<Setup> {
    let [fx, fy, cx, cy] = vp.k;
    let (w, h) = (vp.w, vp.h);
    let mut x = [0f32; MAX_EDGES];
    let mut y = [0f32; MAX_EDGES];
    let mut idx = [0usize; MAX_EDGES];
    let mut n = 0;
    for (i, vi) in v.iter().enumerate().take(MAX_EDGES) {
        let q = 1.0 / vi.p[2];
        let (xi, yi) = (fx * vi.p[0] * q + cx, fy * vi.p[1] * q + cy);
        if n > 0 && (xi - x[n - 1]).abs() < 1e-3 && (yi - y[n - 1]).abs() < 1e-3 {
            continue;
        }
        (x[n], y[n], idx[n]) = (xi, yi, i);
        n += 1;
    }
    while n > 1 && (x[n - 1] - x[0]).abs() < 1e-3 && (y[n - 1] - y[0]).abs() < 1e-3 {
        n -= 1;
    }
    if n < 3 {
        return None;
    }
    let (x, y, idx) = (&x[..n], &y[..n], &idx[..n]);
    // Shoelace area (front faces are negative in the y-down image).
    let mut area = 0f64;
    for i in 0..n {
        let j = (i + 1) % n;
        area += x[i] as f64 * y[j] as f64 - x[j] as f64 * y[i] as f64;
    }
    if area.is_nan() || area >= -1e-9 {
        return None;
    }
    let bbox = pixel_bbox(x, y, w, h)?;
    // Attribute planes through a well-spread vertex triple: vertex 0, the
    // farthest from it, and the farthest from their line.
    let d2 = |i: usize| {
        let (dx, dy) = (x[i] as f64 - x[0] as f64, y[i] as f64 - y[0] as f64);
        dx * dx + dy * dy
    };
    let i1 = (1..n).max_by(|&a, &b| d2(a).total_cmp(&d2(b)))?;
    let tri2 = |i: usize| {
        ((x[i1] as f64 - x[0] as f64) * (y[i] as f64 - y[0] as f64)
            - (x[i] as f64 - x[0] as f64) * (y[i1] as f64 - y[0] as f64))
            .abs()
    };
    let i2 = (1..n).max_by(|&a, &b| tri2(a).total_cmp(&tri2(b)))?;
    let tri = [0, i1, i2];
    let (x0, y0, x1, y1, x2, y2) = (
        x[0] as f64,
        y[0] as f64,
        x[i1] as f64,
        y[i1] as f64,
        x[i2] as f64,
        y[i2] as f64,
    );
    let s = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0);
    if s.abs() < 1e-9 {
        return None;
    }
    let pts = [(x0, y0), (x1, y1), (x2, y2)];
    let plane: [[f64; 3]; 4] = std::array::from_fn(|a| {
        let f = tri.map(|t| {
            let c = &v[idx[t]];
            let q = 1.0 / c.p[2];
            (match a {
                0 => q,
                1 => c.u * q,
                2 => c.v * q,
                _ => c.s * q,
            }) as f64
        });
        plane3(pts, f)
    });
    // Reversed traversal: positive orientation (≥ 0 inside), as for triangles.
    let e0 = edges.len() as u32;
    for i in 0..n {
        let j = (i + n - 1) % n;
        edges.push(edge_fn(x[i], y[i], x[j], y[j]));
    }
    Some(Setup {
        bbox,
        e0,
        ne: n as u8,
        plane,
        tex: m.tex,
        contrast: m.contrast,
        id: m.id,
        surf: m.surf,
    })
}

/// Slack (pixels) of the conservative row spans of [`cover_tile`].
const SPAN_SLACK: f32 = 0.05;

/// Owner of an uncovered sample.
pub const NO_TRI: u32 = u32::MAX;

/// Bin-item flag: the triangle covers the whole tile (see [`classify`]).
pub const FULL_TILE: u32 = 1 << 31;

/// What the shading pass needs of one triangle in one tile.
#[derive(Debug, Clone, Copy, Default)]
pub struct Slot {
    /// Tile-local planes `p0 + px x + py y` of q = 1/z, u q, v q, s q.
    planes: [[f32; 3]; 4],
    /// Texture index.
    tex: u8,
    /// Texture contrast.
    contrast: f32,
    /// Surface id.
    surf: u32,
    /// Row whose mip levels are in `lv` (−1 = none yet).
    lv_row: i32,
    /// Mip levels of row `lv_row`.
    lv: Levels,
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
    /// Per-sample owner: slot of the nearest triangle ([`NO_TRI`] = none).
    pub sid: Vec<u32>,
    /// Pixel gray levels (written by the shading pass).
    pub gray: Vec<f32>,
    /// The triangles binned to the tile, by slot.
    pub slots: Vec<Slot>,
    /// Background id of the pending clear.
    bg_id: u16,
    /// Run the AVX2 kernels (`crate::simd::avx2()` in [`TileBuf::new`]).
    avx2: bool,
    /// A clear is pending: the depth, id and owner buffers still hold the
    /// previous tile (see [`TileBuf::clear`]).
    pending: bool,
}

impl TileBuf {
    /// Buffers for `samples` colour samples per pixel.
    pub fn new(samples: usize) -> Self {
        Self {
            cq: vec![0.0; TILE * TILE],
            cid: vec![0; TILE * TILE],
            sq: vec![0.0; TILE * TILE * samples],
            sid: vec![NO_TRI; TILE * TILE * samples],
            gray: vec![0.0; TILE * TILE],
            slots: Vec::with_capacity(256),
            bg_id: 0,
            avx2: crate::simd::avx2(),
            pending: false,
        }
    }

    /// Clears to "no surface" with the given background id. The clear is
    /// lazy: the first [`cover_tile`] or [`shade_tile`] performs it, and a
    /// first triangle covering the whole tile overwrites the buffers
    /// instead (same result, no fill).
    pub fn clear(&mut self, bg_id: u16) {
        self.slots.clear();
        self.bg_id = bg_id;
        self.pending = true;
    }

    /// Performs a pending clear.
    fn flush(&mut self) {
        if self.pending {
            self.cq.fill(0.0);
            self.cid.fill(self.bg_id);
            self.sq.fill(0.0);
            self.sid.fill(NO_TRI);
            self.pending = false;
        }
    }
}

/// Per-frame shading constants.
pub struct Shading<'a> {
    /// Textures by index.
    pub textures: &'a [MipTexture],
    /// Level-of-detail bias (log2 of the footprint scale).
    pub lod_bias: f32,
    /// Gray level of samples that see no surface.
    pub background: f32,
}

/// How triangle `t` meets the pixel rectangle `[x0, x1) × [y0, y1)`:
/// `None` when no pixel centre or sample of it can be inside, `Some(true)`
/// when every pixel centre and sample is inside (each at least 1/8 pixel
/// inside the rectangle, so with a margin of 1/8 pixel times the edge's
/// gradient, far above the rounding of the tile-local edge functions),
/// `Some(false)` otherwise.
pub fn classify(edges: &[[f64; 3]], x0: f64, y0: f64, x1: f64, y1: f64) -> Option<bool> {
    let mut full = true;
    for &[a, b, c] in edges {
        let (xmax, xmin) = if a >= 0.0 { (x1, x0) } else { (x0, x1) };
        let (ymax, ymin) = if b >= 0.0 { (y1, y0) } else { (y0, y1) };
        if a * xmax + b * ymax + c < 0.0 {
            return None;
        }
        full &= a * xmin + b * ymin + c > 0.0;
    }
    Some(full)
}

/// `floor(x)` of `x` clamped to ±4·10⁶ (larger values stay far outside any
/// tile; a NaN input becomes a finite value). Inlined into the AVX2 path,
/// `f32::floor` is one `roundss` (exact, like the magic-number rounding it
/// replaces: same values for every input up to the sign of zero, which the
/// callers' integer conversions ignore).
#[inline(always)]
fn floorf(x: f32) -> f32 {
    // Not `clamp`: a NaN input must become a finite value here.
    #[allow(clippy::manual_clamp)]
    let x = x.max(-4.0e6).min(4.0e6);
    x.floor()
}

/// `ceil(x)` for |x| < 2²².
#[inline(always)]
fn ceilf(x: f32) -> f32 {
    -floorf(-x)
}

/// One triangle's or polygon's tile-local edge functions (`E` of them:
/// unused ones are always-inside padding) and sample offsets.
struct Local<const S: usize, const E: usize> {
    ea: [f32; E],
    inv_ea: [f32; E],
    eb: [f32; E],
    ec: [f32; E],
    margin: [f32; E],
    d: [[f32; S]; E],
    pq: [f32; 3],
    dq: [f32; S],
    x_lo: i32,
    x_hi: i32,
    y_lo: i32,
    y_hi: i32,
}

/// The part of a row a triangle may touch.
struct Row<const E: usize> {
    lo: i32,
    hi: i32,
    r: [f32; E],
    yl: f32,
}

/// Tile-local `(p0 + px tx + py ty, px, py)` of a screen-space plane.
#[inline(always)]
fn local_plane(p: &[f64; 3], txf: f64, tyf: f64) -> [f32; 3] {
    [
        (p[0] + p[1] * txf + p[2] * tyf) as f32,
        p[1] as f32,
        p[2] as f32,
    ]
}

#[allow(clippy::needless_range_loop)]
impl<const S: usize, const E: usize> Local<S, E> {
    #[allow(clippy::needless_range_loop)]
    #[inline(always)]
    fn new(t: &Setup, edges: &[[f64; 3]], r: TileRect, offsets: &[[f32; 2]; S]) -> Self {
        let TileRect {
            x: tx,
            y: ty,
            w: tw,
            h: th,
        } = r;
        let (txf, tyf) = (tx as f64, ty as f64);
        // Tile-local edge functions (sign-symmetric: shared edges stay exact).
        // Padding edges: a = b = 0 and a huge c, inside everywhere.
        let mut ea = [0f32; E];
        let mut inv_ea = [0f32; E];
        let mut eb = [0f32; E];
        let mut ec = [1e30f32; E];
        let mut margin = [0f32; E];
        let mut d = [[0f32; S]; E];
        debug_assert!(edges.len() <= E);
        for (e, &[a, b, c]) in edges.iter().enumerate().take(E) {
            ea[e] = a as f32;
            inv_ea[e] = if ea[e] != 0.0 { 1.0 / ea[e] } else { 0.0 };
            eb[e] = b as f32;
            ec[e] = (a * txf + b * tyf + c) as f32;
            for k in 0..S {
                d[e][k] = ea[e] * offsets[k][0] + eb[e] * offsets[k][1];
                margin[e] = margin[e].max(-d[e][k]);
            }
        }
        let pq = local_plane(&t.plane[0], txf, tyf);
        let mut dq = [0f32; S];
        for k in 0..S {
            dq[k] = pq[1] * offsets[k][0] + pq[2] * offsets[k][1];
        }
        Local {
            ea,
            inv_ea,
            eb,
            ec,
            margin,
            d,
            pq,
            dq,
            x_lo: (t.bbox[0] - tx).max(0),
            x_hi: (t.bbox[2] - tx).min(tw),
            y_lo: (t.bbox[1] - ty).max(0),
            y_hi: (t.bbox[3] - ty).min(th),
        }
    }

    #[inline(always)]
    fn row_r(&self, yl: f32) -> [f32; E] {
        let (eb, ec) = (&self.eb, &self.ec);
        std::array::from_fn(|e| eb[e] * yl + ec[e])
    }

    /// Conservative span of pixel centres of row `j` where any sample may be
    /// inside. The slack of [`SPAN_SLACK`] pixels (plus a relative term)
    /// exceeds the f32 rounding of both this estimate and the exact tests by
    /// orders of magnitude for tile-local coordinates.
    #[inline(always)]
    fn row(&self, j: i32) -> Option<Row<E>> {
        let yl = j as f32 + 0.5;
        let r = self.row_r(yl);
        let mut lo = self.x_lo as f32;
        let mut hi = self.x_hi as f32 - 1.0;
        for e in 0..E {
            let lim = -self.margin[e] - 1e-3 - r[e];
            let x = lim * self.inv_ea[e] - 0.5;
            let slack = SPAN_SLACK + 1e-5 * x.abs();
            if self.ea[e] > 0.0 {
                lo = lo.max(floorf(x - slack));
            } else if self.ea[e] < 0.0 {
                hi = hi.min(ceilf(x + slack));
            } else if lim > 0.0 {
                hi = -1.0;
            }
        }
        if hi < lo {
            return None;
        }
        Some(Row {
            lo: lo as i32,
            hi: hi as i32,
            r,
            yl,
        })
    }

    /// The whole row `j` (the triangle covers the tile).
    #[inline(always)]
    fn full_row(&self, j: i32) -> Row<E> {
        let yl = j as f32 + 0.5;
        Row {
            lo: self.x_lo,
            hi: self.x_hi - 1,
            r: self.row_r(yl),
            yl,
        }
    }

    /// Exact tests at pixel centre `xl` of a row: (centre inside, sample mask).
    #[inline(always)]
    fn test(&self, r: &[f32; E], xl: f32) -> (bool, u32) {
        let ev: [f32; E] = std::array::from_fn(|e| self.ea[e] * xl + r[e]);
        let centre = ev.iter().fold(true, |acc, &v| acc & (v >= 0.0));
        let mut mask = 0u32;
        for k in 0..S {
            let mut pass = true;
            for e in 0..E {
                pass &= ev[e] + self.d[e][k] >= 0.0;
            }
            mask |= (pass as u32) << k;
        }
        (centre, mask)
    }

    /// Whether the centre and every sample of pixel `i` are inside (exact tests).
    #[inline(always)]
    fn full(&self, r: &[f32; E], i: i32) -> bool {
        // Rounding is monotone, so `min_k fl(e + d[k]) = fl(e + min_k d[k])`
        // and `min_k d[k] = −margin ≤ 0` also covers the centre: the same
        // answer as `test` with all bits set.
        let xl = i as f32 + 0.5;
        let mut ok = true;
        for e in 0..E {
            ok &= self.ea[e] * xl + r[e] - self.margin[e] >= 0.0;
        }
        ok
    }

    /// The pixels `[a, b)` of the span `row` whose centre and samples are all
    /// inside. The analytic estimate is checked with the exact tests at both
    /// ends (and shrunk until they pass); the tests are monotone along a row
    /// (`a x + r` rounds monotonically in `x`), so the whole range passes them.
    #[inline(always)]
    fn interior(&self, row: &Row<E>) -> (i32, i32) {
        let mut a = row.lo as f32;
        let mut b = row.hi as f32;
        for e in 0..E {
            let lim = self.margin[e] - row.r[e];
            let x = lim * self.inv_ea[e] - 0.5;
            if self.ea[e] > 0.0 {
                a = a.max(ceilf(x));
            } else if self.ea[e] < 0.0 {
                b = b.min(floorf(x));
            } else if lim > 0.0 {
                b = -1.0;
            }
        }
        let empty = (row.hi + 1, row.hi + 1);
        if b < a {
            return empty;
        }
        let (mut a, mut b) = (a as i32, b as i32);
        while a <= b && !self.full(&row.r, a) {
            a += 1;
        }
        while a <= b && !self.full(&row.r, b) {
            b -= 1;
        }
        if a > b {
            empty
        } else {
            (a, b + 1)
        }
    }
}

/// A tile's pixel rectangle: origin `(x, y)`, size `w × h`.
#[derive(Debug, Clone, Copy)]
pub struct TileRect {
    /// Left pixel column.
    pub x: i32,
    /// Top pixel row.
    pub y: i32,
    /// Width in pixels (at most [`TILE`]).
    pub w: i32,
    /// Height in pixels (at most [`TILE`]).
    pub h: i32,
}

/// [`cover_tile`] instantiated for the setup's edge count: triangles,
/// quads, and polygons padded to 8 or [`MAX_EDGES`] edges.
#[inline(always)]
pub fn cover_tile_any<const S: usize>(
    t: &Setup,
    edges: &[[f64; 3]],
    r: TileRect,
    offsets: &[[f32; 2]; S],
    full: bool,
    buf: &mut TileBuf,
) {
    match t.ne {
        3 => cover_tile::<S, 3>(t, edges, r, offsets, full, buf),
        4 => cover_tile::<S, 4>(t, edges, r, offsets, full, buf),
        5..=8 => cover_tile::<S, 8>(t, edges, r, offsets, full, buf),
        _ => cover_tile::<S, MAX_EDGES>(t, edges, r, offsets, full, buf),
    }
}

/// Coverage pass: depth-tests triangle `t` into the tile at pixel origin
/// `(tx, ty)` of size `tw × th` — the centre depth and id, and the `S`
/// samples' depth and owner — and appends its shading slot to `buf.slots`
/// (the owner written is that slot's index; triangles of one surface share
/// the slot of the first of them). Pixels whose centre and
/// samples are all inside skip the edge tests; `full` (from [`classify`])
/// says the triangle covers the whole tile.
#[allow(clippy::needless_range_loop)]
#[inline(always)]
pub fn cover_tile<const S: usize, const E: usize>(
    t: &Setup,
    edges: &[[f64; 3]],
    r: TileRect,
    offsets: &[[f32; 2]; S],
    full: bool,
    buf: &mut TileBuf,
) {
    let (tx, ty) = (r.x, r.y);
    let l = Local::<S, E>::new(t, edges, r, offsets);
    // The first triangle of a tile that it covers wholly compares against
    // the cleared values instead of reading them (it writes every pixel).
    let store = buf.pending && full;
    if store {
        buf.pending = false;
    } else {
        buf.flush();
    }
    let (bg_id, avx2) = (buf.bg_id, buf.avx2);
    let _ = avx2; // used on x86-64 only
    let (txf, tyf) = (tx as f64, ty as f64);
    // Triangles of one surface share a slot (same attribute planes).
    let slot = match buf.slots.iter().rposition(|s| s.surf == t.surf) {
        Some(s) => s as u32,
        None => {
            buf.slots.push(Slot {
                planes: [
                    l.pq,
                    local_plane(&t.plane[1], txf, tyf),
                    local_plane(&t.plane[2], txf, tyf),
                    local_plane(&t.plane[3], txf, tyf),
                ],
                tex: t.tex,
                contrast: t.contrast,
                surf: t.surf,
                lv_row: -1,
                lv: Levels::default(),
            });
            buf.slots.len() as u32 - 1
        }
    };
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
        #[cfg(target_arch = "x86_64")]
        if S == 4 && avx2 {
            let d4: [[f32; 4]; E] = std::array::from_fn(|e| std::array::from_fn(|k| l.d[e][k % S]));
            let dq4 = [dq[0], dq[1 % S], dq[2 % S], dq[3 % S]];
            let e = EdgeRun {
                ea: l.ea,
                r: row.r,
                d: d4,
                dq: dq4,
                q: [pq[1], q_row],
                id,
                slot,
            };
            for (i0, i1) in [(row.lo, a), (b, row.hi + 1)] {
                if i0 < i1 {
                    let (p0, p1) = (rowp + i0 as usize, rowp + i1 as usize);
                    // SAFETY: AVX2 is available (detected by `TileBuf::new`); the
                    // slices hold exactly `p1 - p0` pixels (4 samples each).
                    unsafe {
                        edge_run4_avx2(
                            &e,
                            i0,
                            &mut cq[p0..p1],
                            &mut cid[p0..p1],
                            &mut sq[p0 * S..p1 * S],
                            &mut sid[p0 * S..p1 * S],
                        )
                    };
                }
            }
        } else {
            for i in (row.lo..a).chain(b..=row.hi) {
                edge_px::<S, E>(&l, &row.r, i, rowp, q_row, id, slot, cq, cid, sq, sid);
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        for i in (row.lo..a).chain(b..=row.hi) {
            edge_px::<S, E>(&l, &row.r, i, rowp, q_row, id, slot, cq, cid, sq, sid);
        }
        let (mut a, b) = (a as usize, b as usize);
        #[cfg(target_arch = "x86_64")]
        if S == 4 && b - a >= 8 && avx2 {
            let n = (b - a) / 8 * 8;
            let (p0, p1) = (rowp + a, rowp + a + n);
            let dq4 = [dq[0], dq[1 % S], dq[2 % S], dq[3 % S]];
            // SAFETY: AVX2 is available (detected by `TileBuf::new`); the slices
            // hold exactly `n` pixels (`4 n` samples: S = 4).
            unsafe {
                cover_run4_avx2(
                    &mut cq[p0..p1],
                    &mut cid[p0..p1],
                    &mut sq[p0 * S..p1 * S],
                    &mut sid[p0 * S..p1 * S],
                    a as i32,
                    [pq[1], q_row],
                    dq4,
                    [id, bg_id],
                    slot,
                    store,
                )
            };
            a += n;
        }
        let cqr = &mut cq[rowp + a..rowp + b];
        let cidr = &mut cid[rowp + a..rowp + b];
        let (sqr, _) = sq[(rowp + a) * S..(rowp + b) * S].as_chunks_mut::<S>();
        let (sidr, _) = sid[(rowp + a) * S..(rowp + b) * S].as_chunks_mut::<S>();
        let mut xl = a as f32 + 0.5;
        for (((cqp, cidp), sqp), sip) in cqr
            .iter_mut()
            .zip(cidr.iter_mut())
            .zip(sqr.iter_mut())
            .zip(sidr.iter_mut())
        {
            let qc = pq[1] * xl + q_row;
            let (oq, oid) = if store { (0.0, bg_id) } else { (*cqp, *cidp) };
            let win = qc > oq;
            *cqp = if win { qc } else { oq };
            *cidp = if win { id } else { oid };
            // Branch-free selects (bit masks) so that the S samples form
            // one vector operation.
            let (oq, oid) = if store {
                ([0.0; S], [NO_TRI; S])
            } else {
                (*sqp, *sip)
            };
            let m: [u32; S] =
                std::array::from_fn(|k| 0u32.wrapping_sub((qc + dq[k] > oq[k]) as u32));
            *sqp = std::array::from_fn(|k| {
                f32::from_bits(((qc + dq[k]).to_bits() & m[k]) | (oq[k].to_bits() & !m[k]))
            });
            *sip = std::array::from_fn(|k| (slot & m[k]) | (oid[k] & !m[k]));
            xl += 1.0;
        }
    }
}

/// Edge pixel `i` of a row (tile offset `rowp`): exact tests of the centre
/// and every sample, depth tests and stores (portable path).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn edge_px<const S: usize, const E: usize>(
    l: &Local<S, E>,
    r: &[f32; E],
    i: i32,
    rowp: usize,
    q_row: f32,
    id: u16,
    slot: u32,
    cq: &mut [f32],
    cid: &mut [u16],
    sq: &mut [f32],
    sid: &mut [u32],
) {
    let xl = i as f32 + 0.5;
    let (centre, mask) = l.test(r, xl);
    let qc = l.pq[1] * xl + q_row;
    let p = rowp + i as usize;
    if centre & (qc > cq[p]) {
        cq[p] = qc;
        cid[p] = id;
    }
    let sb = p * S;
    for k in 0..S {
        let qk = qc + l.dq[k];
        if (mask >> k) & 1 != 0 && qk > sq[sb + k] {
            sq[sb + k] = qk;
            sid[sb + k] = slot;
        }
    }
}

/// One triangle's (polygon's) row constants for [`edge_run4_avx2`].
#[cfg(target_arch = "x86_64")]
struct EdgeRun<const E: usize> {
    /// Edge x-gradients.
    ea: [f32; E],
    /// Edge values at x = 0 of the row.
    r: [f32; E],
    /// Per-edge sample offsets.
    d: [[f32; 4]; E],
    /// Sample q offsets.
    dq: [f32; 4],
    /// The row's q plane `[px, q_row]`.
    q: [f32; 2],
    /// Object id.
    id: u16,
    /// Shading slot.
    slot: u32,
}

/// Edge pixels of a row for 4 samples per pixel, the samples of each pixel
/// tested as one 4-wide vector: the same operations (no FMA) as
/// [`edge_px`], so bit-identical (checked by `src/simd_tests.rs`). `cq`,
/// `cid` hold the pixels from tile column `i0` on, `sq`, `sid` their 4
/// samples each.
///
/// # Safety
/// The CPU must support AVX2; `sq.len() == sid.len() == 4 cq.len()` and
/// `cid.len() == cq.len()`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn edge_run4_avx2<const E: usize>(
    e: &EdgeRun<E>,
    i0: i32,
    cq: &mut [f32],
    cid: &mut [u16],
    sq: &mut [f32],
    sid: &mut [u32],
) {
    use std::arch::x86_64::*;
    let n = cq.len();
    debug_assert!(cid.len() == n && sq.len() == 4 * n && sid.len() == 4 * n);
    // SAFETY: every access below is within the slices (lengths above).
    unsafe {
        let dq = _mm_loadu_ps(e.dq.as_ptr());
        let zero = _mm_setzero_ps();
        let slotv = _mm_set1_epi32(e.slot as i32);
        for c in 0..n {
            let xl = (i0 + c as i32) as f32 + 0.5;
            let ev: [f32; E] = std::array::from_fn(|k| e.ea[k] * xl + e.r[k]);
            let centre = ev.iter().fold(true, |acc, &v| acc & (v >= 0.0));
            let qc = e.q[0] * xl + e.q[1];
            // Branch-free (edge pixels are unpredictable).
            let win = centre & (qc > cq[c]);
            cq[c] = if win { qc } else { cq[c] };
            cid[c] = if win { e.id } else { cid[c] };
            let mut inside = _mm_castsi128_ps(_mm_set1_epi32(-1));
            for (evk, dk) in ev.iter().zip(&e.d) {
                let dk = _mm_loadu_ps(dk.as_ptr());
                let mk = _mm_cmpge_ps(_mm_add_ps(_mm_set1_ps(*evk), dk), zero);
                inside = _mm_and_ps(inside, mk);
            }
            let qk = _mm_add_ps(_mm_set1_ps(qc), dq);
            let ps = sq.as_mut_ptr().add(4 * c);
            let pd = sid.as_mut_ptr().add(4 * c) as *mut __m128i;
            let oq = _mm_loadu_ps(ps);
            let m = _mm_and_ps(inside, _mm_cmpgt_ps(qk, oq));
            _mm_storeu_ps(ps, _mm_blendv_ps(oq, qk, m));
            let oid = _mm_loadu_si128(pd);
            _mm_storeu_si128(pd, _mm_blendv_epi8(oid, slotv, _mm_castps_si128(m)));
        }
    }
}

/// The interior loop of [`cover_tile`] for 4 samples per pixel, 8 pixels
/// per step with AVX2: the same operations (no FMA) and selects as the
/// portable loop, so bit-identical results (checked by `src/simd_tests.rs`).
/// `cq`, `cid` hold `n` pixels (a multiple of 8) starting at tile column
/// `a`, `sq`, `sid` their `4 n` samples; `q = [px, q_row]` is the row's q
/// plane, `ids = [id, bg_id]`.
///
/// # Safety
/// The CPU must support AVX2; `cq.len() == cid.len()`, a multiple of 8, and
/// `sq.len() == sid.len() == 4 cq.len()`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
#[allow(clippy::too_many_arguments)]
unsafe fn cover_run4_avx2(
    cq: &mut [f32],
    cid: &mut [u16],
    sq: &mut [f32],
    sid: &mut [u32],
    a: i32,
    q: [f32; 2],
    dq: [f32; 4],
    ids: [u16; 2],
    slot: u32,
    store: bool,
) {
    use std::arch::x86_64::*;
    let n = cq.len();
    debug_assert!(n.is_multiple_of(8) && cid.len() == n && sq.len() == 4 * n && sid.len() == 4 * n);
    // SAFETY: every access below is within the slices (lengths above).
    unsafe {
        let px = _mm256_set1_ps(q[0]);
        let qrow = _mm256_set1_ps(q[1]);
        let half = _mm256_set1_ps(0.5);
        let step = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
        let dqv = _mm256_setr_ps(dq[0], dq[1], dq[2], dq[3], dq[0], dq[1], dq[2], dq[3]);
        let idv = _mm_set1_epi16(ids[0] as i16);
        let bgv = _mm_set1_epi16(ids[1] as i16);
        let slotv = _mm256_set1_epi32(slot as i32);
        let notri = _mm256_set1_epi32(NO_TRI as i32);
        let zero = _mm256_setzero_ps();
        let spread = [
            _mm256_setr_epi32(0, 0, 0, 0, 1, 1, 1, 1),
            _mm256_setr_epi32(2, 2, 2, 2, 3, 3, 3, 3),
            _mm256_setr_epi32(4, 4, 4, 4, 5, 5, 5, 5),
            _mm256_setr_epi32(6, 6, 6, 6, 7, 7, 7, 7),
        ];
        let mut c = 0;
        while c < n {
            let xi = _mm256_add_epi32(_mm256_set1_epi32(a + c as i32), step);
            let xl = _mm256_add_ps(_mm256_cvtepi32_ps(xi), half);
            let qc = _mm256_add_ps(_mm256_mul_ps(px, xl), qrow);
            let pc = cq.as_mut_ptr().add(c);
            let pi = cid.as_mut_ptr().add(c) as *mut __m128i;
            let (oq, oid) = if store {
                (zero, bgv)
            } else {
                (_mm256_loadu_ps(pc), _mm_loadu_si128(pi))
            };
            let m = _mm256_cmp_ps::<_CMP_GT_OQ>(qc, oq);
            _mm256_storeu_ps(pc, _mm256_blendv_ps(oq, qc, m));
            let mi = _mm256_castps_si256(m);
            let m16 = _mm_packs_epi32(
                _mm256_castsi256_si128(mi),
                _mm256_extracti128_si256::<1>(mi),
            );
            _mm_storeu_si128(pi, _mm_blendv_epi8(oid, idv, m16));
            for (k, sp) in spread.iter().enumerate() {
                let qk = _mm256_add_ps(_mm256_permutevar8x32_ps(qc, *sp), dqv);
                let ps = sq.as_mut_ptr().add(4 * c + 8 * k);
                let pd = sid.as_mut_ptr().add(4 * c + 8 * k) as *mut __m256i;
                let (oq, oid) = if store {
                    (zero, notri)
                } else {
                    (_mm256_loadu_ps(ps), _mm256_loadu_si256(pd))
                };
                let m = _mm256_cmp_ps::<_CMP_GT_OQ>(qk, oq);
                _mm256_storeu_ps(ps, _mm256_blendv_ps(oq, qk, m));
                _mm256_storeu_si256(pd, _mm256_blendv_epi8(oid, slotv, _mm256_castps_si256(m)));
            }
            c += 8;
        }
    }
}

/// The first pixel `e ≥ i` of a row (4 samples per pixel, `row` its
/// owners) before which every pixel from `i` has all its samples owned by
/// `s0`, found 8 pixels at a time; stops early (the caller finishes the scan
/// pixel by pixel) within the last 8 pixels of the row.
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn run_end4_avx2(row: &[u32], mut i: usize, s0: u32) -> usize {
    use std::arch::x86_64::*;
    let n = row.len() / 4;
    let sv = _mm256_set1_epi32(s0 as i32);
    while i + 8 <= n {
        let mut bits = 0u32;
        for k in 0..4 {
            // SAFETY: pixels i..i + 8 are in the row (4 owners each).
            let v =
                unsafe { _mm256_loadu_si256(row.as_ptr().add(4 * i + 8 * k) as *const __m256i) };
            let eq = _mm256_cmpeq_epi32(v, sv);
            bits |= (_mm256_movemask_ps(_mm256_castsi256_ps(eq)) as u32) << (8 * k);
        }
        if bits != u32::MAX {
            // Pixel t is uniform iff its 4 bits (4t..4t + 4) are all set.
            let mut t = 0;
            while (bits >> (4 * t)) & 0xF == 0xF {
                t += 1;
            }
            return i + t;
        }
        i += 8;
    }
    i
}

/// Mip levels of `slot`'s triangle for row `yl`, from the exact
/// texture-coordinate derivatives at `xl` (the first point of the row
/// shaded; the footprint varies little along one tile row), cached per row.
#[inline(always)]
fn row_levels(slot: &mut Slot, j: i32, xl: f32, yl: f32, sh: &Shading) -> Levels {
    if slot.lv_row == j {
        return slot.lv;
    }
    let [pq, pu, pv, _] = slot.planes;
    let wz = 1.0 / (pq[0] + pq[1] * xl + pq[2] * yl).max(1e-6);
    let u = (pu[0] + pu[1] * xl + pu[2] * yl) * wz;
    let v = (pv[0] + pv[1] * xl + pv[2] * yl) * wz;
    let dudx = (pu[1] - u * pq[1]) * wz;
    let dvdx = (pv[1] - v * pq[1]) * wz;
    let dudy = (pu[2] - u * pq[2]) * wz;
    let dvdy = (pv[2] - v * pq[2]) * wz;
    let rho2 = (dudx * dudx + dvdx * dvdx).max(dudy * dudy + dvdy * dvdy);
    let lv = sh.textures[slot.tex as usize].levels(0.5 * fast_log2(rho2.max(1e-12)) + sh.lod_bias);
    slot.lv_row = j;
    slot.lv = lv;
    lv
}

/// Shaded gray of `slot`'s triangle at pixel centre `(xl, yl)` (scalar path).
#[inline(always)]
fn shade_px(slot: &mut Slot, j: i32, xl: f32, yl: f32, sh: &Shading) -> f32 {
    let lv = row_levels(slot, j, xl, yl, sh);
    let [pq, pu, pv, ps] = slot.planes;
    let wz = 1.0 / (pq[0] + pq[1] * xl + pq[2] * yl).max(1e-6);
    let u = (pu[0] + pu[1] * xl + pu[2] * yl) * wz;
    let v = (pv[0] + pv[1] * xl + pv[2] * yl) * wz;
    // An edge pixel's centre may lie outside the triangle, where the
    // perspective-correct shade is extrapolated; seen edge-on (q → 0 beyond
    // the plane's horizon: a camera on or under the floor, inside an
    // object) it blows up, to gray levels of −3·10⁷ (found by the property
    // tests, issue 14). A shade is a gray level times a Lambert factor in
    // [0, 1], so it is kept in [0, 255]; inside the triangle nothing changes.
    #[allow(clippy::manual_clamp)]
    let s = ((ps[0] + ps[1] * xl + ps[2] * yl) * wz)
        .max(0.0)
        .min(MAX_SHADE);
    s * (1.0 + slot.contrast * sh.textures[slot.tex as usize].sample(&lv, u, v))
}

/// The largest shade of a vertex: a gray level (0–255) times a Lambert
/// factor (at most 1).
const MAX_SHADE: f32 = 255.0;

/// Shades the pixels `[i0, i1)` of row `j`, all wholly owned by `slot`'s
/// triangle, [`LANES`] at a time, into `out` (the row's gray levels).
#[inline(always)]
fn shade_run(slot: &mut Slot, j: i32, i0: usize, i1: usize, sh: &Shading, out: &mut [f32]) {
    let yl = j as f32 + 0.5;
    let mid = (i0 + i1) as f32 * 0.5;
    let lv = row_levels(slot, j, mid, yl, sh);
    let [pq, pu, pv, ps] = slot.planes;
    let (q_row, u_row, v_row, s_row) = (
        pq[0] + pq[2] * yl,
        pu[0] + pu[2] * yl,
        pv[0] + pv[2] * yl,
        ps[0] + ps[2] * yl,
    );
    let tex = &sh.textures[slot.tex as usize];
    let contrast = slot.contrast;
    let mut i = i0;
    while i < i1 {
        let mut u = [0f32; LANES];
        let mut v = [0f32; LANES];
        let mut s = [0f32; LANES];
        for k in 0..LANES {
            // Via i32: the int-to-float conversion vectorises (same value).
            let xl = (i as i32 + k as i32) as f32 + 0.5;
            // Perspective-correct attributes at the pixel centre.
            let wz = 1.0 / (pq[1] * xl + q_row).max(1e-6);
            u[k] = (pu[1] * xl + u_row) * wz;
            v[k] = (pv[1] * xl + v_row) * wz;
            s[k] = (ps[1] * xl + s_row) * wz;
        }
        let n = tex.sample_lanes(&lv, &u, &v);
        let g: [f32; LANES] = std::array::from_fn(|k| s[k] * (1.0 + contrast * n[k]));
        if i + LANES <= i1 {
            out[i..i + LANES].copy_from_slice(&g);
        } else {
            out[i..i1].copy_from_slice(&g[..i1 - i]);
        }
        i += LANES;
    }
}

/// Shading pass over a `tw × th` tile after [`cover_tile`] ran for all its
/// triangles: writes every pixel's gray level (mean of its samples) to
/// `buf.gray`.
#[inline(always)]
pub fn shade_tile<const S: usize>(tw: usize, th: usize, buf: &mut TileBuf, sh: &Shading) {
    buf.flush();
    let avx2 = buf.avx2;
    let _ = avx2; // used on x86-64 only
    let TileBuf {
        sid, gray, slots, ..
    } = buf;
    let inv = 1.0 / S as f32;
    let uniform = |p: usize| -> Option<u32> {
        let s = &sid[p * S..p * S + S];
        s.iter().all(|&x| x == s[0]).then_some(s[0])
    };
    for j in 0..th {
        let rowp = j * TILE;
        let yl = j as f32 + 0.5;
        let out = &mut gray[rowp..rowp + TILE];
        let mut i = 0;
        while i < tw {
            if let Some(s0) = uniform(rowp + i) {
                let mut e = i + 1;
                #[cfg(target_arch = "x86_64")]
                if S == 4 && avx2 {
                    let row = &sid[rowp * S..(rowp + tw) * S];
                    // SAFETY: AVX2 is available (detected by `TileBuf::new`).
                    e = unsafe { run_end4_avx2(row, e, s0) };
                }
                while e < tw && uniform(rowp + e) == Some(s0) {
                    e += 1;
                }
                if s0 == NO_TRI {
                    out[i..e].fill(sh.background);
                } else {
                    shade_run(&mut slots[s0 as usize], j as i32, i, e, sh, out);
                }
                i = e;
                continue;
            }
            // Edge pixel: shade once per distinct owner, weight by its samples.
            let sb = (rowp + i) * S;
            let xl = i as f32 + 0.5;
            let mut acc = 0.0f32;
            for k in 0..S {
                let o = sid[sb + k];
                if sid[sb..sb + k].contains(&o) {
                    continue;
                }
                let count = sid[sb + k..sb + S].iter().filter(|&&x| x == o).count() as f32;
                let col = if o == NO_TRI {
                    sh.background
                } else {
                    shade_px(&mut slots[o as usize], j as i32, xl, yl, sh)
                };
                acc += col * count;
            }
            out[i] = acc * inv;
            i += 1;
        }
    }
}
