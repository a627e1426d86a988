//! Software prefetch: asking the processor for a cache line without waiting for it.
//!
//! Past a few times 10⁴ spheres the engine's arrays (≈ 230 bytes a sphere) outgrow the
//! last-level cache, and every event waits on main memory, one load after another: the
//! sphere's slot, its partner, the records of its 27 cells, the calendar's path. A prefetch
//! issued an event ahead turns those waits into one ([`crate::sim`]). It has no effect on
//! any result: it reads nothing and cannot fault.

/// Asks for the cache line that holds `x`.
#[inline(always)]
pub fn prefetch<T>(x: &T) {
    prefetch_ptr(x as *const T);
}

/// Asks for the cache line at `x`, which need not point into anything (nothing is read).
#[inline(always)]
pub fn prefetch_ptr<T>(x: *const T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: `prefetcht0` is part of SSE, which every x86_64 processor has; it reads no
    // memory, so it is sound for any address and never faults.
    unsafe {
        std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(x as *const i8)
    };
    #[cfg(not(target_arch = "x86_64"))]
    let _ = x;
}
