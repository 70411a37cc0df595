//! The cell grid for neighbour search (physics.md §3.6): a regular grid of cells at least one
//! diameter wide over the region particle centres can reach. Axes with a single cell (y in the
//! monolayer) need no crossing events. Membership is logical: a particle changes cell only at its
//! crossing events, never because of where round-off puts it.

use glam::DVec3;
use serde::{Deserialize, Serialize};

use super::memory;

/// The grid; serialisable so that a checkpoint keeps the order of particles within cells (it
/// decides the order of equal-time predictions, and a resumed run must be bitwise identical).
///
/// Cells are doubly linked lists: 4 bytes of head per cell, so that the neighbourhood of a
/// particle, mostly empty cells in a dilute gas, is read from a few cache lines (a `Vec` per
/// cell cost a 24-byte header load per cell visited).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Grid {
    pub n: [usize; 3],
    pub origin: DVec3,
    pub size: DVec3,
    /// First particle of each cell, or NONE.
    head: Vec<u32>,
    /// Next and previous particle in the same cell, or NONE.
    next: Vec<u32>,
    prev: Vec<u32>,
}

const NONE: u32 = u32::MAX;

impl Grid {
    /// A grid over `[lo, hi]` with cells at least `min_size` wide on every axis, for `n_particles`.
    pub fn new(lo: DVec3, hi: DVec3, min_size: f64, n_particles: usize) -> Grid {
        let ext = hi - lo;
        let count = |e: f64| ((e / (min_size * (1.0 + 1e-6))).floor() as usize).max(1);
        let n = [count(ext.x), count(ext.y), count(ext.z)];
        let size = DVec3::new(
            ext.x / n[0] as f64,
            ext.y / n[1] as f64,
            ext.z / n[2] as f64,
        );
        Grid {
            n,
            origin: lo,
            size,
            head: memory::filled(n[0] * n[1] * n[2], NONE),
            next: memory::filled(n_particles, NONE),
            prev: memory::filled(n_particles, NONE),
        }
    }

    /// Move the arrays to buffers advised for huge pages (after deserialising a checkpoint).
    pub fn advise_huge_pages(&mut self) {
        for v in [&mut self.head, &mut self.next, &mut self.prev] {
            *v = memory::copied(v);
        }
    }

    /// The cell containing `r`, or `None` if `r` is outside the grid.
    pub fn cell_of(&self, r: DVec3) -> Option<[i32; 3]> {
        let f = (r - self.origin) / self.size;
        let mut c = [0i32; 3];
        for a in 0..3 {
            // Points on the outer boundary (up to round-off) belong to the outermost cells.
            let top = self.n[a] as f64;
            let k = if (-1e-9..0.0).contains(&f[a]) {
                0.0
            } else if (top..top + 1e-9).contains(&f[a]) {
                top - 1.0
            } else {
                f[a].floor()
            };
            if !(k >= 0.0 && k < self.n[a] as f64) {
                return None;
            }
            c[a] = k as i32;
        }
        Some(c)
    }

    pub fn contains(&self, c: [i32; 3]) -> bool {
        (0..3).all(|a| c[a] >= 0 && (c[a] as usize) < self.n[a])
    }

    fn flat(&self, c: [i32; 3]) -> usize {
        (c[2] as usize * self.n[1] + c[1] as usize) * self.n[0] + c[0] as usize
    }

    /// Put particle `i` first in cell `c`.
    pub fn insert(&mut self, i: u32, c: [i32; 3]) {
        let k = self.flat(c);
        let iu = i as usize;
        let old = self.head[k];
        self.next[iu] = old;
        self.prev[iu] = NONE;
        if old != NONE {
            self.prev[old as usize] = i;
        }
        self.head[k] = i;
    }

    pub fn remove(&mut self, i: u32, c: [i32; 3]) {
        let k = self.flat(c);
        let iu = i as usize;
        let (p, n) = (self.prev[iu], self.next[iu]);
        if p == NONE {
            debug_assert_eq!(self.head[k], i, "grid membership out of sync");
            self.head[k] = n;
        } else {
            self.next[p as usize] = n;
        }
        if n != NONE {
            self.prev[n as usize] = p;
        }
        self.next[iu] = NONE;
        self.prev[iu] = NONE;
    }

    /// Lower and upper boundary of cell `c` along `axis`.
    pub fn bounds(&self, c: [i32; 3], axis: usize) -> (f64, f64) {
        let lo = self.origin[axis] + c[axis] as f64 * self.size[axis];
        (lo, lo + self.size[axis])
    }

    /// Calls `f` for every particle in the 3x3x3 block around `c` (fewer on single-cell axes).
    #[inline]
    pub fn for_neighbours(&self, c: [i32; 3], mut f: impl FnMut(u32)) {
        let range = |a: usize| {
            let lo = (c[a] - 1).max(0);
            let hi = (c[a] + 1).min(self.n[a] as i32 - 1);
            lo..=hi
        };
        for z in range(2) {
            for y in range(1) {
                let row = (z as usize * self.n[1] + y as usize) * self.n[0];
                for x in range(0) {
                    let mut j = self.head[row + x as usize];
                    while j != NONE {
                        f(j);
                        j = self.next[j as usize];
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
    fn cells_are_wider_than_min_and_membership_moves() {
        let mut g = Grid::new(DVec3::ZERO, DVec3::new(48.0, 1.1, 10.0), 1.0, 3);
        assert_eq!(g.n, [47, 1, 9]);
        assert!(g.size.x > 1.0 && g.size.z > 1.0);
        let c = g.cell_of(DVec3::new(3.0, 0.5, 2.0)).unwrap();
        g.insert(0, c);
        g.insert(1, c);
        g.insert(2, [c[0] + 1, c[1], c[2]]);
        let mut seen = Vec::new();
        g.for_neighbours(c, |j| seen.push(j));
        seen.sort();
        assert_eq!(seen, vec![0, 1, 2]);
        g.remove(0, c);
        let mut seen = Vec::new();
        g.for_neighbours([c[0] + 3, c[1], c[2]], |j| seen.push(j));
        assert!(seen.is_empty());
        assert!(g.cell_of(DVec3::new(-0.1, 0.5, 2.0)).is_none());
        assert_eq!(g.cell_of(DVec3::new(48.0, 1.1, 10.0)), Some([46, 0, 8]));
    }
}
