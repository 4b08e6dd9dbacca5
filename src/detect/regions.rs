//! Connected moving regions: 8-connected components of the ICM labelling on
//! the derivative grid, found by a depth-first flood fill with a reused
//! stack; components smaller than the minimum size are dropped (their
//! samples become static).

use crate::detect::mrf::Icm;

/// Extent of one component on the derivative grid.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Component {
    /// Number of samples.
    pub samples: usize,
    /// Sum of sample column indices (for the centroid).
    pub sum_i: f64,
    /// Sum of sample row indices.
    pub sum_j: f64,
    /// Inclusive bounding box `[i_min, j_min, i_max, j_max]` in samples.
    pub bbox: [usize; 4],
}

/// Reused buffers of the component labelling.
#[derive(Debug, Clone, Default)]
pub struct Components {
    /// Per sample: 0 = not in a kept region, `r + 1` = in kept region `r`.
    pub index: Vec<u32>,
    /// The kept components, in raster order of their first sample.
    pub list: Vec<Component>,
    stack: Vec<u32>,
}

impl Components {
    /// Labels the moving samples of `icm` into components of at least
    /// `min_samples` samples; smaller ones are cleared in `icm` too.
    pub fn label(&mut self, icm: &mut Icm, min_samples: usize) {
        let (w, h) = icm.size();
        self.index.clear();
        self.index.resize(w * h, 0);
        self.list.clear();
        // Capacity for the worst case once (every sample pushed once; at
        // most one kept component per `min_samples` samples), so that a
        // larger region or more regions than before never allocate.
        self.stack.reserve(w * h);
        self.list.reserve(w * h / min_samples.max(1) + 1);
        const UNSEEN: u32 = u32::MAX;
        // Mark moving samples as unseen.
        for j in 0..h {
            for (o, &l) in self.index[j * w..(j + 1) * w].iter_mut().zip(icm.row(j)) {
                *o = if l == 1 { UNSEEN } else { 0 };
            }
        }
        for start in 0..w * h {
            if self.index[start] != UNSEEN {
                continue;
            }
            let id = self.list.len() as u32 + 1;
            let mut c = Component {
                bbox: [usize::MAX, usize::MAX, 0, 0],
                ..Default::default()
            };
            self.stack.clear();
            self.stack.push(start as u32);
            self.index[start] = id;
            while let Some(k) = self.stack.pop() {
                let k = k as usize;
                let (i, j) = (k % w, k / w);
                c.samples += 1;
                c.sum_i += i as f64;
                c.sum_j += j as f64;
                c.bbox = [
                    c.bbox[0].min(i),
                    c.bbox[1].min(j),
                    c.bbox[2].max(i),
                    c.bbox[3].max(j),
                ];
                for (di, dj) in [
                    (-1, -1),
                    (0, -1),
                    (1, -1),
                    (-1, 0),
                    (1, 0),
                    (-1, 1),
                    (0, 1),
                    (1, 1),
                ] {
                    let (ni, nj) = (i as isize + di, j as isize + dj);
                    if ni < 0 || nj < 0 || ni >= w as isize || nj >= h as isize {
                        continue;
                    }
                    let nk = nj as usize * w + ni as usize;
                    if self.index[nk] == UNSEEN {
                        self.index[nk] = id;
                        self.stack.push(nk as u32);
                    }
                }
            }
            if c.samples >= min_samples {
                self.list.push(c);
            } else {
                // Too small: drop it (its id is reused by the next component).
                for j in c.bbox[1]..=c.bbox[3] {
                    for i in c.bbox[0]..=c.bbox[2] {
                        if self.index[j * w + i] == id {
                            self.index[j * w + i] = 0;
                            icm.clear(i, j);
                        }
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn components_and_minimum_size() {
        let (w, h) = (12, 8);
        let mut du = vec![1.0f32; w * h];
        // A 3×3 block (9 samples) and a diagonal pair joined by 8-connectivity (2 samples).
        for j in 1..4 {
            for i in 1..4 {
                du[j * w + i] = -1.0;
            }
        }
        du[6 * w + 8] = -1.0;
        du[5 * w + 9] = -1.0;
        let mut icm = Icm::default();
        icm.solve(&du, w, h, 0.0, 0);
        let mut c = Components::default();
        c.label(&mut icm, 2);
        assert_eq!(c.list.len(), 2);
        assert_eq!(c.list[0].samples, 9);
        assert_eq!(c.list[0].bbox, [1, 1, 3, 3]);
        assert_eq!((c.list[0].sum_i / 9.0, c.list[0].sum_j / 9.0), (2.0, 2.0));
        assert_eq!(c.index[6 * w + 8], 2);
        c.label(&mut icm, 3);
        assert_eq!(c.list.len(), 1);
        assert_eq!(icm.label(8, 6), 0, "small component cleared");
        assert_eq!(c.index[6 * w + 8], 0);
    }
}
