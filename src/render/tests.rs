//! Tests of the rasterizer: geometry against the pinhole model, buffers,
//! anti-aliasing, determinism, exact flow, errors and (ignored) timing.

use super::*;
use crate::scene::{floor_camera_pose, SceneConfig, FLOOR_ID};
use glam::DVec3;

fn scene_with(f: impl FnOnce(&mut SceneConfig)) -> Scene {
    let mut c = SceneConfig::default();
    f(&mut c);
    Scene::from_config(&c).unwrap()
}

fn project(k: &Intrinsics, cam: &Pose, p: DVec3) -> (f64, f64, f64) {
    let c = cam.inverse_transform_point(p);
    (k.fx * c.x / c.z + k.cx, k.fy * c.y / c.z + k.cy, c.z)
}

/// Analytic depth (camera z) of the floor plane z = 0 seen through pixel (i, j).
fn floor_depth(k: &Intrinsics, cam: &Pose, i: usize, j: usize) -> Option<f64> {
    let f = k.pixel_centre_focal(i, j);
    let d = cam.rotation * DVec3::new(f.x, f.y, 1.0);
    let t = -cam.translation.z / d.z;
    (t > 0.0).then_some(t)
}

#[test]
fn marker_centroid_lands_on_the_pinhole_projection() {
    let k = Intrinsics::new(200, 150, 180.0, 190.0, 97.3, 77.9).unwrap();
    let scene = scene_with(|c| {
        c.clutter.count = 0;
        c.moving_box.half_extents = [0.1, 0.07, 0.0005];
        c.moving_box.start = [0.1, 0.05];
        c.moving_box.yaw_deg = 30.0;
    });
    let cam = Pose::look_at(DVec3::new(0.0, 0.0, 1.0), DVec3::ZERO, DVec3::X);
    let mut r = Renderer::new(k, &scene).unwrap();
    let mut f = Frame::new(&k);
    r.render(&cam, None, &mut f).unwrap();
    let (mut su, mut sv, mut n) = (0.0, 0.0, 0.0);
    for j in 0..k.height {
        for i in 0..k.width {
            if f.ids[j * k.width + i] == MOVING_BOX_ID {
                su += i as f64 + 0.5;
                sv += j as f64 + 0.5;
                n += 1.0;
            }
        }
    }
    let (u, v, _) = project(&k, &cam, DVec3::new(0.1, 0.05, 0.001));
    let err = ((su / n - u).powi(2) + (sv / n - v).powi(2)).sqrt();
    assert!(
        n > 500.0 && err < 0.5,
        "centroid error {err} px over {n} px"
    );
    // The area matches too (parallelogram of the projected top face), within 2%.
    let area = 0.2 * 0.14 * k.fx * k.fy / (1.0 - 0.001f64).powi(2);
    assert!((n / area - 1.0).abs() < 0.02, "area {n} vs {area}");
}

#[test]
fn floor_depth_matches_the_plane_and_has_no_holes_at_70_degrees() {
    for (incl, contrast) in [(60.0f64, 0.0), (70.0, 0.0), (45.0, 0.4)] {
        let scene = scene_with(|c| {
            c.clutter.count = 0;
            c.moving_box.enabled = false;
            c.floor.texture.contrast = contrast;
        });
        let k = Intrinsics::report_default();
        let cam = floor_camera_pose(DVec3::ZERO, 0.6, incl.to_radians());
        let mut r = Renderer::new(k, &scene).unwrap();
        let mut f = Frame::new(&k);
        r.render(&cam, None, &mut f).unwrap();
        let flat = scene.floor.gray as f32 * lambert([0.0, 0.0, 1.0], r.light, r.ambient);
        let mut worst = 0.0f64;
        for j in 0..k.height {
            for i in 0..k.width {
                let p = j * k.width + i;
                assert_eq!(f.ids[p], FLOOR_ID, "hole at ({i},{j}) incl {incl}");
                let g = f.gray.data[p];
                assert!(g.is_finite());
                if contrast == 0.0 {
                    // An untextured floor is exactly uniform: no cracks, no streaks.
                    assert!((g - flat).abs() < 1e-3 * flat, "({i},{j}) {g} vs {flat}");
                }
                let z = floor_depth(&k, &cam, i, j).unwrap();
                worst = worst.max((f.depth.data[p] as f64 / z - 1.0).abs());
            }
        }
        assert!(worst < 1e-3, "depth rel error {worst} at {incl}°");
    }
}

/// Convex hull (counter-clockwise in a y-down image as listed) by monotone chain.
fn hull(mut p: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    p.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let cross = |o: (f64, f64), a: (f64, f64), b: (f64, f64)| {
        (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0)
    };
    let mut h: Vec<(f64, f64)> = Vec::new();
    for pass in 0..2 {
        let start = h.len();
        let it: Vec<_> = if pass == 0 {
            p.clone()
        } else {
            p.iter().rev().cloned().collect()
        };
        for q in it {
            while h.len() >= start + 2 && cross(h[h.len() - 2], h[h.len() - 1], q) <= 0.0 {
                h.pop();
            }
            h.push(q);
        }
        h.pop();
    }
    h
}

/// Signed distance to a convex polygon (positive inside).
fn signed_dist(h: &[(f64, f64)], q: (f64, f64)) -> f64 {
    let mut d = f64::MAX;
    for i in 0..h.len() {
        let (a, b) = (h[i], h[(i + 1) % h.len()]);
        let (ex, ey) = (b.0 - a.0, b.1 - a.1);
        let l = ex.hypot(ey);
        d = d.min(((q.1 - a.1) * ex - (q.0 - a.0) * ey) / l);
    }
    d
}

#[test]
fn box_mask_matches_its_outline_and_occludes_the_floor() {
    let scene = scene_with(|c| {
        c.clutter.count = 0;
        c.moving_box.yaw_deg = 20.0;
    });
    let k = Intrinsics::report_default();
    let cam = crate::scene::default_camera_pose();
    let b = scene.moving_box.unwrap();
    let pose = Pose {
        rotation: b.start_pose.rotation,
        translation: b.start_pose.translation + DVec3::new(0.03, 0.1, 0.0),
    };
    let mut r = Renderer::new(k, &scene).unwrap();
    let mut f = Frame::new(&k);
    r.render(&cam, Some(&pose), &mut f).unwrap();
    let hx = b.half_extents;
    let mut corners = Vec::new();
    for s in 0..8 {
        let l = DVec3::new(
            if s & 1 == 0 { -hx.x } else { hx.x },
            if s & 2 == 0 { -hx.y } else { hx.y },
            if s & 4 == 0 { -hx.z } else { hx.z },
        );
        let (u, v, _) = project(&k, &cam, pose.transform_point(l));
        corners.push((u, v));
    }
    let mut h = hull(corners);
    if signed_dist(
        &h,
        h.iter().fold((0.0, 0.0), |a, p| {
            (a.0 + p.0 / h.len() as f64, a.1 + p.1 / h.len() as f64)
        }),
    ) < 0.0
    {
        h.reverse();
    }
    let (mut inside, mut bad) = (0, 0);
    for j in 0..k.height {
        for i in 0..k.width {
            let d = signed_dist(&h, (i as f64 + 0.5, j as f64 + 0.5));
            let is_box = f.ids[j * k.width + i] == MOVING_BOX_ID;
            if d > 1.0 {
                inside += 1;
                bad += (!is_box) as i32;
            } else if d < -1.0 {
                bad += is_box as i32;
            }
            if is_box {
                // Occlusion: the box is nearer than the floor behind it
                // (strictly inside its outline; touching the floor at its bottom edge).
                let z = floor_depth(&k, &cam, i, j).unwrap();
                let zb = f.depth.data[j * k.width + i] as f64;
                assert!(zb <= z * (1.0 + 1e-5));
                if d > 1.0 {
                    assert!(zb < z, "({i},{j}) box {zb} floor {z}");
                }
            }
        }
    }
    assert!(
        inside > 300 && bad == 0,
        "inside {inside}, mismatches {bad}"
    );
    let c = project(&k, &cam, pose.translation);
    let p = c.1 as usize * k.width + c.0 as usize;
    assert_eq!(f.ids[p], MOVING_BOX_ID);
    assert!(
        (f.depth.data[p] as f64)
            < floor_depth(&k, &cam, c.0 as usize, c.1 as usize).unwrap() - 0.02
    );
}

#[test]
fn same_seed_same_image_and_no_allocation_in_steady_state() {
    let scene = scene_with(|c| c.noise_sigma = 2.0);
    let k = Intrinsics::report_default();
    let cam = crate::scene::default_camera_pose();
    let mut r1 = Renderer::new(k, &scene).unwrap();
    let mut r2 = Renderer::new(
        k,
        &Scene::from_config(&SceneConfig {
            noise_sigma: 2.0,
            ..Default::default()
        })
        .unwrap(),
    )
    .unwrap();
    let (mut f1, mut f2) = (Frame::new(&k), Frame::new(&k));
    r1.render(&cam, None, &mut f1).unwrap();
    r2.render(&cam, None, &mut f2).unwrap();
    assert!(f1
        .gray
        .data
        .iter()
        .zip(&f2.gray.data)
        .all(|(a, b)| a.to_bits() == b.to_bits()));
    // Next frame: different noise, same scene.
    let ptrs = (
        f1.gray.data.as_ptr(),
        r1.setups.capacity(),
        r1.bin_items.capacity(),
    );
    r1.render(&cam, None, &mut f1).unwrap();
    let diff: f32 = f1
        .gray
        .data
        .iter()
        .zip(&f2.gray.data)
        .map(|(a, b)| (a - b).abs())
        .sum::<f32>()
        / f1.gray.data.len() as f32;
    assert!(diff > 0.5 && diff < 4.0, "mean noise difference {diff}");
    assert_eq!(
        ptrs,
        (
            f1.gray.data.as_ptr(),
            r1.setups.capacity(),
            r1.bin_items.capacity()
        )
    );
    // Another seed gives another image.
    let other = scene_with(|c| c.seed = 77);
    let mut r3 = Renderer::new(k, &other).unwrap();
    let mut f3 = Frame::new(&k);
    r3.render(&cam, None, &mut f3).unwrap();
    assert_ne!(f3.gray, f2.gray);
    assert!(f3.gray.all_finite());
}

#[test]
fn exact_flow_predicts_the_second_frame() {
    let scene = scene_with(|c| c.clutter.count = 0);
    let k = Intrinsics::report_default();
    let cam0 = crate::scene::default_camera_pose();
    let cam1 = Pose {
        rotation: glam::DQuat::from_rotation_z(0.01) * cam0.rotation,
        translation: cam0.translation + DVec3::new(0.02, 0.01, -0.01),
    };
    let b0 = scene.moving_box.unwrap().start_pose;
    let b1 = Pose {
        rotation: b0.rotation,
        translation: b0.translation + DVec3::new(0.0, 0.02, 0.0),
    };
    let mut r = Renderer::new(k, &scene).unwrap();
    let (mut f0, mut f1) = (Frame::new(&k), Frame::new(&k));
    r.render(&cam0, Some(&b0), &mut f0).unwrap();
    r.render(&cam1, Some(&b1), &mut f1).unwrap();
    let mut flow = FlowField::default();
    exact_flow(&k, &f0, &cam0, &cam1, Some(&b0), Some(&b1), &mut flow).unwrap();
    let (mut checked, mut box_checked, mut max_dz) = (0, 0, 0.0f64);
    for j in 4..k.height - 4 {
        for i in 4..k.width - 4 {
            let p = j * k.width + i;
            assert!(flow.valid[p]);
            let f = k.pixel_centre_focal(i, j);
            let q = k.to_pixel(crate::camera::FocalPoint::new(
                f.x + flow.dx.data[p] as f64,
                f.y + flow.dy.data[p] as f64,
            ));
            let (qi, qj) = (q.u.floor() as usize, q.v.floor() as usize);
            if qi >= k.width || qj >= k.height {
                continue;
            }
            // Away from silhouettes, the same object is seen there, at the predicted depth.
            let id0 = f0.ids[p];
            let neigh = (-2i32..=2).all(|d| {
                (-2i32..=2).all(|e| {
                    f0.ids[(j as i32 + e) as usize * k.width + (i as i32 + d) as usize] == id0
                })
            });
            if !neigh {
                continue;
            }
            let q1 = f1.ids[qj * k.width + qi];
            if q1 != id0 {
                continue; // may be newly occluded
            }
            let z0 = f0.depth.data[p] as f64;
            let mut pw = cam0.transform_point(DVec3::new(f.x * z0, f.y * z0, z0));
            if id0 == MOVING_BOX_ID {
                pw = b1.transform_point(b0.inverse_transform_point(pw));
                box_checked += 1;
            }
            let z1 = cam1.inverse_transform_point(pw).z;
            max_dz = max_dz.max((f1.depth.data[qj * k.width + qi] as f64 / z1 - 1.0).abs());
            checked += 1;
        }
    }
    assert!(
        checked > 15_000 && box_checked > 100,
        "{checked} {box_checked}"
    );
    assert!(max_dz < 0.01, "depth at flowed position off by {max_dz}");
}

#[test]
fn bad_inputs_are_errors() {
    let scene = Scene::from_config(&SceneConfig::default()).unwrap();
    let mut k = Intrinsics::report_default();
    k.fx = 0.0;
    assert!(matches!(
        Renderer::new(k, &scene),
        Err(RenderError::Camera(CameraError::BadFocal(_)))
    ));
    let mut k = Intrinsics::report_default();
    k.width = 0;
    assert!(matches!(
        Renderer::new(k, &scene),
        Err(RenderError::Camera(CameraError::ZeroSize))
    ));
    let k = Intrinsics::report_default();
    let mut r = Renderer::new(k, &scene).unwrap();
    let mut f = Frame::new(&k);
    let mut cam = crate::scene::default_camera_pose();
    cam.translation.x = f64::NAN;
    assert_eq!(r.render(&cam, None, &mut f), Err(RenderError::BadPose));
    let mut cam = crate::scene::default_camera_pose();
    cam.rotation = glam::DQuat::from_xyzw(0.0, 0.0, 0.0, 0.0);
    assert_eq!(r.render(&cam, None, &mut f), Err(RenderError::BadPose));
    let mut empty = scene.clone();
    empty.floor.half_size = 0.0;
    empty.clutter.clear();
    empty.moving_box = None;
    assert_eq!(
        Renderer::new(k, &empty).unwrap_err(),
        RenderError::EmptyScene
    );
    let mut bad = scene.clone();
    bad.floor.texture.scale = 0.0;
    assert!(matches!(
        Renderer::new(k, &bad),
        Err(RenderError::BadTexture(_))
    ));
    let mut flow = FlowField::default();
    let small = Intrinsics::from_hfov(10, 10, 0.5).unwrap();
    assert_eq!(
        exact_flow(&small, &f, &cam, &cam, None, None, &mut flow),
        Err(RenderError::SizeMismatch)
    );
}

#[test]
fn report_acquisition_is_aliased_point_sampling() {
    let k = Intrinsics::report_default();
    let cam = crate::scene::default_camera_pose();
    let direct = Scene::from_config(&SceneConfig::default()).unwrap();
    let report = scene_with(|c| c.acquisition = Acquisition::Report);
    let img = |s: &Scene| {
        let mut r = Renderer::new(k, s).unwrap();
        let mut f = Frame::new(&k);
        r.render(&cam, None, &mut f).unwrap();
        f
    };
    let (a, b) = (img(&direct), img(&report));
    assert_eq!(a.ids, b.ids);
    // Finer texture detail survives in the report's path: more high-frequency energy.
    let hf = |f: &Frame| -> f64 {
        let w = f.width();
        (1..f.height())
            .flat_map(|j| (1..w).map(move |i| (i, j)))
            .map(|(i, j)| {
                let d = f.gray.data[j * w + i] - f.gray.data[j * w + i - 1];
                (d * d) as f64
            })
            .sum()
    };
    assert!(hf(&b) > 1.2 * hf(&a), "report {} direct {}", hf(&b), hf(&a));
}

/// Fraction of floor pixels (with an all-floor 7×7 neighbourhood) whose
/// gradient magnitude after the report's 5-tap Gaussian (σ = 0.75, §6.2)
/// reaches `min_grad` gray levels per pixel (central differences).
fn floor_gradient_fraction(f: &Frame, min_grad: f32) -> f64 {
    const K: [f32; 5] = [0.0223211, 0.229742, 0.495015, 0.229742, 0.0223211];
    let (w, h) = (f.width(), f.height());
    let at = |d: &[f32], i: isize, j: isize| {
        d[j.clamp(0, h as isize - 1) as usize * w + i.clamp(0, w as isize - 1) as usize]
    };
    let mut tmp = vec![0f32; w * h];
    let mut sm = vec![0f32; w * h];
    for j in 0..h as isize {
        for i in 0..w as isize {
            tmp[j as usize * w + i as usize] = (0..5)
                .map(|t| K[t] * at(&f.gray.data, i + t as isize - 2, j))
                .sum();
        }
    }
    for j in 0..h as isize {
        for i in 0..w as isize {
            sm[j as usize * w + i as usize] =
                (0..5).map(|t| K[t] * at(&tmp, i, j + t as isize - 2)).sum();
        }
    }
    let (mut n, mut ok) = (0usize, 0usize);
    for j in 3..h - 3 {
        for i in 3..w - 3 {
            let floor =
                (j - 3..=j + 3).all(|y| (i - 3..=i + 3).all(|x| f.ids[y * w + x] == FLOOR_ID));
            if !floor {
                continue;
            }
            let gx = 0.5 * (sm[j * w + i + 1] - sm[j * w + i - 1]);
            let gy = 0.5 * (sm[(j + 1) * w + i] - sm[(j - 1) * w + i]);
            n += 1;
            ok += ((gx * gx + gy * gy).sqrt() >= min_grad) as usize;
        }
    }
    ok as f64 / n.max(1) as f64
}

#[test]
fn dense_floor_has_gradient_everywhere_after_the_report_smoothing() {
    // The estimators need gradient everywhere at their scale (§6.2: 5-tap
    // Gaussian, σ = 0.75 px): at least 3 gray levels/pixel on 90% of the
    // floor in the default view, for several seeds (dense floor texture).
    let k = Intrinsics::report_default();
    let cam = crate::scene::default_camera_pose();
    for seed in [1, 2, 3] {
        let scene = scene_with(|c| {
            c.seed = seed;
            c.floor.texture = crate::scene::TextureConfig::dense_floor();
        });
        let mut r = Renderer::new(k, &scene).unwrap();
        let mut f = Frame::new(&k);
        r.render(&cam, None, &mut f).unwrap();
        let frac = floor_gradient_fraction(&f, 3.0);
        assert!(
            frac >= 0.9,
            "seed {seed}: {frac:.3} of the floor has |grad| >= 3"
        );
    }
}

/// Coverage of a convex polygon rasterized as one [`raster::setup_poly`]
/// equals the coverage of its fan of triangles (the same boundary edges;
/// the fan's internal edges are shared, so they leave neither holes nor
/// double coverage): same centre depth and id in every pixel, every
/// sample owned, and the polygon's interior shaded like the fan's.
#[test]
fn convex_polygon_covers_exactly_what_its_triangle_fan_covers() {
    let (w, h) = (64i32, 64i32);
    let k = [70.0f32, 70.0, 31.7, 30.2];
    for (m, rot) in [(5usize, 0.1f32), (16, 0.7), (24, 2.0), (4, 0.3)] {
        // A tilted regular m-gon (counter-clockwise seen from the camera
        // side, i.e. front-facing), in front of the camera.
        let ring: Vec<CamVert> = (0..m)
            .map(|i| {
                let a = rot - std::f32::consts::TAU * i as f32 / m as f32;
                let (x, y) = (0.35 * a.cos(), 0.3 * a.sin());
                CamVert {
                    p: [x, y, 1.0 + 0.4 * x - 0.2 * y],
                    u: 100.0 * x,
                    v: 80.0 * y,
                    s: 120.0,
                }
            })
            .collect();
        let mut edges = Vec::new();
        let vp = raster::Viewport { k, w, h };
        let mat = raster::Material {
            tex: 0,
            contrast: 0.3,
            id: 7,
            surf: 0,
        };
        let poly = raster::setup_poly(&ring, &vp, mat, &mut edges).expect("front-facing polygon");
        let fan: Vec<raster::Setup> = (1..m - 1)
            .filter_map(|i| raster::setup([&ring[0], &ring[i], &ring[i + 1]], &vp, mat, &mut edges))
            .collect();
        assert_eq!(fan.len(), m - 2);
        let cover = |setups: &[raster::Setup]| {
            let mut buf = TileBuf::new(4);
            let mut out = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
            for ty in (0..h).step_by(TILE) {
                for tx in (0..w).step_by(TILE) {
                    let (tw, th) = ((w - tx).min(TILE as i32), (h - ty).min(TILE as i32));
                    buf.clear(0);
                    for s in setups {
                        let e = s.edges(&edges);
                        let b = [tx as f64, ty as f64, (tx + tw) as f64, (ty + th) as f64];
                        let Some(full) = raster::classify(e, b[0], b[1], b[2], b[3]) else {
                            continue;
                        };
                        let r = raster::TileRect {
                            x: tx,
                            y: ty,
                            w: tw,
                            h: th,
                        };
                        raster::cover_tile_any::<4>(s, e, r, &RGSS4, full, &mut buf);
                    }
                    // Flush a tile no triangle touched.
                    raster::shade_tile::<4>(
                        tw as usize,
                        th as usize,
                        &mut buf,
                        &Shading {
                            textures: &[texture::MipTexture::bake(64, 2, 1)],
                            lod_bias: 0.0,
                            background: -1.0,
                        },
                    );
                    for j in 0..th as usize {
                        for i in 0..tw as usize {
                            let p = j * TILE + i;
                            out.0.push(buf.cq[p]);
                            out.1.push(buf.cid[p]);
                            out.2.push(
                                buf.sid[4 * p..4 * p + 4]
                                    .iter()
                                    .all(|&o| o != raster::NO_TRI),
                            );
                            out.3.push(buf.gray[p]);
                        }
                    }
                }
            }
            out
        };
        let (pq, pid, pown, pgray) = cover(std::slice::from_ref(&poly));
        let (fq, fid, fown, fgray) = cover(&fan);
        assert_eq!(pid, fid, "{m}-gon: centre coverage differs");
        assert_eq!(pown, fown, "{m}-gon: fully owned pixels differ");
        let inside = pid.iter().filter(|&&i| i == 7).count();
        assert!(inside > 300, "{m}-gon covers only {inside} pixels");
        for (a, b) in pq.iter().zip(&fq) {
            assert!(
                (a - b).abs() <= 1e-5 * a.abs().max(1e-3),
                "{m}-gon depth {a} vs {b}"
            );
        }
        // Shading: the fan's triangles share the surface's slot (the first
        // triangle's attribute planes), so the gray levels agree up to the
        // rounding of the planes: measured at most 1.8e-3 gray levels (the
        // 24-gon; gray ≈ 120), asserted ≤ 0.01 in every pixel.
        let worst = pgray
            .iter()
            .zip(&fgray)
            .map(|(a, b)| (a - b).abs())
            .fold(0f32, f32::max);
        assert!(
            worst <= 0.01,
            "{m}-gon shading differs by {worst} gray levels"
        );
    }
}

#[test]
fn render_to_u8_is_the_frame_in_8_bits() {
    let scene = Scene::from_config(&SceneConfig::default()).unwrap();
    let k = Intrinsics::report_default();
    let cam = crate::scene::default_camera_pose();
    let bytes = render_to_u8(&scene, k, &cam, None, 3).unwrap();
    let mut r = Renderer::new(k, &scene).unwrap();
    r.set_frame_index(3);
    let mut f = Frame::new(&k);
    r.render(&cam, None, &mut f).unwrap();
    assert_eq!(bytes.len(), k.width * k.height);
    assert_eq!(bytes, f.gray.to_u8());
    // A textured floor: many gray levels, not a blank image.
    let mut levels = [false; 256];
    for &b in &bytes {
        levels[b as usize] = true;
    }
    assert!(levels.iter().filter(|&&l| l).count() > 100);
    // The frame index drives the sensor noise: with noise, another frame
    // differs; without, frames are equal.
    assert_eq!(bytes, render_to_u8(&scene, k, &cam, None, 4).unwrap());
    let noisy = scene_with(|c| c.noise_sigma = 2.0);
    assert_ne!(
        render_to_u8(&noisy, k, &cam, None, 3).unwrap(),
        render_to_u8(&noisy, k, &cam, None, 4).unwrap()
    );
}
