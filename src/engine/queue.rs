//! The event queue: one pending event per particle in an indexed binary min-heap ordered by
//! (time, sequence number). Predicting a particle again replaces its event in place (sift up or
//! down), so the heap never holds stale entries and stays N long; ties are broken by insertion
//! order, so a run is deterministic (docs/physics.md §4.4, the role of Bizon's and DynamO's
//! per-particle event lists with a tournament tree).
//!
//! A tournament tree was measured against this heap: its fixed path up to the root
//! was 18 % slower at N = 130 and 60 % slower at N = 10^4 in the `queue` criterion bench.
//!
//! The pop order is a function of the (time, sequence) keys alone, which are unique, so a queue
//! rebuilt from its events (a checkpoint) pops exactly as the original would.

use serde::{Deserialize, Serialize};

use super::world::{QueueKind, WallId};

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

/// The predicted event of particle `i`: 32 bytes, two to a cache line. (There is no
/// prediction epoch: a particle's one queued event is always its latest prediction.)
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Event {
    pub time: f64,
    pub seq: u64,
    pub i: u32,
    pub kind: EventKind,
}

// The heap moves whole events; keep them at 32 bytes (40 with the old epoch field cost 3 %).
const _: () = assert!(std::mem::size_of::<Event>() == 32);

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
        // Non-short-circuit operators: no branch to mispredict (the heap's comparisons are
        // coin flips).
        (self.time < other.time) | ((self.time == other.time) & (self.seq < other.seq))
    }
}

/// `pos` of a particle whose event is in the calendar's lists, not in the heap.
const IN_LIST: u32 = u32::MAX - 1;

/// Events per bucket the calendar aims at (N = 6e4: 6 and 16 were about 15 % faster than the
/// heap, 1 and 2 about 5 %).
const EVENTS_PER_BUCKET: f64 = 6.0;

/// The events not yet due, in time buckets (a calendar queue, R. Brown, Comm. ACM 31, 1220
/// (1988); G. Paul, J. Comput. Phys. 221, 615 (2007) for event-driven MD): a ring of buckets
/// of width `w` (one doubly linked list each, through `next`/`prev`), and one overflow list
/// for events a whole ring or more ahead. Every event of bucket `cur` or earlier is in the
/// heap and every other is here, so the heap's first event is the earliest of all.
#[derive(Debug, Clone, Default)]
struct Calendar {
    /// 1 / bucket width; 0 when the calendar is off (every event is then in the heap).
    inv_w: f64,
    /// The heap holds every event whose bucket is at most `cur`.
    cur: i64,
    /// Ring size minus one (the ring size is a power of two).
    mask: usize,
    /// First particle of each ring list, then of the overflow list (index `mask + 1`).
    heads: Vec<u32>,
    /// Each particle's place in its list and its event, in one cache line.
    nodes: Vec<Node>,
    listed: usize,
    overflow: usize,
    /// Events set since the calendar was last built (they set the bucket width).
    pushes: u64,
    /// The node of the next bucket's list that [`EventQueue::lookahead`] reaches next, or
    /// NOWHERE (a hint only: it may have left that list since).
    ahead: u32,
}

/// A listed particle's links, list and event (64 bytes: one cache line per particle).
#[derive(Debug, Clone, Copy)]
#[repr(C, align(64))]
struct Node {
    event: Event,
    next: u32,
    prev: u32,
    list: u32,
}

impl Node {
    /// The node of a particle that is in no list.
    const UNUSED: Node = Node {
        event: Event {
            time: 0.0,
            seq: 0,
            i: 0,
            kind: EventKind::Recheck,
        },
        next: NOWHERE,
        prev: NOWHERE,
        list: NOWHERE,
    };
}

impl Calendar {
    #[inline]
    fn bucket(&self, t: f64) -> i64 {
        (t * self.inv_w).floor() as i64
    }

    /// Buckets in the ring.
    #[inline]
    fn ring(&self) -> i64 {
        self.mask as i64 + 1
    }

    #[inline]
    fn overflow_list(&self) -> u32 {
        (self.mask + 1) as u32
    }
}

#[derive(Debug, Clone, Default)]
pub struct EventQueue {
    /// Heap of the events, each particle's at most once (with the calendar on, only the events
    /// due in its current bucket). The events sit in the heap itself, so that the first one is
    /// read from the heap's first cache line (a separate slot per particle was a cache miss
    /// per event at large N).
    heap: Vec<Event>,
    /// Position of each particle's event in `heap`, IN_LIST, or NOWHERE.
    pos: Vec<u32>,
    cal: Calendar,
    /// Whether the calendar is used (it is switched on at the first `shift`, once the event
    /// rate that sets its bucket width is known).
    use_calendar: bool,
    seq: u64,
}

impl EventQueue {
    /// A queue for `n` particles: a plain heap below [`super::world::CALENDAR_MIN_N`], a calendar over a
    /// heap from there on.
    pub fn with_particles(n: usize) -> EventQueue {
        EventQueue::new(n, QueueKind::Auto.calendar(n))
    }

    /// A queue for `n` particles, with or without the calendar (the two pop the same events in
    /// the same order; the plain heap is the calendar's reference).
    pub fn new(n: usize, calendar: bool) -> EventQueue {
        EventQueue {
            heap: super::memory::with_capacity(n),
            pos: super::memory::filled(n, NOWHERE),
            cal: Calendar::default(),
            use_calendar: calendar,
            seq: 0,
        }
    }

    fn ensure(&mut self, iu: usize) {
        if iu >= self.pos.len() {
            self.pos.resize(iu + 1, NOWHERE);
            if self.cal.inv_w > 0.0 {
                self.cal.nodes.resize(iu + 1, Node::UNUSED);
            }
        }
    }

    /// Set particle `i`'s event (replacing the one it had).
    pub fn push(&mut self, time: f64, i: u32, kind: EventKind) {
        self.seq += 1;
        let ev = Event {
            time,
            seq: self.seq,
            i,
            kind,
        };
        let iu = i as usize;
        self.ensure(iu);
        if self.use_calendar {
            self.cal.pushes += 1;
            if self.cal.bucket(time) > self.cal.cur {
                self.push_later(ev);
                return;
            }
        }
        match self.pos[iu] {
            NOWHERE => self.heap_insert(ev),
            IN_LIST => {
                self.unlink(iu);
                self.heap_insert(ev);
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

    /// Set an event that is not due in the calendar's current bucket.
    fn push_later(&mut self, ev: Event) {
        self.remove(ev.i);
        self.link(ev);
    }

    fn heap_insert(&mut self, ev: Event) {
        self.heap.push(ev);
        self.sift_up(self.heap.len() - 1);
    }

    /// Put `ev` (not due yet) into its bucket's list, or the overflow list.
    fn link(&mut self, ev: Event) {
        let c = &mut self.cal;
        let iu = ev.i as usize;
        let b = c.bucket(ev.time);
        let list = if b < c.cur + c.ring() {
            (b as usize & c.mask) as u32
        } else {
            c.overflow += 1;
            c.overflow_list()
        };
        let head = c.heads[list as usize];
        c.nodes[iu] = Node {
            event: ev,
            next: head,
            prev: NOWHERE,
            list,
        };
        if head != NOWHERE {
            c.nodes[head as usize].prev = ev.i;
        }
        c.heads[list as usize] = ev.i;
        c.listed += 1;
        self.pos[iu] = IN_LIST;
    }

    /// Take particle `iu`'s event out of its list.
    fn unlink(&mut self, iu: usize) -> Event {
        let c = &mut self.cal;
        let node = c.nodes[iu];
        let (p, n) = (node.prev, node.next);
        let list = node.list as usize;
        if p == NOWHERE {
            c.heads[list] = n;
        } else {
            c.nodes[p as usize].next = n;
        }
        if n != NOWHERE {
            c.nodes[n as usize].prev = p;
        }
        if list == c.overflow_list() as usize {
            c.overflow -= 1;
        }
        c.listed -= 1;
        self.pos[iu] = NOWHERE;
        node.event
    }

    /// Move the calendar on to its next bucket: at the start of each ring, the overflow events
    /// now less than a ring ahead go to their buckets; then the bucket's events go to the heap.
    /// When only overflow events are left, jump to the earliest.
    fn advance(&mut self) {
        let ring = self.cal.ring();
        if self.cal.overflow == self.cal.listed {
            let mut earliest = i64::MAX;
            let mut j = self.cal.heads[self.cal.overflow_list() as usize];
            while j != NOWHERE {
                let ju = j as usize;
                earliest = earliest.min(self.cal.bucket(self.cal.nodes[ju].event.time));
                j = self.cal.nodes[ju].next;
            }
            self.cal.cur = earliest;
            self.rescan_overflow();
            return;
        }
        self.cal.cur += 1;
        if self.cal.cur.rem_euclid(ring) == 0 {
            self.rescan_overflow();
        }
        let slot = self.cal.cur as usize & self.cal.mask;
        while self.cal.heads[slot] != NOWHERE {
            let j = self.cal.heads[slot] as usize;
            let ev = self.unlink(j);
            debug_assert_eq!(self.cal.bucket(ev.time), self.cal.cur);
            self.heap_insert(ev);
        }
        self.cal.ahead = self.cal.heads[(slot + 1) & self.cal.mask];
    }

    /// Walk the next bucket's list one node on while the current bucket is processed, and
    /// start loading the node after it: when that bucket is drained into the heap, its chain of
    /// nodes (each found only through the one before) is then in cache. Returns the particle
    /// of the node reached, whose event is among the next few, for the caller to prefetch. A
    /// hint only: a node that has left the list since leads elsewhere, which changes no result.
    #[inline]
    pub fn lookahead(&mut self) -> Option<u32> {
        let k = self.cal.ahead;
        let next = self.cal.nodes.get(k as usize)?.next;
        self.cal.ahead = next;
        if let Some(n) = self.cal.nodes.get(next as usize) {
            prefetch(n);
        }
        Some(k)
    }

    /// Relink the overflow events that are now less than a ring ahead (or due).
    fn rescan_overflow(&mut self) {
        let ring = self.cal.ring();
        let mut j = self.cal.heads[self.cal.overflow_list() as usize];
        while j != NOWHERE {
            let ju = j as usize;
            let after = self.cal.nodes[ju].next;
            let b = self.cal.bucket(self.cal.nodes[ju].event.time);
            if b < self.cal.cur + ring {
                let ev = self.unlink(ju);
                if b <= self.cal.cur {
                    self.heap_insert(ev);
                } else {
                    self.link(ev);
                }
            }
            j = after;
        }
    }

    /// Drop particle `i`'s event, if it has one.
    pub fn remove(&mut self, i: u32) {
        let iu = i as usize;
        match self.pos.get(iu) {
            None | Some(&NOWHERE) => {}
            Some(&IN_LIST) => {
                self.unlink(iu);
            }
            Some(&k) => {
                self.take(k as usize);
            }
        }
    }

    /// The earliest event, left in the queue. The caller must then set (`push`) or `remove`
    /// that particle's event: replacing the first key in place costs one sift instead of the
    /// two of `pop` and `push`, and pops in exactly the same order (the order depends on the
    /// keys alone).
    #[inline]
    pub fn first(&mut self) -> Option<Event> {
        while self.heap.is_empty() && self.cal.listed > 0 {
            self.advance();
        }
        self.heap.first().copied()
    }

    /// The two events that follow the first one in the heap (its children): one of them comes
    /// next, unless the first particle's own new prediction is earlier. For prefetching.
    #[inline]
    pub fn runners_up(&self) -> &[Event] {
        self.heap.get(1..self.heap.len().min(3)).unwrap_or(&[])
    }

    pub fn pop(&mut self) -> Option<Event> {
        self.first()?;
        self.take(0)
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

    /// Move the key at `k` down to its place. (Floyd's bottom-up variant, one comparison per
    /// level down to a leaf and then back up, was 4 % slower at N = 130.)
    fn sift_down(&mut self, mut k: usize) {
        let n = self.heap.len();
        let key = self.heap[k];
        loop {
            let l = 2 * k + 1;
            // The earlier child, chosen without a branch where both exist.
            let c = if l + 1 < n {
                l + usize::from(self.heap[l + 1].before(&self.heap[l]))
            } else if l < n {
                l
            } else {
                break;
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
        self.heap.len() + self.cal.listed
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Subtract `dt` from every queued time (clock rebase). Rounding is monotone, so the order of
    /// events is kept (times that become equal keep their sequence order). The heap needs no
    /// reordering; the calendar is built again, with a bucket width from the events set
    /// during the `dt` that ended.
    pub fn shift(&mut self, dt: f64) {
        for e in &mut self.heap {
            e.time -= dt;
        }
        if !self.use_calendar {
            return;
        }
        for (i, &p) in self.pos.iter().enumerate() {
            if p == IN_LIST {
                self.cal.nodes[i].event.time -= dt;
            }
        }
        let rate = self.cal.pushes as f64 / dt;
        let inv_w = if rate > 0.0 && rate.is_finite() {
            rate / EVENTS_PER_BUCKET
        } else {
            self.cal.inv_w
        };
        self.build(self.events(), inv_w);
    }

    /// Put `events` into a calendar with buckets of width `1 / inv_w` (all into the heap if
    /// `inv_w` is 0) and a ring of at least as many buckets as particles. At an event rate R,
    /// a width of E/R puts about E = [`EVENTS_PER_BUCKET`] events into a bucket.
    fn build(&mut self, events: Vec<Event>, inv_w: f64) {
        let n = self.pos.len();
        let ring = n.next_power_of_two().max(2);
        self.heap.clear();
        self.pos.iter_mut().for_each(|p| *p = NOWHERE);
        let mut cal = std::mem::take(&mut self.cal);
        cal.inv_w = inv_w;
        cal.mask = ring - 1;
        let refill = |v: &mut Vec<u32>, len: usize| {
            if v.len() == len {
                v.iter_mut().for_each(|x| *x = NOWHERE);
            } else {
                *v = super::memory::filled(len, NOWHERE);
            }
        };
        refill(&mut cal.heads, ring + 1);
        if cal.nodes.len() != n {
            cal.nodes = super::memory::filled(n, Node::UNUSED);
        }
        cal.listed = 0;
        cal.overflow = 0;
        cal.pushes = 0;
        let first = events.iter().map(|e| e.time).fold(f64::INFINITY, f64::min);
        cal.cur = if first.is_finite() {
            cal.bucket(first)
        } else {
            0
        };
        cal.ahead = NOWHERE;
        self.cal = cal;
        for ev in events {
            if self.cal.bucket(ev.time) <= self.cal.cur {
                self.heap_insert(ev);
            } else {
                self.link(ev);
            }
        }
    }

    /// All queued events (for checkpoints).
    /// Give every particle a new index: particle `i` becomes `new_of_old[i]`, in its events and
    /// as a pair partner. The pop order is a function of the (time, sequence) keys alone, so it
    /// does not change.
    pub fn relabel(&mut self, new_of_old: &[u32]) {
        let mut events = self.events();
        for ev in &mut events {
            ev.i = new_of_old[ev.i as usize];
            if let EventKind::Pair { j, .. } = &mut ev.kind {
                *j = new_of_old[*j as usize];
            }
        }
        if self.use_calendar {
            let (inv_w, pushes) = (self.cal.inv_w, self.cal.pushes);
            self.build(events, inv_w);
            self.cal.pushes = pushes;
        } else {
            self.heap.clear();
            self.pos.iter_mut().for_each(|p| *p = NOWHERE);
            for ev in events {
                self.heap_insert(ev);
            }
        }
    }

    pub fn events(&self) -> Vec<Event> {
        let mut all = self.heap.clone();
        all.extend(
            self.pos
                .iter()
                .enumerate()
                .filter(|(_, &p)| p == IN_LIST)
                .map(|(i, _)| self.cal.nodes[i].event),
        );
        all
    }

    /// Rebuild from events and the last sequence number (for checkpoints). The calendar, if
    /// used, starts again at the next `shift`.
    pub fn from_parts(n: usize, calendar: bool, events: Vec<Event>, seq: u64) -> EventQueue {
        let mut q = EventQueue::new(n, calendar);
        q.seq = seq;
        for ev in events {
            let iu = ev.i as usize;
            q.ensure(iu);
            q.heap_insert(ev);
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
        q.push(2.0, 0, EventKind::Wall(WallId::Bottom));
        q.push(1.0, 1, EventKind::Wall(WallId::Bottom));
        q.push(1.0, 2, EventKind::Wall(WallId::Bottom));
        q.push(5.0, 3, EventKind::Wall(WallId::Bottom));
        // Particle 3 predicted again, earlier; particle 1 later.
        q.push(0.5, 3, EventKind::Wall(WallId::Lid));
        q.push(3.0, 1, EventKind::Wall(WallId::Lid));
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

    /// The heap, and the calendar over it, pop exactly what a reference (sort by time, then
    /// sequence) gives, on random pushes, replacements, removals and clock shifts. The coarse
    /// times make ties. The clock shifts set the calendar's bucket width: with shifts of
    /// 0.5 to 10, 5 to 100 and 500 to 10^4 the pending events span some 10^4, 10^2 and 2
    /// buckets, so the overflow list, jumps over empty rings and single buckets all occur.
    #[test]
    fn matches_a_sorted_reference() {
        against_reference(false, 1.0);
        for shift_unit in [0.5, 5.0, 500.0] {
            against_reference(true, shift_unit);
        }
    }

    fn against_reference(calendar: bool, shift_unit: f64) {
        let scale = 0.5;
        use rand::{Rng, SeedableRng};
        let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
        let n = 300;
        let mut q = EventQueue::new(n, calendar);
        let mut reference: Vec<Option<(f64, u64)>> = vec![None; n];
        let mut seq = 0;
        for step in 0..100_000 {
            let i = rng.random_range(0..n);
            if step % 997 == 0 {
                // Rebuilt from its events, as from a checkpoint.
                q = EventQueue::from_parts(n, calendar, q.events(), q.seq());
            }
            if step % 500 == 499 {
                let dt = shift_unit * rng.random_range(1..20) as f64;
                q.shift(dt);
                for (t, _) in reference.iter_mut().flatten() {
                    *t -= dt;
                }
            }
            assert_eq!(q.len(), reference.iter().flatten().count(), "step {step}");
            // The lookahead only hints (its node may have left the list): it must never name a
            // particle out of range, and never change what pops.
            if let Some(j) = q.lookahead() {
                assert!((j as usize) < n, "step {step}: lookahead {j}");
            }
            match rng.random_range(0..4) {
                0 | 1 => {
                    // Coarse times so that ties occur.
                    let t = (rng.random_range(0..100) as f64) * scale;
                    q.push(t, i as u32, EventKind::Recheck);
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
                        "calendar {calendar}, shifts of {shift_unit}, step {step}"
                    );
                    if let Some((t0, _, k)) = want {
                        let t = t0 + (rng.random_range(0..40) as f64) * scale;
                        q.push(t, k as u32, EventKind::Recheck);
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
                            assert_eq!(
                                (e.time, e.seq, e.i as usize),
                                (t, s, k),
                                "calendar {calendar}, shifts of {shift_unit}, step {step}"
                            );
                            reference[k] = None;
                        }
                        (w, g) => panic!("step {step}: {w:?} vs {g:?}"),
                    }
                }
            }
        }
    }
}
