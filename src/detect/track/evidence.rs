//! A track's integrated evidence for its motion type: a sequential test on
//! the region's divergence relative to the background's (Eq. 17), and the
//! track's existence probability from its hits and misses.
//!
//! **Model.** At pair `k` the region's affine fit (§5.3, Eq. 11) gives its
//! divergence `d_k = (a2 + a6)/2` and the background's `b_k` (1/s). For a
//! static surface `d = W/Z = 1/τc` (Eq. 17), so the object's own motion in
//! depth shows as `δ_k = d_k − b_k`, the difference of the two inverse
//! times-to-collision: `δ > 0` closes in faster than the static scene
//! would (approaching), `δ < 0` slower (receding). Each pair is a noisy
//! measurement `δ_k = μ + ε_k`, `ε_k ~ N(0, σ_k²)`, of a constant `μ` over the
//! track, where `σ_k` is the least-squares standard deviation of `d_k`
//! ([`divergence_std`]: residual variance × `[N⁻¹]` of the region's normal
//! matrix, inflated for the overlap of the derivative cells) floored at
//! `min_divergence_std`. The background's own variance is neglected (its fit
//! has many times the region's samples).
//!
//! **Posterior.** With a flat prior, `μ | δ_1…δ_n ~ N(μ̂, s²)`,
//! `μ̂ = Σ w_k δ_k / Σ w_k`, `w_k = 1/σ_k²`, `s² = χ̄² / Σ w_k` where
//! `χ̄² = max(1, Σ w_k (δ_k − μ̂)² / (n − 1))` (for `n ≥ 2`) inflates the
//! spread when the pairs scatter more than their `σ_k` claim (the Birge
//! ratio of a weighted mean).
//!
//! **Decision rule.** The per-pair rule of `[detection.verdict]` is kept with
//! the integrated numbers: with the threshold `θ = Σ w_k θ_k / Σ w_k`,
//! `θ_k = max(divergence_ratio · |b_k|, min_divergence_difference)`, the
//! classes are approaching `μ > θ`, lateral `|μ| ≤ θ`, receding `μ < −θ`;
//! the verdict is the class of largest posterior probability (Bayes rule
//! under 0–1 loss), e.g. `P(approaching) = Φ((μ̂ − θ)/s)`. In τc terms:
//! approaching when `1/τc,region − 1/τc,background > θ`.
//!
//! **Confidence** `= P(verdict | δ) · P(track exists)`, in [0, 1]. The
//! existence probability is a sequential likelihood ratio on the
//! hit/miss sequence: prior odds `p0/(1 − p0)`, multiplied by
//! `P_D/P_F` per matched pair and by `(1 − P_D)/(1 − P_F)` per missed one
//! (`[detection.tracking]`), so one spurious region alone never makes a
//! confident track.

use crate::camera::Intrinsics;
use crate::detect::MotionType;
use crate::motion::affine::Moments;

/// The running sums of a track's divergence evidence.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Evidence {
    sw: f64,
    swd: f64,
    swd2: f64,
    swt: f64,
    n: u32,
}

/// The posterior of a track's motion type.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Posterior {
    /// `μ̂`, the weighted mean of `δ_k = d_k − b_k`, 1/s.
    pub mean: f64,
    /// `s`, its posterior standard deviation, 1/s.
    pub std: f64,
    /// `θ`, the integrated verdict threshold, 1/s.
    pub threshold: f64,
    /// Posterior probabilities `[approaching, lateral, receding]` (sum 1).
    pub probabilities: [f64; 3],
}

impl Posterior {
    /// The class of largest posterior probability and that probability.
    pub fn verdict(&self) -> (MotionType, f64) {
        let p = self.probabilities;
        let classes = [
            MotionType::Approaching,
            MotionType::Lateral,
            MotionType::Receding,
        ];
        let mut best = 1;
        for i in [0, 2] {
            if p[i] > p[best] {
                best = i;
            }
        }
        (classes[best], p[best])
    }
}

impl Evidence {
    /// Adds one pair: `delta = d_k − b_k` and its standard deviation `sigma`
    /// (1/s, > 0), and the pair's verdict threshold `threshold` (1/s).
    /// Non-finite or non-positive inputs are ignored.
    pub fn add(&mut self, delta: f64, sigma: f64, threshold: f64) {
        if !(delta.is_finite() && sigma.is_finite() && sigma > 0.0 && threshold.is_finite()) {
            return;
        }
        let w = 1.0 / (sigma * sigma);
        self.sw += w;
        self.swd += w * delta;
        self.swd2 += w * delta * delta;
        self.swt += w * threshold;
        self.n += 1;
    }

    /// Pairs that contributed.
    pub fn pairs(&self) -> u32 {
        self.n
    }

    /// The posterior (see the module doc); `None` before the first pair.
    pub fn posterior(&self) -> Option<Posterior> {
        if self.n == 0 || self.sw <= 0.0 {
            return None;
        }
        let mean = self.swd / self.sw;
        let threshold = self.swt / self.sw;
        let birge = if self.n >= 2 {
            let chi2 = (self.swd2 - self.sw * mean * mean).max(0.0);
            (chi2 / (self.n - 1) as f64).max(1.0)
        } else {
            1.0
        };
        let std = (birge / self.sw).sqrt();
        let above = 1.0 - normal_cdf((threshold - mean) / std);
        let below = normal_cdf((-threshold - mean) / std);
        let lateral = (1.0 - above - below).max(0.0);
        let p = [above, lateral, below];
        if !p.iter().all(|v| v.is_finite()) || !std.is_finite() {
            return None;
        }
        Some(Posterior {
            mean,
            std,
            threshold,
            probabilities: p,
        })
    }
}

/// Existence probability after `hits` matched and `misses` missed pairs:
/// prior odds `p0/(1 − p0)` times `(P_D/P_F)^hits · ((1 − P_D)/(1 − P_F))^misses`.
pub fn existence(hits: u32, misses: u32, p0: f64, pd: f64, pf: f64) -> f64 {
    let l = (p0 / (1.0 - p0)).ln()
        + hits as f64 * (pd / pf).ln()
        + misses as f64 * ((1.0 - pd) / (1.0 - pf)).ln();
    1.0 / (1.0 + (-l).exp())
}

/// Least-squares standard deviation of the divergence `(a2 + a6)/2` of a
/// region's affine fit, 1/s: `σ_d² = c² σ² uᵀN⁻¹u / Δt²` with `N` the normal
/// matrix of the moments `m` (focal units), `u = (0, ½, 0, 0, 0, ½)`,
/// `σ² = (Σ It² − aᵀ rhs)/(n − 6)` the residual variance of `φ·a = −It`
/// (`sum_it2 = Σ It²` over the fit's samples, `a` its parameters per frame)
/// and `c²` the samples per independent one (`cell²`: the derivative cells
/// of neighbouring samples overlap). `None` when the matrix is singular or
/// the fit has no spare sample.
pub fn divergence_std(
    m: &Moments,
    sum_it2: f64,
    params: &[f64; 6],
    cam: &Intrinsics,
    cell: usize,
    dt: f64,
) -> Option<f64> {
    if m.count <= 6 || dt.is_nan() || dt <= 0.0 {
        return None;
    }
    let (n, rhs) = m.normal_equations(cam);
    // Equilibrate before inverting: N = D C D with D = diag(√N_ii).
    let mut dsc = [0.0; 6];
    for (i, v) in dsc.iter_mut().enumerate() {
        let nii = n[(i, i)];
        if !(nii > 0.0 && nii.is_finite()) {
            return None;
        }
        *v = 1.0 / nii.sqrt();
    }
    let c = nalgebra::Matrix6::from_fn(|a, b| n[(a, b)] * dsc[a] * dsc[b]);
    let ci = c.try_inverse()?;
    let u = [0.0, 0.5, 0.0, 0.0, 0.0, 0.5];
    let mut q = 0.0;
    for a in 0..6 {
        for b in 0..6 {
            q += u[a] * u[b] * ci[(a, b)] * dsc[a] * dsc[b];
        }
    }
    let fit: f64 = params.iter().zip(rhs.iter()).map(|(p, r)| p * r).sum();
    let rss = (sum_it2 - fit).max(0.0);
    let var = (cell * cell) as f64 * rss / (m.count - 6) as f64 * q.max(0.0);
    let s = var.sqrt() / dt;
    s.is_finite().then_some(s)
}

/// `Σ It²` over the samples of every kept region of `comps` whose
/// gradient exceeds `threshold` (the samples its moments hold), into `out`.
pub fn region_sum_it2(
    comps: &crate::detect::regions::Components,
    threshold: f64,
    d: &crate::motion::Derivatives,
    out: &mut Vec<f64>,
) {
    out.clear();
    out.resize(comps.list.len(), 0.0);
    let thr2 = (threshold * threshold) as f32;
    for (r, (c, o)) in comps.list.iter().zip(out.iter_mut()).enumerate() {
        let id = r as u32 + 1;
        let [i0, j0, i1, j1] = c.bbox;
        if i1 >= d.width || j1 >= d.height || i0 > i1 || j0 > j1 {
            continue;
        }
        for j in j0..=j1 {
            let row = j * d.width + i0..j * d.width + i1 + 1;
            for (((&l, &ix), &iy), &it) in comps.index[row.clone()]
                .iter()
                .zip(&d.ix[row.clone()])
                .zip(&d.iy[row.clone()])
                .zip(&d.it[row])
            {
                if l == id && ix * ix + iy * iy > thr2 {
                    *o += f64::from(it) * f64::from(it);
                }
            }
        }
    }
}

/// The standard normal CDF `Φ(z)`, from the complementary error function
/// (Numerical Recipes' Chebyshev fit, relative error < 1.2·10⁻⁷).
pub fn normal_cdf(z: f64) -> f64 {
    if z.is_nan() {
        return 0.5;
    }
    0.5 * erfc(-z / std::f64::consts::SQRT_2)
}

fn erfc(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let r = t
        * (-z * z - 1.265_512_23
            + t * (1.000_023_68
                + t * (0.374_091_96
                    + t * (0.096_784_18
                        + t * (-0.186_288_06
                            + t * (0.278_868_07
                                + t * (-1.135_203_98
                                    + t * (1.488_515_87
                                        + t * (-0.822_152_23 + t * 0.170_872_77)))))))))
            .exp();
    if x >= 0.0 {
        r
    } else {
        2.0 - r
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normal_cdf_values() {
        assert!((normal_cdf(0.0) - 0.5).abs() < 1e-7);
        assert!((normal_cdf(1.0) - 0.841_344_746).abs() < 1e-6);
        assert!((normal_cdf(-1.959_964) - 0.025).abs() < 1e-6);
        assert!(normal_cdf(40.0) <= 1.0 && normal_cdf(-40.0) >= 0.0);
    }

    #[test]
    fn posterior_and_decision_rule() {
        let mut e = Evidence::default();
        assert!(e.posterior().is_none());
        e.add(0.3, 0.1, 0.05);
        let p1 = e.posterior().unwrap();
        assert_eq!(p1.verdict().0, MotionType::Approaching);
        e.add(0.32, 0.1, 0.05);
        e.add(0.28, 0.1, 0.05);
        let p3 = e.posterior().unwrap();
        assert!(p3.verdict().1 > p1.verdict().1, "{p1:?} {p3:?}");
        assert!((p3.probabilities.iter().sum::<f64>() - 1.0).abs() < 1e-9);
        let mut l = Evidence::default();
        for d in [0.04, -0.03, 0.01, -0.02] {
            l.add(d, 0.05, 0.08);
        }
        assert_eq!(l.posterior().unwrap().verdict().0, MotionType::Lateral);
        let mut r = Evidence::default();
        r.add(-0.4, 0.05, 0.08);
        assert_eq!(r.posterior().unwrap().verdict().0, MotionType::Receding);
        // Scatter beyond the claimed σ widens the posterior (Birge ratio).
        let mut s = Evidence::default();
        for d in [0.5, -0.3, 0.6, -0.2] {
            s.add(d, 0.01, 0.05);
        }
        assert!(s.posterior().unwrap().std > 0.1);
        // Bad input is ignored, not NaN.
        s.add(f64::NAN, 0.1, 0.05);
        s.add(0.1, 0.0, 0.05);
        assert_eq!(s.pairs(), 4);
    }

    #[test]
    fn existence_rises_with_hits_and_falls_with_misses() {
        let e = |h, m| existence(h, m, 0.1, 0.9, 0.3);
        assert!((e(1, 0) - 0.25).abs() < 1e-12);
        assert!((e(3, 0) - 0.75).abs() < 1e-12);
        assert!(e(4, 0) > e(3, 0) && e(3, 1) < e(3, 0));
    }
}
