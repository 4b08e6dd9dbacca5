//! dynservo's own software rasterizer for the floor scene of §6.2–6.3.
//!
//! Pipeline per frame (no allocation in steady state):
//! 1. vertices to camera space (static geometry and the moving box at its
//!    pose), Lambertian shading of the box's vertices with the fixed light;
//! 2. per primitive — a triangle, or a whole convex planar surface (box
//!    face, cylinder cap, the floor's cover) as one convex polygon
//!    (`surface::convex_polygon`), so that its internal edges are never
//!    tested: trivial frustum reject, clipping in camera space against the
//!    near plane and a guard band (`clip`), projection with the pinhole
//!    model `u = fx X/Z + cx`, `v = fy Y/Z + cy` (Eq. 2 in pixels), back-face
//!    culling, setup;
//! 3. binning into 64×64 tiles and tiled rasterization (`raster`);
//! 4. optional seeded sensor noise.
//!
//! Anti-aliasing (the estimators differentiate the image, so aliasing is
//! error): textures are procedural noise baked into mipmapped tiles at
//! renderer creation and sampled trilinearly with the exact perspective
//! footprint (`texture`); silhouettes are anti-aliased by 4× rotated-grid
//! multisampling (shading once per pixel and triangle, coverage and depth per
//! sample). The report's acquisition path ([`Acquisition::Report`]: render at
//! 4× and keep one pixel in 4×4 without filtering) is rendered exactly as
//! that: one point sample per pixel at its centre with the texture filtered
//! for the 4× finer footprint (mip bias −2), which equals rendering at 4× with
//! a principal point chosen so that the kept pixels sit on the output pixel
//! centres.

pub(crate) mod clip;
pub(crate) mod flow;
pub(crate) mod frame;
pub(crate) mod raster;
pub(crate) mod surface;
pub(crate) mod texture;

pub use flow::{exact_flow, point_flow, FlowField};
pub use frame::Frame;

use crate::camera::{CameraError, Intrinsics, Pose};
use crate::scene::rng::{mix, SplitMix64};
use crate::scene::{Acquisition, MeshData, Scene, TextureSpec, BACKGROUND_ID, MOVING_BOX_ID};
use clip::{CamVert, Plane};
use raster::{
    Material, Setup, Shading, TileBuf, TileRect, Viewport, FULL_TILE, MAX_EDGES, RGSS4, TILE,
};
use std::fmt;
use texture::{MipTexture, TEXELS_PER_FEATURE};

/// Near clipping plane distance (m).
pub const NEAR: f32 = 0.01;
/// Gray level of pixels that see no surface.
pub const BACKGROUND_GRAY: f32 = 0.0;

/// Why the renderer cannot be built or cannot render.
#[derive(Debug, Clone, PartialEq)]
pub enum RenderError {
    /// The intrinsics are unusable (zero size, bad focal length…).
    Camera(CameraError),
    /// A pose is not finite or its rotation is the zero quaternion.
    BadPose,
    /// The scene has no triangle to render.
    EmptyScene,
    /// A texture parameter is unusable (scale, contrast, octaves).
    BadTexture(String),
    /// A buffer does not match the intrinsics' size.
    SizeMismatch,
}

impl fmt::Display for RenderError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RenderError::Camera(e) => write!(f, "bad camera: {e}"),
            RenderError::BadPose => write!(f, "pose must be finite with a non-zero rotation"),
            RenderError::EmptyScene => write!(f, "the scene has nothing to render"),
            RenderError::BadTexture(m) => write!(f, "bad texture: {m}"),
            RenderError::SizeMismatch => write!(f, "frame size does not match the intrinsics"),
        }
    }
}

impl std::error::Error for RenderError {}

/// A primitive of the renderer's geometry: a triangle (`n = 3`) or a
/// planar convex polygon of one surface (vertex loop
/// `poly_verts[v0..v0 + n]`, counter-clockwise seen from its front).
#[derive(Debug, Clone, Copy)]
struct Poly {
    v0: u32,
    n: u32,
    m: Material,
}

/// The primitives while the renderer is built: triangles and polygons
/// apart, so that all triangles come first (the order of the setups
/// decides depth ties), vertex loops shared.
#[derive(Debug, Default)]
struct Prims {
    tris: Vec<Poly>,
    polys: Vec<Poly>,
    verts: Vec<u32>,
}

/// Most vertices of a polygon before clipping (each of the five clip
/// planes may add one).
const MAX_POLY_VERTS: usize = MAX_EDGES - 5;

/// The moving box's geometry in its local frame.
#[derive(Debug, Clone, Default)]
struct BoxGeom {
    /// Local positions, normals, texture coordinates, albedo.
    pos: Vec<[f32; 3]>,
    nrm: Vec<[f32; 3]>,
    uv: Vec<[f32; 2]>,
    tris: Vec<[u32; 3]>,
    gray: f32,
    default_pose: Option<Pose>,
}

/// Renders a [`Scene`] seen by a pinhole camera. Build once; each
/// [`Renderer::render`] reuses every buffer.
#[derive(Debug, Clone)]
pub struct Renderer {
    k: Intrinsics,
    textures: Vec<MipTexture>,
    /// Static vertices: world position and attributes (u, v, shade in `CamVert` fields).
    world: Vec<CamVert>,
    /// Triangles first, then polygons.
    prims: Vec<Poly>,
    poly_verts: Vec<u32>,
    boxg: BoxGeom,
    light: [f32; 3],
    ambient: f32,
    noise_sigma: f32,
    seed: u64,
    samples: usize,
    lod_bias: f32,
    frame_index: u64,
    /// Rasterize with the AVX2-compiled loop (`crate::simd::avx2()` at
    /// construction, like the tile buffers and textures).
    #[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
    avx2: bool,
    // Scratch.
    cam: Vec<CamVert>,
    codes: Vec<u32>,
    setups: Vec<Setup>,
    edges: Vec<[f64; 3]>,
    bin_count: Vec<u32>,
    bin_start: Vec<u32>,
    bin_items: Vec<u32>,
    tile: TileBuf,
}

fn check_texture(name: &str, t: &TextureSpec) -> Result<(), RenderError> {
    if !(t.scale.is_finite() && t.scale > 0.0) {
        return Err(RenderError::BadTexture(format!(
            "{name}: scale must be finite and > 0 (got {})",
            t.scale
        )));
    }
    if !(t.contrast.is_finite() && (0.0..1.0).contains(&t.contrast)) {
        return Err(RenderError::BadTexture(format!(
            "{name}: contrast must be in [0, 1)"
        )));
    }
    if !(t.octave_gain.is_finite() && t.octave_gain > 0.0) {
        return Err(RenderError::BadTexture(format!(
            "{name}: octave gain must be finite and > 0"
        )));
    }
    if !(1..=7).contains(&t.octaves) {
        return Err(RenderError::BadTexture(format!(
            "{name}: octaves must be in 1..=7"
        )));
    }
    Ok(())
}

fn lambert(n: [f32; 3], l: [f32; 3], ambient: f32) -> f32 {
    let c = (n[0] * l[0] + n[1] * l[1] + n[2] * l[2]).max(0.0);
    ambient + (1.0 - ambient) * c
}

fn bake(size: u32, t: &TextureSpec) -> MipTexture {
    MipTexture::bake_with_gain(size, t.octaves, t.octave_gain as f32, t.seed)
}

impl Renderer {
    /// Builds the renderer: validates the camera and the scene, triangulates
    /// the geometry and bakes the textures (floor 1024², clutter and box 256²
    /// texels with mip chains). Whether the rasterizer and the textures
    /// run their AVX2 or portable kernels (bit-identical results; the
    /// `DYNSERVO_SIMD` environment variable forces the portable ones) is
    /// decided here, once.
    pub fn new(k: Intrinsics, scene: &Scene) -> Result<Renderer, RenderError> {
        k.validate().map_err(RenderError::Camera)?;
        check_texture("floor", &scene.floor.texture)?;
        if !scene.clutter.is_empty() {
            check_texture("clutter", &scene.clutter_texture)?;
        }
        if let Some(b) = &scene.moving_box {
            check_texture("moving_box", &b.texture)?;
        }
        let l = scene.light_dir;
        if !(l.is_finite()
            && l.length() > 1e-12
            && scene.ambient.is_finite()
            && scene.noise_sigma.is_finite())
        {
            return Err(RenderError::BadTexture(
                "light direction, ambient and noise must be finite".into(),
            ));
        }
        let l = l.normalize();
        let light = [l.x as f32, l.y as f32, l.z as f32];
        let ambient = scene.ambient.clamp(0.0, 1.0) as f32;
        let textures = vec![
            bake(1024, &scene.floor.texture),
            bake(256, &scene.clutter_texture),
            bake(
                256,
                scene
                    .moving_box
                    .as_ref()
                    .map(|b| &b.texture)
                    .unwrap_or(&scene.clutter_texture),
            ),
        ];
        let mut world = Vec::new();
        let mut prims = Prims::default();
        let mut boxg = BoxGeom::default();
        let mut next_surf = 0u32;
        for m in scene.triangle_meshes() {
            let (tex, spec, seed) = match m.object_id {
                0 => (0u8, scene.floor.texture, 0u64),
                MOVING_BOX_ID => (
                    2u8,
                    scene
                        .moving_box
                        .map(|b| b.texture)
                        .unwrap_or(scene.clutter_texture),
                    0,
                ),
                id => {
                    let s = scene
                        .clutter
                        .iter()
                        .find(|o| o.id == id)
                        .map(|o| o.texture_seed)
                        .unwrap_or(0);
                    (1u8, scene.clutter_texture, s)
                }
            };
            let texel = (spec.scale / TEXELS_PER_FEATURE) as f32;
            let tsize = textures[tex as usize].size as f32;
            let off = [
                ((seed & 0xFFFF) as f32 / 65536.0) * tsize,
                ((seed >> 16 & 0xFFFF) as f32 / 65536.0) * tsize,
            ];
            let uv = |s: [f32; 2]| [s[0] / texel + off[0], s[1] / texel + off[1]];
            if m.object_id == MOVING_BOX_ID {
                boxg = BoxGeom {
                    tris: m.triangles.clone(),
                    pos: m.positions.clone(),
                    nrm: m.normals.clone(),
                    uv: m.surface_m.iter().map(|&s| uv(s)).collect(),
                    gray: m.gray.first().copied().unwrap_or(0.0),
                    default_pose: scene.moving_box.map(|b| b.start_pose),
                };
                continue;
            }
            next_surf = push_mesh(
                &m,
                &mut world,
                &mut prims,
                tex,
                spec.contrast as f32,
                light,
                ambient,
                uv,
                next_surf,
            );
        }
        let base = world.len() as u32;
        let contrast = scene
            .moving_box
            .map(|b| b.texture.contrast as f32)
            .unwrap_or(0.0);
        let box_attrs: Vec<[f32; surface::ATTRS]> = (0..boxg.pos.len())
            .map(|i| {
                let (t, n) = (boxg.uv[i], boxg.nrm[i]);
                [t[0], t[1], n[0], n[1], n[2]]
            })
            .collect();
        let (surfs, _) = surface::surface_ids(&boxg.pos, &box_attrs, &boxg.tris, next_surf);
        push_surfaces(
            &boxg.pos,
            &boxg.tris,
            &surfs,
            base,
            Material {
                tex: 2,
                contrast,
                id: MOVING_BOX_ID,
                surf: 0,
            },
            &mut prims,
        );
        let Prims {
            tris: mut all,
            polys,
            verts: poly_verts,
        } = prims;
        all.extend(polys);
        if all.is_empty() {
            return Err(RenderError::EmptyScene);
        }
        // At most one setup per primitive, with at most n + 5 edges (each
        // clip plane adds one vertex).
        let max_edges: usize = all.iter().map(|p| p.n as usize + 5).sum();
        let (samples, lod_bias) = match scene.acquisition {
            Acquisition::Direct if scene.antialias_samples >= 4 => (4, 0.0),
            Acquisition::Direct => (1, 0.0),
            Acquisition::Report => (1, -2.0),
        };
        let nverts = world.len() + boxg.pos.len();
        let (tiles_x, tiles_y) = (k.width.div_ceil(TILE), k.height.div_ceil(TILE));
        Ok(Renderer {
            k,
            textures,
            world,
            setups: Vec::with_capacity(all.len()),
            edges: Vec::with_capacity(max_edges),
            prims: all,
            poly_verts,
            boxg,
            light,
            ambient,
            noise_sigma: scene.noise_sigma.max(0.0) as f32,
            seed: scene.seed,
            samples,
            lod_bias,
            frame_index: 0,
            avx2: crate::simd::avx2(),
            cam: vec![CamVert::default(); nverts],
            codes: vec![0; nverts],
            bin_count: vec![0; tiles_x * tiles_y],
            bin_start: vec![0; tiles_x * tiles_y + 1],
            bin_items: Vec::new(),
            tile: TileBuf::new(samples),
        })
    }

    /// The camera intrinsics.
    pub fn intrinsics(&self) -> &Intrinsics {
        &self.k
    }

    /// Sets the standard deviation of the sensor noise, gray levels (the
    /// scene's `noise_sigma`; ≤ 0 or not finite: none).
    pub fn set_noise_sigma(&mut self, sigma: f64) {
        self.noise_sigma = if sigma.is_finite() {
            sigma.max(0.0) as f32
        } else {
            0.0
        };
    }

    /// Sets the index of the next rendered frame (seeds the sensor noise;
    /// incremented by every [`Renderer::render`]).
    pub fn set_frame_index(&mut self, n: u64) {
        self.frame_index = n;
    }

    /// Renders the scene seen from `camera` (world_from_camera) with the
    /// moving box at `moving_box_pose` (world_from_box; `None` = its start
    /// pose) into `frame`, resizing it if needed. No allocation in steady state.
    pub fn render(
        &mut self,
        camera: &Pose,
        moving_box_pose: Option<&Pose>,
        frame: &mut Frame,
    ) -> Result<(), RenderError> {
        for p in [Some(camera), moving_box_pose].into_iter().flatten() {
            if !p.is_finite() || p.rotation.length() < 1e-9 {
                return Err(RenderError::BadPose);
            }
        }
        let (w, h) = (self.k.width, self.k.height);
        frame.resize(w, h);
        frame.frame_index = self.frame_index;
        let cam_from_world = glam::DMat3::from_quat(camera.rotation.normalize().inverse());
        let rf = cam_from_world.to_cols_array().map(|v| v as f32);
        let c = camera.translation;
        // World → camera for the static vertices (relative to the camera centre).
        let ns = self.world.len();
        let (cxw, cyw, czw) = (c.x as f32, c.y as f32, c.z as f32);
        let m = glam::Mat3::from_cols_array(&rf);
        for (dst, src) in self.cam[..ns].iter_mut().zip(&self.world) {
            let v = m * glam::Vec3::new(src.p[0] - cxw, src.p[1] - cyw, src.p[2] - czw);
            *dst = CamVert {
                p: [v.x, v.y, v.z],
                ..*src
            };
        }
        if let Some(bp) = moving_box_pose.copied().or(self.boxg.default_pose) {
            if !self.boxg.pos.is_empty() {
                let br = glam::DMat3::from_quat(bp.rotation.normalize());
                let cam_from_box = cam_from_world * br;
                let t = cam_from_world * (bp.translation - c);
                let mb =
                    glam::Mat3::from_cols_array(&cam_from_box.to_cols_array().map(|v| v as f32));
                let tb = t.as_vec3();
                let brf = glam::Mat3::from_cols_array(&br.to_cols_array().map(|v| v as f32));
                for (i, dst) in self.cam[ns..].iter_mut().enumerate() {
                    let p = self.boxg.pos[i];
                    let v = mb * glam::Vec3::from_array(p) + tb;
                    let n = brf * glam::Vec3::from_array(self.boxg.nrm[i]);
                    dst.p = [v.x, v.y, v.z];
                    dst.u = self.boxg.uv[i][0];
                    dst.v = self.boxg.uv[i][1];
                    dst.s = self.boxg.gray * lambert(n.to_array(), self.light, self.ambient);
                }
            }
        } else {
            // No pose known: put the box behind the camera so it is culled.
            for dst in self.cam[ns..].iter_mut() {
                dst.p = [0.0, 0.0, -1.0];
            }
        }
        let (fx, fy, cx, cy) = (
            self.k.fx as f32,
            self.k.fy as f32,
            self.k.cx as f32,
            self.k.cy as f32,
        );
        let (wf, hf) = (w as f32, h as f32);
        let guard = wf.max(hf);
        let clip_planes = clip::clip_planes(wf, hf, fx, fy, cx, cy, NEAR, guard);
        let img_planes = clip::clip_planes(wf, hf, fx, fy, cx, cy, NEAR, 0.0);
        // Outcodes: bits 0–4 clip planes (guard band), bits 5–9 image planes.
        for (code, v) in self.codes.iter_mut().zip(&self.cam) {
            *code = clip::outcode(&clip_planes, &v.p) | (clip::outcode(&img_planes, &v.p) << 5);
        }
        self.setups.clear();
        self.edges.clear();
        let vp = Viewport {
            k: [fx, fy, cx, cy],
            w: w as i32,
            h: h as i32,
        };
        for pr in &self.prims {
            let vs = &self.poly_verts[pr.v0 as usize..(pr.v0 + pr.n) as usize];
            let (mut all, mut any) = (u32::MAX, 0u32);
            for &i in vs {
                all &= self.codes[i as usize];
                any |= self.codes[i as usize];
            }
            if all >> 5 != 0 {
                continue; // entirely outside one image plane or behind the near plane
            }
            let clip_mask = any & 0x1F;
            if clip_mask == 0 && vs.len() == 3 {
                let [a, b, c] = [0, 1, 2].map(|k| &self.cam[vs[k] as usize]);
                if let Some(s) = raster::setup([a, b, c], &vp, pr.m, &mut self.edges) {
                    self.setups.push(s);
                }
                continue;
            }
            let mut poly = [CamVert::default(); MAX_EDGES];
            for (d, &i) in poly.iter_mut().zip(vs) {
                *d = self.cam[i as usize];
            }
            let mut n = vs.len();
            if clip_mask != 0 {
                n = clip::clip_polygon(&clip_planes as &[Plane], clip_mask, &mut poly, n);
            }
            if let Some(s) = raster::setup_poly(&poly[..n], &vp, pr.m, &mut self.edges) {
                self.setups.push(s);
            }
        }
        self.bin();
        self.raster_all(frame);
        if self.noise_sigma > 0.0 {
            let mut rng = SplitMix64::stream(self.seed, mix(self.frame_index ^ 0x5E45_0000));
            let scale = self.noise_sigma * 3.0f32.sqrt() / 65536.0;
            for g in frame.gray.data.iter_mut() {
                let r = rng.next_u64();
                // Irwin–Hall(4): sum of four 16-bit uniforms, centred and scaled to unit variance.
                let s = (r & 0xFFFF) + (r >> 16 & 0xFFFF) + (r >> 32 & 0xFFFF) + (r >> 48);
                *g += (s as f32 - 2.0 * 65535.0) * scale;
            }
        }
        self.frame_index += 1;
        Ok(())
    }

    fn bin(&mut self) {
        let tiles_x = self.k.width.div_ceil(TILE);
        let (w, h) = (self.k.width, self.k.height);
        let nt = self.bin_count.len();
        self.bin_count.fill(0);
        let range = |s: &Setup| {
            let x0 = s.bbox[0] as usize / TILE;
            let x1 = (s.bbox[2] as usize - 1) / TILE;
            let y0 = s.bbox[1] as usize / TILE;
            let y1 = (s.bbox[3] as usize - 1) / TILE;
            (x0, x1, y0, y1)
        };
        for s in &self.setups {
            let (x0, x1, y0, y1) = range(s);
            for ty in y0..=y1 {
                for tx in x0..=x1 {
                    self.bin_count[ty * tiles_x + tx] += 1;
                }
            }
        }
        self.bin_start[0] = 0;
        for t in 0..nt {
            self.bin_start[t + 1] = self.bin_start[t] + self.bin_count[t];
        }
        self.bin_items.clear();
        self.bin_items.resize(self.bin_start[nt] as usize, 0);
        self.bin_count.fill(0);
        for (i, s) in self.setups.iter().enumerate() {
            let (x0, x1, y0, y1) = range(s);
            for ty in y0..=y1 {
                for tx in x0..=x1 {
                    let (px, py) = (tx * TILE, ty * TILE);
                    let (qx, qy) = ((px + TILE).min(w), (py + TILE).min(h));
                    let Some(full) = raster::classify(
                        s.edges(&self.edges),
                        px as f64,
                        py as f64,
                        qx as f64,
                        qy as f64,
                    ) else {
                        continue;
                    };
                    let t = ty * tiles_x + tx;
                    let flag = if full { FULL_TILE } else { 0 };
                    self.bin_items[(self.bin_start[t] + self.bin_count[t]) as usize] =
                        i as u32 | flag;
                    self.bin_count[t] += 1;
                }
            }
        }
    }

    fn raster_all(&mut self, frame: &mut Frame) {
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: the CPU supports AVX2 (`simd::avx2()` checked it at
            // construction). Only the instruction selection changes (no FMA
            // contraction): the results are bit-identical to the generic
            // path (checked by the SIMD parity tests, `src/simd_tests.rs`).
            unsafe { self.raster_all_avx2(frame) };
            return;
        }
        self.raster_all_impl(frame)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn raster_all_avx2(&mut self, frame: &mut Frame) {
        self.raster_all_impl(frame)
    }

    #[inline(always)]
    fn raster_all_impl(&mut self, frame: &mut Frame) {
        if self.samples == 4 {
            self.raster_all_s::<4>(&RGSS4, frame);
        } else {
            self.raster_all_s::<1>(&[[0.0, 0.0]], frame);
        }
    }

    /// Rasterizes every tile with `S` samples per pixel at `offsets`.
    #[inline(always)]
    fn raster_all_s<const S: usize>(&mut self, offsets: &[[f32; 2]; S], frame: &mut Frame) {
        let (w, h) = (self.k.width, self.k.height);
        let tiles_x = w.div_ceil(TILE);
        let sh = Shading {
            textures: &self.textures,
            lod_bias: self.lod_bias,
            background: BACKGROUND_GRAY,
        };
        for ty in 0..h.div_ceil(TILE) {
            for tx in 0..tiles_x {
                let t = ty * tiles_x + tx;
                let (x0, y0) = (tx * TILE, ty * TILE);
                let (tw, th) = (TILE.min(w - x0), TILE.min(h - y0));
                self.tile.clear(BACKGROUND_ID);
                let start = self.bin_start[t] as usize;
                let items = &self.bin_items[start..start + self.bin_count[t] as usize];
                // Pass 1: coverage and depth of every sample; pass 2: shade
                // each pixel once per triangle that owns one of its samples.
                for &item in items {
                    let (i, full) = (item & !FULL_TILE, item & FULL_TILE != 0);
                    let t = &self.setups[i as usize];
                    let e = t.edges(&self.edges);
                    let r = TileRect {
                        x: x0 as i32,
                        y: y0 as i32,
                        w: tw as i32,
                        h: th as i32,
                    };
                    raster::cover_tile_any::<S>(t, e, r, offsets, full, &mut self.tile);
                }
                raster::shade_tile::<S>(tw, th, &mut self.tile, &sh);
                for j in 0..th {
                    let dst = (y0 + j) * w + x0;
                    let src = j * TILE;
                    frame.gray.data[dst..dst + tw].copy_from_slice(&self.tile.gray[src..src + tw]);
                    frame.ids[dst..dst + tw].copy_from_slice(&self.tile.cid[src..src + tw]);
                    for (d, &q) in frame.depth.data[dst..dst + tw]
                        .iter_mut()
                        .zip(&self.tile.cq[src..src + tw])
                    {
                        *d = if q > 0.0 { 1.0 / q } else { 0.0 };
                    }
                }
            }
        }
    }
}

/// Appends a static mesh (world frame) to the renderer's geometry, its
/// triangles numbered into surfaces from `first_surf`; returns the next free
/// surface id.
#[allow(clippy::too_many_arguments)]
fn push_mesh(
    m: &MeshData,
    world: &mut Vec<CamVert>,
    prims: &mut Prims,
    tex: u8,
    contrast: f32,
    light: [f32; 3],
    ambient: f32,
    uv: impl Fn([f32; 2]) -> [f32; 2],
    first_surf: u32,
) -> u32 {
    let base = world.len() as u32;
    for i in 0..m.positions.len() {
        let t = uv(m.surface_m[i]);
        world.push(CamVert {
            p: m.positions[i],
            u: t[0],
            v: t[1],
            s: m.gray[i] * lambert(m.normals[i], light, ambient),
        });
    }
    let attrs: Vec<[f32; surface::ATTRS]> = world[base as usize..]
        .iter()
        .map(|v| [v.u, v.v, v.s, 0.0, 0.0])
        .collect();
    let (mut surfs, next) = surface::surface_ids(&m.positions, &attrs, &m.triangles, first_surf);
    let mut triangles = &m.triangles[..];
    // A one-surface grid (the floor) is rasterized as its two-triangle
    // cover: same image, no internal edges.
    let cover = surfs
        .iter()
        .all(|&s| s == surfs[0])
        .then(|| surface::rectangle_cover(&m.positions, &m.triangles))
        .flatten();
    if let Some(c) = &cover {
        triangles = &c[..];
        surfs.truncate(2);
    }
    push_surfaces(
        &m.positions,
        triangles,
        &surfs,
        base,
        Material {
            tex,
            contrast,
            id: m.object_id,
            surf: 0,
        },
        prims,
    );
    next
}

/// Appends a mesh's triangles (vertex indices offset by `base`) grouped by
/// surface: a surface whose triangles tile a convex polygon becomes one
/// polygon, the others stay triangles. `mat` is their material, its `surf`
/// replaced by each triangle's surface id.
fn push_surfaces(
    pos: &[[f32; 3]],
    triangles: &[[u32; 3]],
    surfs: &[u32],
    base: u32,
    mat: Material,
    prims: &mut Prims,
) {
    let mut done = vec![false; triangles.len()];
    for k in 0..triangles.len() {
        if done[k] {
            continue;
        }
        let members: Vec<usize> = (k..triangles.len())
            .filter(|&i| !done[i] && surfs[i] == surfs[k])
            .collect();
        let group: Vec<[u32; 3]> = members.iter().map(|&i| triangles[i]).collect();
        if let Some(lp) = surface::convex_polygon(pos, &group, MAX_POLY_VERTS) {
            prims.polys.push(Poly {
                v0: prims.verts.len() as u32,
                n: lp.len() as u32,
                m: Material {
                    surf: surfs[k],
                    ..mat
                },
            });
            prims.verts.extend(lp.iter().map(|&i| i + base));
            for &i in &members {
                done[i] = true;
            }
            continue;
        }
        done[k] = true;
        prims.tris.push(Poly {
            v0: prims.verts.len() as u32,
            n: 3,
            m: Material {
                surf: surfs[k],
                ..mat
            },
        });
        prims.verts.extend(triangles[k].map(|i| i + base));
    }
}

/// Renders one frame of `scene` as 8-bit gray (row-major, `k.width × k.height`):
/// a one-shot convenience for `dynservo render` (allocates; use [`Renderer`]
/// in loops). `frame_index` seeds the sensor noise.
pub fn render_to_u8(
    scene: &Scene,
    k: Intrinsics,
    camera: &Pose,
    moving_box_pose: Option<&Pose>,
    frame_index: u64,
) -> Result<Vec<u8>, RenderError> {
    let mut r = Renderer::new(k, scene)?;
    r.set_frame_index(frame_index);
    let mut f = Frame::new(&k);
    r.render(camera, moving_box_pose, &mut f)?;
    Ok(f.gray.to_u8())
}

#[cfg(test)]
mod tests;
