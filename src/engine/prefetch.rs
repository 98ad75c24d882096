//! A hint to the processor to start loading a cache line: no effect on any value, only on when
//! memory is read. The event loop uses it to load the next event's disk while it still works on
//! the current one (at N >= 10^5 every event's disk is somewhere in memory, not in a cache).

/// Starts loading the cache line that holds `*p` into every level of the cache.
#[inline(always)]
pub fn prefetch<T>(p: &T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch reads nothing into the program and never faults, and `p` is a valid
    // reference anyway; SSE (which has the instruction) is part of every x86-64.
    unsafe {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        _mm_prefetch::<_MM_HINT_T0>((p as *const T).cast::<i8>());
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = p;
}
