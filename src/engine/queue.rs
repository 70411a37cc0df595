//! The event queue: a binary min-heap of predicted events ordered by (time, sequence number),
//! with lazy deletion (physics.md §4.4). Ties are broken by insertion order, so a run is
//! deterministic.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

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

/// A predicted event of particle `i`, valid while `i`'s prediction epoch is `epoch`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Event {
    pub time: f64,
    pub seq: u64,
    pub i: u32,
    pub epoch: u32,
    pub kind: EventKind,
}

impl Eq for Event {}

impl Ord for Event {
    fn cmp(&self, other: &Self) -> Ordering {
        // Reversed: BinaryHeap is a max-heap, we want the earliest event on top.
        other
            .time
            .total_cmp(&self.time)
            .then_with(|| other.seq.cmp(&self.seq))
    }
}

impl PartialOrd for Event {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

#[derive(Debug, Clone, Default)]
pub struct EventQueue {
    heap: BinaryHeap<Event>,
    seq: u64,
}

impl EventQueue {
    pub fn push(&mut self, time: f64, i: u32, epoch: u32, kind: EventKind) {
        self.seq += 1;
        self.heap.push(Event {
            time,
            seq: self.seq,
            i,
            epoch,
            kind,
        });
    }

    pub fn peek_time(&self) -> Option<f64> {
        self.heap.peek().map(|e| e.time)
    }

    pub fn pop(&mut self) -> Option<Event> {
        self.heap.pop()
    }

    pub fn len(&self) -> usize {
        self.heap.len()
    }

    pub fn is_empty(&self) -> bool {
        self.heap.is_empty()
    }

    /// Subtract `dt` from every queued time (clock rebase). Rounding is monotone, so the order of
    /// events is kept (times that become equal keep their sequence order).
    pub fn shift(&mut self, dt: f64) {
        let mut v = std::mem::take(&mut self.heap).into_vec();
        for e in &mut v {
            e.time -= dt;
        }
        self.heap = BinaryHeap::from(v);
    }

    /// Drop stale events (those `keep` rejects) to bound memory.
    pub fn retain(&mut self, keep: impl Fn(&Event) -> bool) {
        self.heap.retain(|e| keep(e));
    }

    /// All queued events in pop order (for checkpoints).
    pub fn to_sorted_vec(&self) -> Vec<Event> {
        let mut v = self.heap.clone().into_sorted_vec();
        v.reverse();
        v
    }

    /// Rebuild from events and the next sequence number (for checkpoints).
    pub fn from_parts(events: Vec<Event>, seq: u64) -> EventQueue {
        EventQueue {
            heap: BinaryHeap::from(events),
            seq,
        }
    }

    pub fn seq(&self) -> u64 {
        self.seq
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pops_in_time_then_insertion_order() {
        let mut q = EventQueue::default();
        q.push(2.0, 0, 0, EventKind::Wall(WallId::Bottom));
        q.push(1.0, 1, 0, EventKind::Wall(WallId::Bottom));
        q.push(1.0, 2, 0, EventKind::Wall(WallId::Bottom));
        q.shift(0.5);
        let order: Vec<u32> = std::iter::from_fn(|| q.pop()).map(|e| e.i).collect();
        assert_eq!(order, vec![1, 2, 0]);
    }
}
