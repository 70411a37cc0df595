//! The engine's large arrays (particles, grid cells, event heap) on transparent huge pages.
//!
//! At N = 6x10^4 these arrays take about 35 MB, and each event touches a handful of places in
//! them at random: with 4 KiB pages nearly every such access also missed the TLB (perf showed
//! the prefetches of the next event's particle stalling on page walks). Linux backs memory
//! with 2 MiB pages only where asked (`madvise(MADV_HUGEPAGE)`, the default
//! `transparent_hugepage=madvise` mode), and only for memory not yet touched, so these
//! helpers reserve the buffer, advise it and only then fill it. Elsewhere, or when the kernel
//! says no, they are plain `Vec`s: the hint changes speed, never results.

/// Buffers smaller than this gain nothing from huge pages and are not advised.
const MIN_ADVISED_BYTES: usize = 2 << 20;

/// An empty `Vec` with room for `n` elements, its buffer advised for huge pages if large.
pub(crate) fn with_capacity<T>(n: usize) -> Vec<T> {
    let v: Vec<T> = Vec::with_capacity(n);
    advise(
        v.as_ptr().cast::<u8>(),
        v.capacity() * std::mem::size_of::<T>(),
    );
    v
}

/// `n` copies of `value` in an advised buffer.
pub(crate) fn filled<T: Clone>(n: usize, value: T) -> Vec<T> {
    let mut v = with_capacity(n);
    v.resize(n, value);
    v
}

/// A copy of `items` in an advised buffer (for arrays that come from elsewhere, such as a
/// checkpoint's).
pub(crate) fn copied<T: Clone>(items: &[T]) -> Vec<T> {
    let mut v = with_capacity(items.len());
    v.extend_from_slice(items);
    v
}

#[cfg(target_os = "linux")]
fn advise(ptr: *const u8, bytes: usize) {
    if bytes < MIN_ADVISED_BYTES {
        return;
    }
    // The whole pages inside the buffer.
    let page = 4096;
    let start = (ptr as usize).div_ceil(page) * page;
    let end = (ptr as usize + bytes) / page * page;
    if end <= start {
        return;
    }
    // SAFETY: madvise only changes how the kernel backs this range of our own, live, not yet
    // touched allocation; it reads and writes no memory. MADV_HUGEPAGE does not change
    // contents. A failure (e.g. THP compiled out) leaves the range as it was.
    let _ = unsafe { libc::madvise(start as *mut libc::c_void, end - start, libc::MADV_HUGEPAGE) };
}

#[cfg(not(target_os = "linux"))]
fn advise(_ptr: *const u8, _bytes: usize) {
    let _ = MIN_ADVISED_BYTES;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn advised_vectors_hold_what_plain_ones_do() {
        let big = 3 * MIN_ADVISED_BYTES / 8;
        assert_eq!(filled(big, 7u64), vec![7u64; big]);
        let items: Vec<u32> = (0..1_000_000).collect();
        assert_eq!(copied(&items), items);
        let mut v: Vec<u8> = with_capacity(10);
        v.extend_from_slice(b"sidewall");
        assert_eq!(v, b"sidewall");
    }
}
