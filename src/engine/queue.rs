//! The event queue: one pending event per particle in an indexed binary min-heap ordered by
//! (time, sequence number). Predicting a particle again replaces its event in place (sift up or
//! down), so the heap never holds stale entries and stays N long; ties are broken by insertion
//! order, so a run is deterministic (physics.md §4.4, the role of Bizon's and DynamO's
//! per-particle event lists with a tournament tree).
//!
//! A tournament tree was measured against this heap (issue 6): its fixed path up to the root
//! was 18 % slower at N = 130 and 60 % slower at N = 10^4 in the `queue` criterion bench.
//!
//! The pop order is a function of the (time, sequence) keys alone, which are unique, so a queue
//! rebuilt from its events (a checkpoint) pops exactly as the original would.

use serde::{Deserialize, Serialize};

use super::world::WallId;

/// What a queued event is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum EventKind {
    /// Collision with ball `j`, valid while `j` has collision count `count_j`.
    Pair {
        j: u32,
        count_j: u32,
    },
    Wall(WallId),
    /// No collision: re-predict the wall contacts (the ball has entered the plate's band).
    Recheck,
    /// Leaving the current cell along `axis` (0..3) in direction `dir` (+1 or -1).
    Cell {
        axis: u8,
        dir: i8,
    },
}

/// The predicted event of particle `i`, made at its prediction epoch `epoch`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Event {
    pub time: f64,
    pub seq: u64,
    pub i: u32,
    pub epoch: u32,
    pub kind: EventKind,
}

const NOWHERE: u32 = u32::MAX;

/// Start loading the cache line of `x` without waiting for it (a hint: no effect on results).
#[inline(always)]
pub fn prefetch<T>(x: &T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch never faults and writes nothing; the pointer comes from a reference.
    unsafe {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        _mm_prefetch::<_MM_HINT_T0>((x as *const T).cast::<i8>());
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = x;
}

impl Event {
    #[inline]
    fn before(&self, other: &Event) -> bool {
        // Times are never NaN (predictions are finite or absent), so plain comparisons order
        // them as `total_cmp` does, at a fraction of its cost.
        self.time < other.time || (self.time == other.time && self.seq < other.seq)
    }
}

#[derive(Debug, Clone, Default)]
pub struct EventQueue {
    /// Heap of the events, each particle's at most once. The events sit in the heap itself, so
    /// that the first one is read from the heap's first cache line (a separate slot per
    /// particle was a cache miss per event at large N).
    heap: Vec<Event>,
    /// Position of each particle's event in `heap`, or NOWHERE.
    pos: Vec<u32>,
    seq: u64,
}

impl EventQueue {
    pub fn with_particles(n: usize) -> EventQueue {
        EventQueue {
            heap: super::memory::with_capacity(n),
            pos: super::memory::filled(n, NOWHERE),
            seq: 0,
        }
    }

    fn ensure(&mut self, iu: usize) {
        if iu >= self.pos.len() {
            self.pos.resize(iu + 1, NOWHERE);
        }
    }

    /// Set particle `i`'s event (replacing the one it had).
    pub fn push(&mut self, time: f64, i: u32, epoch: u32, kind: EventKind) {
        self.seq += 1;
        let ev = Event {
            time,
            seq: self.seq,
            i,
            epoch,
            kind,
        };
        let iu = i as usize;
        self.ensure(iu);
        match self.pos[iu] {
            NOWHERE => {
                self.heap.push(ev);
                self.sift_up(self.heap.len() - 1);
            }
            k => {
                let k = k as usize;
                let earlier = ev.before(&self.heap[k]);
                self.heap[k] = ev;
                if earlier {
                    self.sift_up(k);
                } else {
                    self.sift_down(k);
                }
            }
        }
    }

    /// Drop particle `i`'s event, if it has one.
    pub fn remove(&mut self, i: u32) {
        let iu = i as usize;
        let Some(&k) = self.pos.get(iu) else { return };
        if k == NOWHERE {
            return;
        }
        self.take(k as usize);
    }

    /// The earliest event, left in the queue. The caller must then set (`push`) or `remove`
    /// that particle's event: replacing the first key in place costs one sift instead of the
    /// two of `pop` and `push`, and pops in exactly the same order (the order depends on the
    /// keys alone).
    pub fn first(&self) -> Option<Event> {
        self.heap.first().copied()
    }

    /// The two events that follow the first one in the heap (its children): one of them comes
    /// next, unless the first particle's own new prediction is earlier. For prefetching.
    #[inline]
    pub fn runners_up(&self) -> &[Event] {
        self.heap.get(1..self.heap.len().min(3)).unwrap_or(&[])
    }

    pub fn pop(&mut self) -> Option<Event> {
        if self.heap.is_empty() {
            None
        } else {
            self.take(0)
        }
    }

    fn take(&mut self, k: usize) -> Option<Event> {
        let key = self.heap[k];
        let last = self.heap.pop()?;
        self.pos[key.i as usize] = NOWHERE;
        if k < self.heap.len() {
            self.heap[k] = last;
            self.pos[last.i as usize] = k as u32;
            self.sift_down(k);
            self.sift_up(self.pos[last.i as usize] as usize);
        }
        Some(key)
    }

    /// Move the key at `k` up to its place (hole technique: one write per level).
    fn sift_up(&mut self, mut k: usize) {
        let key = self.heap[k];
        while k > 0 {
            let parent = (k - 1) / 2;
            if key.before(&self.heap[parent]) {
                self.heap[k] = self.heap[parent];
                self.pos[self.heap[k].i as usize] = k as u32;
                k = parent;
            } else {
                break;
            }
        }
        self.heap[k] = key;
        self.pos[key.i as usize] = k as u32;
    }

    fn sift_down(&mut self, mut k: usize) {
        let n = self.heap.len();
        let key = self.heap[k];
        loop {
            let l = 2 * k + 1;
            if l >= n {
                break;
            }
            let c = if l + 1 < n && self.heap[l + 1].before(&self.heap[l]) {
                l + 1
            } else {
                l
            };
            if self.heap[c].before(&key) {
                self.heap[k] = self.heap[c];
                self.pos[self.heap[k].i as usize] = k as u32;
                k = c;
            } else {
                break;
            }
        }
        self.heap[k] = key;
        self.pos[key.i as usize] = k as u32;
    }

    pub fn len(&self) -> usize {
        self.heap.len()
    }

    pub fn is_empty(&self) -> bool {
        self.heap.is_empty()
    }

    /// Subtract `dt` from every queued time (clock rebase). Rounding is monotone, so the order of
    /// events is kept (times that become equal keep their sequence order): no reordering needed.
    pub fn shift(&mut self, dt: f64) {
        for e in &mut self.heap {
            e.time -= dt;
        }
    }

    /// All queued events (for checkpoints).
    pub fn events(&self) -> Vec<Event> {
        self.heap.clone()
    }

    /// Rebuild from events and the last sequence number (for checkpoints).
    pub fn from_parts(n: usize, events: Vec<Event>, seq: u64) -> EventQueue {
        let mut q = EventQueue::with_particles(n);
        q.seq = seq;
        for ev in events {
            let iu = ev.i as usize;
            q.ensure(iu);
            q.heap.push(ev);
            let k = q.heap.len() - 1;
            q.sift_up(k);
        }
        q
    }

    pub fn seq(&self) -> u64 {
        self.seq
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pops_in_time_then_insertion_order_and_replaces() {
        let mut q = EventQueue::with_particles(4);
        q.push(2.0, 0, 0, EventKind::Wall(WallId::Bottom));
        q.push(1.0, 1, 0, EventKind::Wall(WallId::Bottom));
        q.push(1.0, 2, 0, EventKind::Wall(WallId::Bottom));
        q.push(5.0, 3, 0, EventKind::Wall(WallId::Bottom));
        // Particle 3 predicted again, earlier; particle 1 later.
        q.push(0.5, 3, 1, EventKind::Wall(WallId::Lid));
        q.push(3.0, 1, 1, EventKind::Wall(WallId::Lid));
        assert_eq!(q.len(), 4);
        q.shift(0.25);
        let order: Vec<(u32, f64)> = std::iter::from_fn(|| q.pop())
            .map(|e| (e.i, e.time))
            .collect();
        assert_eq!(order, vec![(3, 0.25), (2, 0.75), (0, 1.75), (1, 2.75)]);
    }

    /// The reference's next event: earliest time, then lowest sequence number.
    fn earliest(reference: &[Option<(f64, u64)>]) -> Option<(f64, u64, usize)> {
        reference
            .iter()
            .enumerate()
            .filter_map(|(k, e)| e.map(|(t, s)| (t, s, k)))
            .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)))
    }

    /// The indexed heap pops exactly what a reference (sort by time, then sequence) gives, on
    /// random pushes, replacements and removals.
    #[test]
    fn matches_a_sorted_reference() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
        let n = 50;
        let mut q = EventQueue::with_particles(n);
        let mut reference: Vec<Option<(f64, u64)>> = vec![None; n];
        let mut seq = 0;
        for step in 0..20_000 {
            let i = rng.random_range(0..n);
            match rng.random_range(0..4) {
                0 | 1 => {
                    // Coarse times so that ties occur.
                    let t = (rng.random_range(0..100) as f64) * 0.5;
                    q.push(t, i as u32, 0, EventKind::Recheck);
                    seq += 1;
                    reference[i] = Some((t, seq));
                }
                2 => {
                    q.remove(i as u32);
                    reference[i] = None;
                }
                3 if step % 2 == 0 => {
                    // The engine's way: take the first event and set that particle's next one.
                    let want = earliest(&reference);
                    let got = q.first();
                    assert_eq!(
                        want,
                        got.map(|e| (e.time, e.seq, e.i as usize)),
                        "step {step}"
                    );
                    if let Some((t0, _, k)) = want {
                        let t = t0 + (rng.random_range(0..40) as f64) * 0.5;
                        q.push(t, k as u32, 0, EventKind::Recheck);
                        seq += 1;
                        reference[k] = Some((t, seq));
                    }
                }
                _ => {
                    let want = earliest(&reference);
                    let got = q.pop();
                    match (want, got) {
                        (None, None) => {}
                        (Some((t, s, k)), Some(e)) => {
                            assert_eq!((e.time, e.seq, e.i as usize), (t, s, k), "step {step}");
                            reference[k] = None;
                        }
                        (w, g) => panic!("step {step}: {w:?} vs {g:?}"),
                    }
                }
            }
        }
    }
}
