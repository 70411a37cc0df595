//! Where particles are stored (docs/physics.md §4.10): in the order of their cells along a
//! Morton (Z-order) curve, renewed at every clock rebase, so that the neighbours a pair search
//! reads lie close together in memory. Outside the engine a particle keeps its index (the
//! initial state's); `Evolving::ids` maps slots to indices and `Simulation::slots` back.
//!
//! A renumbering changes no result: the grid's lists keep their order and the queue pops by
//! (time, sequence) keys alone, so every search visits the same partners in the same order and
//! every event comes at its turn (`tests/fast_paths.rs` checks it bit for bit).

use super::memory;
use super::Simulation;

/// The inverse of a permutation, or `None` if `p` is not one.
pub(super) fn inverse(p: &[u32]) -> Option<Vec<u32>> {
    let mut inv = vec![u32::MAX; p.len()];
    for (k, &x) in p.iter().enumerate() {
        let slot = inv.get_mut(x as usize)?;
        if *slot != u32::MAX {
            return None;
        }
        *slot = k as u32;
    }
    Some(inv)
}

/// Interleave the low 21 bits of the cell coordinates (x lowest): the Morton key of a cell.
fn morton(c: [i32; 3]) -> u64 {
    let spread = |v: i32| {
        let mut x = (v.max(0) as u64) & 0x1f_ffff;
        x = (x | (x << 32)) & 0x1f_0000_0000_ffff;
        x = (x | (x << 16)) & 0x1f_0000_ff00_00ff;
        x = (x | (x << 8)) & 0x100f_00f0_0f00_f00f;
        x = (x | (x << 4)) & 0x10c3_0c30_c30c_30c3;
        x = (x | (x << 2)) & 0x1249_2492_4924_9249;
        x
    };
    spread(c[0]) | (spread(c[1]) << 1) | (spread(c[2]) << 2)
}

impl Simulation {
    /// Whether particles are renumbered at rebases.
    pub(super) fn reorders(&self) -> bool {
        self.evolving.grid.is_some() && self.world.particle_order.reorders(self.len())
    }

    /// Store the particles in Morton order of their cells (ties: the order they had).
    pub(super) fn renumber(&mut self) {
        let n = self.len();
        let mut keys: Vec<(u64, u32)> = self
            .evolving
            .cold
            .iter()
            .enumerate()
            .map(|(k, c)| (morton(c.cell), k as u32))
            .collect();
        keys.sort_unstable();
        if keys
            .iter()
            .enumerate()
            .all(|(k, &(_, old))| old as usize == k)
        {
            return;
        }
        let mut new_of_old = vec![0u32; n];
        for (new, &(_, old)) in keys.iter().enumerate() {
            new_of_old[old as usize] = new as u32;
        }
        let mut hot = memory::with_capacity(n);
        hot.extend(keys.iter().map(|&(_, old)| self.evolving.hot[old as usize]));
        self.evolving.hot = hot;
        let mut cold = memory::with_capacity(n);
        cold.extend(keys.iter().map(|&(_, old)| {
            let mut c = self.evolving.cold[old as usize];
            c.pair = c.pair.relabelled(&new_of_old);
            c
        }));
        self.evolving.cold = cold;
        let ids: Vec<u32> = keys
            .iter()
            .map(|&(_, old)| self.evolving.ids[old as usize])
            .collect();
        for (slot, &id) in ids.iter().enumerate() {
            self.slots[id as usize] = slot as u32;
        }
        self.evolving.ids = ids;
        if let Some(grid) = &mut self.evolving.grid {
            grid.relabel(&new_of_old);
        }
        self.queue.relabel(&new_of_old);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn morton_keys_interleave_x_y_z() {
        assert_eq!(morton([1, 0, 0]), 0b001);
        assert_eq!(morton([0, 1, 0]), 0b010);
        assert_eq!(morton([0, 0, 1]), 0b100);
        assert_eq!(morton([3, 3, 3]), 0b111_111);
        assert_eq!(morton([4, 0, 0]), 0b001_000_000);
        // The order of cells in a 2 x 2 x 2 block: x, then y, then z.
        let mut cells: Vec<[i32; 3]> = (0..8).map(|k| [k & 1, (k >> 1) & 1, k >> 2]).collect();
        cells.reverse();
        cells.sort_by_key(|&c| morton(c));
        assert_eq!(cells[1], [1, 0, 0]);
        assert_eq!(cells[2], [0, 1, 0]);
        assert_eq!(cells[4], [0, 0, 1]);
        assert_eq!(morton([(1 << 21) - 1; 3]), (1u64 << 63) - 1);
    }

    #[test]
    fn inverses_of_permutations_only() {
        assert_eq!(inverse(&[2, 0, 1]), Some(vec![1, 2, 0]));
        assert_eq!(inverse(&[0, 0, 1]), None);
        assert_eq!(inverse(&[0, 3, 1]), None);
    }
}
