//! The cell grid for neighbour search (docs/physics.md §3.6): a regular grid of cells at least one
//! diameter wide over the region particle centres can reach. Axes with a single cell (y in the
//! monolayer) need no crossing events. Membership is logical: a particle changes cell only at its
//! crossing events, never because of where round-off puts it.

use glam::DVec3;
use serde::{Deserialize, Serialize};

use super::memory;

/// The grid. Serialisable so that a checkpoint keeps the order of particles within cells (it
/// decides the order of equal-time predictions, and a resumed run must be bitwise identical).
///
/// Cells are doubly linked lists: 4 bytes of head per cell, so that the neighbourhood of a
/// particle, mostly empty cells in a dilute gas, is read from a few cache lines (a `Vec` per
/// cell cost a 24-byte header load per cell visited).
///
/// The heads are stored with a layer of cells that stay empty around the grid on every axis
/// with more than one cell. The neighbourhood of every cell is then the same list of offsets,
/// walked with a fixed trip count: clamping the ranges at the edges cost four mispredicted
/// branches per neighbour search at N = 130 (callgrind). Checkpoints keep the unpadded layout.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(try_from = "GridRepr", into = "GridRepr")]
pub struct Grid {
    pub n: [usize; 3],
    pub origin: DVec3,
    pub size: DVec3,
    /// First particle of each padded cell, or NONE.
    head: Vec<u32>,
    /// Next and previous particle in the same cell, or NONE.
    next: Vec<u32>,
    prev: Vec<u32>,
    /// Padding per axis (1 on axes with more than one cell, else 0).
    pad: [usize; 3],
    /// Padded extent per axis.
    m: [usize; 3],
    /// Offsets in `head` of the 3x3x3 block around a cell (fewer on single-cell axes), in
    /// z, y, x order.
    offsets: [isize; 27],
    n_offsets: usize,
    /// For a crossing along axis `a` in direction `d`, `entered[2 * a + (d > 0)]`: the offsets
    /// of the cells that the crossing made adjacent (the face of the new neighbourhood on the
    /// side it moved to), in the same z, y, x order; `n_entered` of them.
    entered: [[isize; 9]; 6],
    n_entered: usize,
}

/// A grid as checkpoints store it: heads without the padding.
#[derive(Serialize, Deserialize)]
struct GridRepr {
    n: [usize; 3],
    origin: DVec3,
    size: DVec3,
    head: Vec<u32>,
    next: Vec<u32>,
    prev: Vec<u32>,
}

const NONE: u32 = u32::MAX;

/// Where a grid's cells are: how many on each axis, the corner of the first and their size.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Geometry {
    pub n: [usize; 3],
    pub origin: DVec3,
    pub size: DVec3,
}

impl Geometry {
    /// The cells of a grid over `[lo, hi]`, at least `min_size` wide on every axis.
    pub fn new(lo: DVec3, hi: DVec3, min_size: f64) -> Geometry {
        let ext = hi - lo;
        let count = |e: f64| ((e / (min_size * (1.0 + 1e-6))).floor() as usize).max(1);
        let n = [count(ext.x), count(ext.y), count(ext.z)];
        let size = DVec3::new(
            ext.x / n[0] as f64,
            ext.y / n[1] as f64,
            ext.z / n[2] as f64,
        );
        Geometry {
            n,
            origin: lo,
            size,
        }
    }
}

impl Grid {
    /// A grid over `[lo, hi]` with cells at least `min_size` wide on every axis, for `n_particles`.
    pub fn new(lo: DVec3, hi: DVec3, min_size: f64, n_particles: usize) -> Grid {
        let Geometry {
            n,
            origin: lo,
            size,
        } = Geometry::new(lo, hi, min_size);
        Grid::empty(
            n,
            lo,
            size,
            memory::filled(n_particles, NONE),
            memory::filled(n_particles, NONE),
        )
    }

    /// A grid of `n` cells with no particle in any cell, and the given lists.
    fn empty(n: [usize; 3], origin: DVec3, size: DVec3, next: Vec<u32>, prev: Vec<u32>) -> Grid {
        let pad = n.map(|k| usize::from(k > 1));
        let m = [0, 1, 2].map(|a| n[a] + 2 * pad[a]);
        let mut offsets = [0isize; 27];
        let mut n_offsets = 0;
        let mut entered = [[0isize; 9]; 6];
        let mut filled = [0usize; 6];
        let span = |a: usize| -(pad[a] as isize)..=pad[a] as isize;
        for dz in span(2) {
            for dy in span(1) {
                for dx in span(0) {
                    let o = (dz * m[1] as isize + dy) * m[0] as isize + dx;
                    offsets[n_offsets] = o;
                    n_offsets += 1;
                    for (a, d) in [dx, dy, dz].into_iter().enumerate() {
                        if d != 0 {
                            let face = 2 * a + usize::from(d > 0);
                            entered[face][filled[face]] = o;
                            filled[face] += 1;
                        }
                    }
                }
            }
        }
        // Every face of the 3x3x3 block has the same number of cells (9, or 3 with one
        // single-cell axis, 1 with two); faces on single-cell axes stay empty and are never used.
        let n_entered = filled.into_iter().max().unwrap_or(0);
        Grid {
            n,
            origin,
            size,
            head: memory::filled(m[0] * m[1] * m[2], NONE),
            next,
            prev,
            pad,
            m,
            offsets,
            n_offsets,
            entered,
            n_entered,
        }
    }

    /// Where its cells are.
    pub fn geometry(&self) -> Geometry {
        Geometry {
            n: self.n,
            origin: self.origin,
            size: self.size,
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

    /// Index in `head` of cell `c` (which must be in the grid).
    #[inline]
    fn flat(&self, c: [i32; 3]) -> usize {
        let p = |a: usize| c[a] as usize + self.pad[a];
        (p(2) * self.m[1] + p(1)) * self.m[0] + p(0)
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

    /// Give every particle a new index (`i` becomes `new_of_old[i]`), keeping every cell's list
    /// in its order.
    pub fn relabel(&mut self, new_of_old: &[u32]) {
        let map = |j: u32| {
            if j == NONE {
                NONE
            } else {
                new_of_old[j as usize]
            }
        };
        for h in &mut self.head {
            *h = map(*h);
        }
        let mut next = memory::filled(self.next.len(), NONE);
        let mut prev = memory::filled(self.prev.len(), NONE);
        for (old, &new) in new_of_old.iter().enumerate() {
            next[new as usize] = map(self.next[old]);
            prev[new as usize] = map(self.prev[old]);
        }
        self.next = next;
        self.prev = prev;
    }

    /// Whether the lists hold every particle exactly once, in the cell `cells[i]` records for
    /// it, with `prev` the inverse of `next`: the invariant the engine keeps, checked on a
    /// loaded checkpoint. The walk is bounded, so a damaged file with a cycle ends it.
    pub fn check_lists(&self, cells: &[[i32; 3]]) -> Result<(), String> {
        let n = self.next.len();
        if cells.len() != n {
            return Err(format!(
                "the grid has lists for {n} particles, not {}",
                cells.len()
            ));
        }
        if let Some(i) = cells.iter().position(|&c| !self.contains(c)) {
            return Err(format!(
                "particle {i} is in cell {:?}, outside the grid",
                cells[i]
            ));
        }
        let mut seen = vec![false; n];
        for z in 0..self.n[2] {
            for y in 0..self.n[1] {
                for x in 0..self.n[0] {
                    let c = [x as i32, y as i32, z as i32];
                    let mut before = NONE;
                    let mut j = self.head[self.flat(c)];
                    while j != NONE {
                        let ju = j as usize;
                        if seen[ju] {
                            return Err(format!("particle {j} is listed twice"));
                        }
                        seen[ju] = true;
                        if cells[ju] != c {
                            return Err(format!(
                                "particle {j} is listed in cell {c:?} but records cell {:?}",
                                cells[ju]
                            ));
                        }
                        if self.prev[ju] != before {
                            return Err(format!("the cell list of particle {j} is broken"));
                        }
                        before = j;
                        j = self.next[ju];
                    }
                }
            }
        }
        match seen.iter().position(|&s| !s) {
            Some(i) => Err(format!("particle {i} is in no cell's list")),
            None => Ok(()),
        }
    }

    /// Particles the grid has lists for.
    pub fn particles(&self) -> usize {
        self.next.len()
    }

    /// Lower and upper boundary of cell `c` along `axis`.
    pub fn bounds(&self, c: [i32; 3], axis: usize) -> (f64, f64) {
        let lo = self.origin[axis] + c[axis] as f64 * self.size[axis];
        (lo, lo + self.size[axis])
    }

    /// Calls `f` for every particle in the 3x3x3 block around cell `c` (fewer on single-cell
    /// axes), in z, y, x order of the cells and list order within a cell.
    #[inline]
    pub fn for_neighbours(&self, c: [i32; 3], f: impl FnMut(u32)) {
        self.walk(c, &self.offsets[..self.n_offsets], f);
    }

    /// Calls `f` for every particle in the cells that a crossing along `axis` in direction
    /// `dir` (+1 or -1) into cell `c` made adjacent: those of the 3x3x3 block around `c` (fewer
    /// on single-cell axes) one step further along `dir`, in the order of [`Self::for_neighbours`].
    /// `axis` must have more than one cell (no crossings happen along the others).
    #[inline]
    pub fn for_entered(&self, c: [i32; 3], axis: usize, dir: i8, f: impl FnMut(u32)) {
        debug_assert!(self.n[axis] > 1, "no crossings along a single-cell axis");
        let face = &self.entered[2 * axis + usize::from(dir > 0)][..self.n_entered];
        self.walk(c, face, f);
    }

    /// Calls `f` for every particle of the cells at `offsets` (in `head`) from cell `c`, cell
    /// by cell in list order.
    #[inline(always)]
    fn walk(&self, c: [i32; 3], offsets: &[isize], mut f: impl FnMut(u32)) {
        let k = self.flat(c) as isize;
        for &o in offsets {
            let mut j = self.head[(k + o) as usize];
            while j != NONE {
                f(j);
                j = self.next[j as usize];
            }
        }
    }

    /// Where each cell of the grid sits in `head`, in the unpadded order checkpoints use.
    fn inner_cells(&self) -> impl Iterator<Item = usize> + '_ {
        (0..self.n[2]).flat_map(move |z| {
            (0..self.n[1]).flat_map(move |y| {
                (0..self.n[0]).map(move |x| self.flat([x as i32, y as i32, z as i32]))
            })
        })
    }
}

impl From<Grid> for GridRepr {
    fn from(g: Grid) -> GridRepr {
        let head = g.inner_cells().map(|k| g.head[k]).collect();
        GridRepr {
            n: g.n,
            origin: g.origin,
            size: g.size,
            head,
            next: g.next,
            prev: g.prev,
        }
    }
}

impl TryFrom<GridRepr> for Grid {
    type Error = String;

    /// Checks the sizes, so that a damaged checkpoint is an error, never an index panic; the
    /// arrays go to buffers advised for huge pages.
    fn try_from(r: GridRepr) -> Result<Grid, String> {
        let cells = r.n.iter().try_fold(1usize, |acc, &k| acc.checked_mul(k));
        let particles = r.next.len();
        let in_range = |v: &[u32]| v.iter().all(|&j| j == NONE || (j as usize) < particles);
        if cells != Some(r.head.len())
            || r.n.contains(&0)
            || r.prev.len() != particles
            || !(in_range(&r.head) && in_range(&r.next) && in_range(&r.prev))
        {
            return Err("inconsistent cell grid".into());
        }
        let mut g = Grid::empty(
            r.n,
            r.origin,
            r.size,
            memory::copied(&r.next),
            memory::copied(&r.prev),
        );
        let cells: Vec<usize> = g.inner_cells().collect();
        for (k, h) in cells.into_iter().zip(r.head) {
            g.head[k] = h;
        }
        Ok(g)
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

    /// The neighbourhood through the padded offsets against the clamped 3x3x3 loops it
    /// replaced, for every cell of 3D, 2D and 1D grids with particles in random cells, and the
    /// checkpoint layout round trip.
    #[test]
    fn neighbours_match_clamped_loops_and_survive_a_round_trip() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_pcg::Pcg64::seed_from_u64(5);
        for ext in [
            DVec3::new(5.0, 4.0, 3.0),
            DVec3::new(6.0, 1.1, 4.0),
            DVec3::new(1.5, 1.1, 7.0),
        ] {
            let mut g = Grid::new(DVec3::ZERO, ext, 1.0, 40);
            let mut cell = Vec::new();
            for i in 0..40u32 {
                let r = DVec3::new(
                    rng.random_range(0.0..ext.x),
                    rng.random_range(0.0..ext.y),
                    rng.random_range(0.0..ext.z),
                );
                let c = g.cell_of(r).unwrap();
                g.insert(i, c);
                cell.push(c);
            }
            let g: Grid = serde_json::from_str(&serde_json::to_string(&g).unwrap()).unwrap();
            for z in 0..g.n[2] as i32 {
                for y in 0..g.n[1] as i32 {
                    for x in 0..g.n[0] as i32 {
                        let mut fast = Vec::new();
                        g.for_neighbours([x, y, z], |j| fast.push(j));
                        let mut slow = Vec::new();
                        let range =
                            |c: i32, a: usize| (c - 1).max(0)..=(c + 1).min(g.n[a] as i32 - 1);
                        for cz in range(z, 2) {
                            for cy in range(y, 1) {
                                for cx in range(x, 0) {
                                    let mut members: Vec<u32> = (0..40u32)
                                        .rev()
                                        .filter(|&i| cell[i as usize] == [cx, cy, cz])
                                        .collect();
                                    slow.append(&mut members);
                                }
                            }
                        }
                        assert_eq!(fast, slow, "cell {x} {y} {z} of {ext}");
                        // A crossing into this cell from each side: the cells it made adjacent
                        // hold exactly the new neighbours, in neighbourhood order.
                        for axis in (0..3).filter(|&a| g.n[a] > 1) {
                            for dir in [-1i8, 1] {
                                let mut from = [x, y, z];
                                from[axis] -= i32::from(dir);
                                if !g.contains(from) {
                                    continue;
                                }
                                let mut old = Vec::new();
                                g.for_neighbours(from, |j| old.push(j));
                                let new: Vec<u32> =
                                    fast.iter().copied().filter(|j| !old.contains(j)).collect();
                                let mut entered = Vec::new();
                                g.for_entered([x, y, z], axis, dir, |j| entered.push(j));
                                assert_eq!(entered, new, "into {x} {y} {z} along {axis} {dir}");
                            }
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn damaged_checkpoint_grids_are_errors() {
        let g = Grid::new(DVec3::ZERO, DVec3::new(4.0, 1.1, 3.0), 1.0, 2);
        let mut v = serde_json::to_value(&g).unwrap();
        v["head"][0] = serde_json::json!(7);
        assert!(serde_json::from_value::<Grid>(v.clone()).is_err());
        v["head"] = serde_json::json!([]);
        assert!(serde_json::from_value::<Grid>(v).is_err());
    }
}
