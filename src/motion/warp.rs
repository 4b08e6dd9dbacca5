//! Warping a frame by an affine motion (bilinear), the step that makes the
//! robust estimator incremental.

use crate::camera::Intrinsics;
use crate::image::GrayImage;
use crate::observation::AffineParams;

/// Writes `out(p) = src(p + d(p))` where `d` is the pixel displacement per
/// frame predicted by `a` (Eq. 11, focal units per frame, centred on the
/// principal point of `cam`) at the centre of pixel `p`. Bilinear
/// interpolation; samples falling outside `src` are clamped to its border.
/// Returns the largest displacement (pixels) at the four image corners, which
/// bounds it everywhere (the displacement is affine). `out` is reused.
pub fn warp_affine_into(
    src: &GrayImage,
    cam: &Intrinsics,
    a: &AffineParams,
    out: &mut GrayImage,
) -> f64 {
    let (w, h) = (src.width, src.height);
    if w == 0 || h == 0 || src.data.len() != w * h {
        out.reset(w, h);
        return 0.0;
    }
    // Every output sample is written below.
    out.resize_for_overwrite(w, h);
    #[cfg(target_arch = "x86_64")]
    if crate::simd::avx2() {
        // SAFETY: `simd::avx2()` is true only if the CPU supports AVX2.
        return unsafe { warp_avx2(src, cam, a, out) };
    }
    warp_impl(src, cam, a, out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn warp_avx2(
    src: &GrayImage,
    cam: &Intrinsics,
    a: &AffineParams,
    out: &mut GrayImage,
) -> f64 {
    warp_impl(src, cam, a, out)
}

#[inline(always)]
fn warp_impl(src: &GrayImage, cam: &Intrinsics, a: &AffineParams, out: &mut GrayImage) -> f64 {
    let (w, h) = (src.width, src.height);
    let p = a.0;
    let (fx, fy) = (cam.fx, cam.fy);
    let disp = |u: f64, v: f64| {
        let (x, y) = ((u - cam.cx) / fx, (v - cam.cy) / fy);
        (
            fx * (p[0] + p[1] * x + p[2] * y),
            fy * (p[3] + p[4] * x + p[5] * y),
        )
    };
    let mut dmax: f64 = 0.0;
    for (u, v) in [
        (0.0, 0.0),
        (w as f64, 0.0),
        (0.0, h as f64),
        (w as f64, h as f64),
    ] {
        let (du, dv) = disp(u, v);
        dmax = dmax.max(du.hypot(dv));
    }
    // Per pixel step along a row, in pixels: d(du)/du = a2, d(dv)/du = a5 fy/fx.
    let (su, sv) = (p[1] as f32, (p[4] * fy / fx) as f32);
    let data = &src.data;
    for j in 0..h {
        let (du0, dv0) = disp(0.5, j as f64 + 0.5);
        // Sample position in index coordinates (pixel centre = integer).
        let (bx, by) = (du0 as f32, j as f32 + dv0 as f32);
        let o = &mut out.data[j * w..(j + 1) * w];
        warp_row(o, data, w, h, |fi| (fi + bx + su * fi, by + sv * fi));
    }
    dmax
}

/// Writes `out(p) = src(p + d(p))` for the quadratic planar model
/// `(a, q)` of the quadratic planar model (`motion/quadratic.rs`) (focal units per frame, centred on
/// the principal point). Bilinear, clamped to the border like
/// [`warp_affine_into`]. Returns the largest displacement (pixels) over a
/// 9 × 9 grid spanning the image (corners and edges included). `out` is reused.
pub fn warp_quadratic_into(
    src: &GrayImage,
    cam: &Intrinsics,
    a: &AffineParams,
    q: [f64; 2],
    out: &mut GrayImage,
) -> f64 {
    let (w, h) = (src.width, src.height);
    if w == 0 || h == 0 || src.data.len() != w * h {
        out.reset(w, h);
        return 0.0;
    }
    // Every output sample is written below.
    out.resize_for_overwrite(w, h);
    #[cfg(target_arch = "x86_64")]
    if crate::simd::avx2() {
        // SAFETY: `simd::avx2()` is true only if the CPU supports AVX2.
        return unsafe { warp_quadratic_avx2(src, cam, a, q, out) };
    }
    warp_quadratic_impl(src, cam, a, q, out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn warp_quadratic_avx2(
    src: &GrayImage,
    cam: &Intrinsics,
    a: &AffineParams,
    q: [f64; 2],
    out: &mut GrayImage,
) -> f64 {
    warp_quadratic_impl(src, cam, a, q, out)
}

#[inline(always)]
fn warp_quadratic_impl(
    src: &GrayImage,
    cam: &Intrinsics,
    a: &AffineParams,
    q: [f64; 2],
    out: &mut GrayImage,
) -> f64 {
    let (w, h) = (src.width, src.height);
    let p = a.0;
    let (fx, fy) = (cam.fx, cam.fy);
    let mut dmax: f64 = 0.0;
    for gj in 0..9 {
        for gi in 0..9 {
            let (u, v) = (w as f64 * gi as f64 / 8.0, h as f64 * gj as f64 / 8.0);
            let f = crate::camera::FocalPoint::new((u - cam.cx) / fx, (v - cam.cy) / fy);
            let (du, dv) = crate::motion::quadratic::quadratic_flow_at(a, q, f);
            dmax = dmax.max((fx * du).hypot(fy * dv));
        }
    }
    let x0 = (0.5 - cam.cx) / fx;
    let data = &src.data;
    for j in 0..h {
        let y = (j as f64 + 0.5 - cam.cy) / fy;
        // du(i) = du0 + s1 i + s2 i², dv(i) = dv0 + t1 i (pixels, column i).
        let (ca, cb) = (p[0] + p[2] * y, p[1] + q[1] * y);
        let (cc, cd) = (p[3] + p[5] * y + q[1] * y * y, p[4] + q[0] * y);
        let du0 = (fx * (ca + cb * x0 + q[0] * x0 * x0)) as f32;
        let s1 = (cb + 2.0 * q[0] * x0) as f32;
        let s2 = (q[0] / fx) as f32;
        let dv0 = (fy * (cc + cd * x0)) as f32;
        let t1 = (fy * cd / fx) as f32;
        let by = j as f32 + dv0;
        let o = &mut out.data[j * w..(j + 1) * w];
        warp_row(o, data, w, h, |fi| {
            (fi + du0 + (s1 + s2 * fi) * fi, by + t1 * fi)
        });
    }
    dmax
}

/// Fills one output row `o` with bilinear samples of `data` (`w × h`) at the
/// index positions `pos(column)`, 8 columns at a time: positions are computed
/// lane-wise, and the unclamped gather is used when all 8 are interior (the
/// common case); otherwise each sample is clamped to the image.
#[inline(always)]
fn warp_row(o: &mut [f32], data: &[f32], w: usize, h: usize, pos: impl Fn(f32) -> (f32, f32)) {
    let (umax, vmax) = ((w - 1) as f32, (h - 1) as f32);
    const G: usize = 8;
    let mut i0 = 0;
    while i0 + G <= w {
        let mut qx = [0f32; G];
        let mut qy = [0f32; G];
        for l in 0..G {
            (qx[l], qy[l]) = pos((i0 + l) as f32);
        }
        let inside = (0..G).all(|l| qx[l] >= 0.0 && qy[l] >= 0.0 && qx[l] < umax && qy[l] < vmax);
        if inside {
            let mut xi = [0i32; G];
            let mut yi = [0i32; G];
            let mut tx = [0f32; G];
            let mut ty = [0f32; G];
            for l in 0..G {
                // i32 conversions are single instructions; both are ≥ 0 here.
                xi[l] = qx[l] as i32;
                yi[l] = qy[l] as i32;
                tx[l] = qx[l] - xi[l] as f32;
                ty[l] = qy[l] - yi[l] as f32;
            }
            for l in 0..G {
                let k = yi[l] as usize * w + xi[l] as usize;
                let (a, b, c, d) = (data[k], data[k + 1], data[k + w], data[k + w + 1]);
                let top = a + tx[l] * (b - a);
                let bot = c + tx[l] * (d - c);
                o[i0 + l] = top + ty[l] * (bot - top);
            }
        } else {
            for l in 0..G {
                o[i0 + l] = sample_clamped(data, w, h, qx[l], qy[l]);
            }
        }
        i0 += G;
    }
    for (i, oi) in o.iter_mut().enumerate().skip(i0) {
        let (x, y) = pos(i as f32);
        *oi = sample_clamped(data, w, h, x, y);
    }
}

/// Bilinear sample at index coordinates `(qx, qy)` clamped to the image.
#[inline(always)]
fn sample_clamped(data: &[f32], w: usize, h: usize, qx: f32, qy: f32) -> f32 {
    let (umax, vmax) = ((w - 1) as f32, (h - 1) as f32);
    let qx = if qx.is_finite() {
        qx.clamp(0.0, umax)
    } else {
        0.0
    };
    let qy = if qy.is_finite() {
        qy.clamp(0.0, vmax)
    } else {
        0.0
    };
    let (x0, y0) = (
        (qx as i32 as usize).min(w.saturating_sub(2)),
        (qy as i32 as usize).min(h.saturating_sub(2)),
    );
    let (tx, ty) = (qx - x0 as i32 as f32, qy - y0 as i32 as f32);
    let x1 = (x0 + 1).min(w - 1);
    let y1 = (y0 + 1).min(h - 1);
    let (r0, r1) = (&data[y0 * w..], &data[y1 * w..]);
    let top = r0[x0] + tx * (r0[x1] - r0[x0]);
    let bot = r1[x0] + tx * (r1[x1] - r1[x0]);
    top + ty * (bot - top)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn warping_a_linear_ramp_shifts_it_exactly() {
        let cam = Intrinsics::new(20, 10, 50.0, 40.0, 10.0, 5.0).unwrap();
        let mut src = GrayImage::new(20, 10);
        for j in 0..10 {
            for i in 0..20 {
                src.set(i, j, (2.0 * i as f64 + 3.0 * j as f64) as f32);
            }
        }
        // Translation by (0.5, −0.25) pixels plus a small zoom.
        let a = AffineParams([0.5 / 50.0, 0.01, 0.0, -0.25 / 40.0, 0.0, 0.01]);
        let mut out = GrayImage::default();
        let dmax = warp_affine_into(&src, &cam, &a, &mut out);
        assert!(dmax > 0.5 && dmax < 1.0, "dmax {dmax}");
        // The quadratic warp with q = 0 agrees with the affine one.
        let mut outq = GrayImage::default();
        let dq = warp_quadratic_into(&src, &cam, &a, [0.0; 2], &mut outq);
        assert!((dq - dmax).abs() < 1e-9, "{dq} vs {dmax}");
        for (x, y) in out.data.iter().zip(&outq.data) {
            assert!((x - y).abs() < 1e-3);
        }
        for j in 2..8 {
            for i in 2..18 {
                let (u, v) = (i as f64 + 0.5, j as f64 + 0.5);
                let du = 0.5 + 0.01 * (u - 10.0);
                let dv = -0.25 + 0.01 * (v - 5.0);
                let want = 2.0 * (i as f64 + du) + 3.0 * (j as f64 + dv);
                assert!((out.get(i, j) as f64 - want).abs() < 1e-3, "({i},{j})");
            }
        }
        // A quadratic field on the ramp: out = 2 (i + du) + 3 (j + dv).
        let q = [0.05, -0.08];
        warp_quadratic_into(&src, &cam, &a, q, &mut outq);
        for j in 2..8 {
            for i in 2..18 {
                let f = cam.to_focal(crate::camera::PixelPoint {
                    u: i as f64 + 0.5,
                    v: j as f64 + 0.5,
                });
                let (du, dv) = crate::motion::quadratic::quadratic_flow_at(&a, q, f);
                let want = 2.0 * (i as f64 + 50.0 * du) + 3.0 * (j as f64 + 40.0 * dv);
                assert!((outq.get(i, j) as f64 - want).abs() < 1e-3, "q ({i},{j})");
            }
        }
    }
}
