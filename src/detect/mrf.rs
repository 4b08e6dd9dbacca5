//! Spatial regularisation: a two-label Markov random field with a Potts
//! prior on the 8-neighbourhood, minimised by iterated conditional modes
//! (ICM) as in Bouthemy & François (ref. [9] of the report).
//!
//! Energy of a labelling `l ∈ {static, moving}`:
//! `E(l) = Σ_p U_p(l_p) + β Σ_{p∼q} [l_p ≠ l_q]`. With
//! `ΔU_p = U_p(moving) − U_p(static)` ([`crate::detect::data`]) and `m_p`
//! moving neighbours out of 8, the conditional mode of `p` is "moving" iff
//! `ΔU_p < β (2 m_p − 8)`. Outside the grid counts as static. ICM starts from
//! the data term alone (`ΔU < 0`) and sweeps in raster order, updating in
//! place, until no label changes or the sweep limit is reached; each sweep
//! cannot increase `E`.

/// Reused label buffers of the MRF, padded by one sample on every side.
#[derive(Debug, Clone, Default)]
pub struct Icm {
    /// Labels on the padded grid (`(w + 2) × (h + 2)`, 1 = moving).
    padded: Vec<u8>,
    /// Samples whose label may depend on their neighbours (raster order).
    active: Vec<u32>,
    w: usize,
    h: usize,
}

impl Icm {
    /// Runs ICM on the `w × h` grid of `du` (see the module documentation)
    /// and returns the number of sweeps that changed at least one label.
    pub fn solve(&mut self, du: &[f32], w: usize, h: usize, beta: f64, max_sweeps: usize) -> usize {
        let pw = w + 2;
        self.w = w;
        self.h = h;
        self.padded.clear();
        self.padded.resize(pw * (h + 2), 0);
        if du.len() < w * h {
            return 0;
        }
        for j in 0..h {
            let o = &mut self.padded[(j + 1) * pw + 1..(j + 1) * pw + 1 + w];
            for (o, &v) in o.iter_mut().zip(&du[j * w..(j + 1) * w]) {
                *o = (v < 0.0) as u8;
            }
        }
        let b = beta as f32;
        // Threshold per moving-neighbour count m: moving iff ΔU < β (2m − 8).
        let thr: [f32; 9] = std::array::from_fn(|m| b * (2.0 * m as f32 - 8.0));
        // A sample with |ΔU| ≥ 8β keeps its data label whatever its
        // neighbours: only the others are visited (same result as full
        // sweeps, in the same raster order).
        self.active.clear();
        let bound = 8.0 * b;
        for (k, &v) in du[..w * h].iter().enumerate() {
            let fixed = v.abs() > bound;
            if !fixed {
                self.active.push(k as u32);
            }
        }
        let mut changed_sweeps = 0;
        let lab = &mut self.padded;
        for _ in 0..max_sweeps {
            let mut changed = false;
            for &k in &self.active {
                let k = k as usize;
                let c = (k / w + 1) * pw + k % w + 1;
                let m = moving_neighbours(lab, c, pw);
                let new = (du[k] < thr[m as usize]) as u8;
                changed |= new != lab[c];
                lab[c] = new;
            }
            if !changed {
                break;
            }
            changed_sweeps += 1;
        }
        changed_sweeps
    }

    /// ICM restarted from the current labels inside the rectangle
    /// `[i0, j0, i1, j1)` of the last solve's grid, with the rectangle-local
    /// energies `du` (`(i1 − i0)` wide); labels outside stay fixed. Returns the
    /// number of sweeps that changed a label.
    pub fn refine(&mut self, du: &[f32], rect: [usize; 4], beta: f64, max_sweeps: usize) -> usize {
        let [i0, j0, i1, j1] = rect;
        if i1 > self.w || j1 > self.h || i0 >= i1 || j0 >= j1 || du.len() < (i1 - i0) * (j1 - j0) {
            return 0;
        }
        let (pw, rw) = (self.w + 2, i1 - i0);
        let b = beta as f32;
        let thr: [f32; 9] = std::array::from_fn(|m| b * (2.0 * m as f32 - 8.0));
        // As in `solve`: |ΔU| > 8β fixes the label whatever the neighbours.
        let bound = 8.0 * b;
        self.active.clear();
        for j in j0..j1 {
            let r = (j + 1) * pw;
            for i in i0..i1 {
                let v = du[(j - j0) * rw + i - i0];
                if v.abs() > bound {
                    self.padded[r + i + 1] = (v < 0.0) as u8;
                } else {
                    self.active.push(((j - j0) * rw + i - i0) as u32);
                }
            }
        }
        let lab = &mut self.padded;
        let mut changed_sweeps = 0;
        for _ in 0..max_sweeps {
            let mut changed = false;
            for &k in &self.active {
                let k = k as usize;
                let (i, j) = (i0 + k % rw, j0 + k / rw);
                let c = (j + 1) * pw + i + 1;
                let m = moving_neighbours(lab, c, pw);
                let new = (du[k] < thr[m as usize]) as u8;
                changed |= new != lab[c];
                lab[c] = new;
            }
            if !changed {
                break;
            }
            changed_sweeps += 1;
        }
        changed_sweeps
    }

    /// Label of sample `(i, j)` after [`Icm::solve`] (1 = moving).
    #[cfg(test)]
    pub fn label(&self, i: usize, j: usize) -> u8 {
        self.padded[(j + 1) * (self.w + 2) + i + 1]
    }

    /// The labels of row `j` after [`Icm::solve`] (1 = moving).
    #[inline]
    pub fn row(&self, j: usize) -> &[u8] {
        let pw = self.w + 2;
        &self.padded[(j + 1) * pw + 1..(j + 1) * pw + 1 + self.w]
    }

    /// Clears the label of sample `(i, j)` (used to drop small regions).
    #[inline]
    pub fn clear(&mut self, i: usize, j: usize) {
        let pw = self.w + 2;
        self.padded[(j + 1) * pw + i + 1] = 0;
    }

    /// Grid size `(w, h)` of the last solve.
    pub fn size(&self) -> (usize, usize) {
        (self.w, self.h)
    }
}

/// Moving labels among the 8 neighbours of padded index `c` (row pitch `pw`).
#[inline(always)]
fn moving_neighbours(lab: &[u8], c: usize, pw: usize) -> u8 {
    lab[c - pw - 1]
        + lab[c - pw]
        + lab[c - pw + 1]
        + lab[c - 1]
        + lab[c + 1]
        + lab[c + pw - 1]
        + lab[c + pw]
        + lab[c + pw + 1]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn isolated_outliers_vanish_and_blocks_fill() {
        let (w, h) = (20, 12);
        // Static evidence everywhere, one weak false alarm, and a moving
        // block with a hole of undecided samples.
        let mut du = vec![0.5f32; w * h];
        du[3 * w + 3] = -1.0;
        for j in 4..10 {
            for i in 8..16 {
                du[j * w + i] = -2.0;
            }
        }
        du[6 * w + 11] = 0.0;
        du[7 * w + 12] = 0.0;
        let mut icm = Icm::default();
        let sweeps = icm.solve(&du, w, h, 0.5, 5);
        assert!(sweeps >= 1);
        assert_eq!(icm.label(3, 3), 0, "isolated alarm removed");
        assert_eq!(icm.label(11, 6), 1, "hole filled");
        assert_eq!(icm.label(12, 7), 1, "hole filled");
        let moving: usize = (0..h)
            .flat_map(|j| (0..w).map(move |i| (i, j)))
            .map(|(i, j)| icm.label(i, j) as usize)
            .sum();
        assert_eq!(moving, 48);
        // β = 0 is the bare data term.
        icm.solve(&du, w, h, 0.0, 5);
        assert_eq!(icm.label(3, 3), 1);
    }
}
