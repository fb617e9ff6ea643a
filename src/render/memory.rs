//! Hints about memory that the renderer reads at random: prefetches, and huge pages.
//!
//! The renderer is scalar: a load that misses every cache stalls its path for the whole
//! trip to memory, where a wavefront renderer (Mitsuba 3's LLVM variants) has other lanes'
//! loads in flight. Where the address of a later read is known early (the sky map's
//! sampling column before a bounce ray is traced), a prefetch lets that ray's traversal
//! hide the trip. Only where the read is sure to follow: a prefetch that misses costs
//! time of its own on these machines (the sky texels of a shadow ray, read only if it is
//! unblocked, are not prefetched: `lights::SampledLi`). And a read at random over tens
//! of MiB misses the TLB as well as the caches unless the memory is on 2 MiB pages.

/// Starts loading the cache line holding `value` into every cache level. Never faults and
/// changes nothing a program can observe but its timing.
#[inline(always)]
pub(crate) fn prefetch<T>(value: &T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch is a hint; it reads nothing architecturally and cannot fault,
    // and the pointer comes from a reference besides.
    unsafe {
        use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
        _mm_prefetch::<_MM_HINT_T0>((value as *const T).cast::<i8>());
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = value;
}

/// Below this a table fits the TLB's reach on 4 KiB pages well enough.
const HUGE_PAGES_FROM_BYTES: usize = 4 << 20;

/// An empty `Vec` with room for `n` elements, whose memory the kernel is asked to back with
/// 2 MiB pages before any of it is touched. Linux's transparent huge pages in `madvise`
/// mode (the default of Ubuntu and Debian) are given only to memory that asks, and must be
/// asked before the first write faults small pages in. Fill it without growing it past
/// `n`: a reallocation would lose the advice.
///
/// On the living room's 2048x1024 sky map (32 MiB of texels, 32 MiB of alias table) this
/// took the render from 0.78 to 0.88 M samples/s; with every allocation on huge pages
/// (THP `always`) it was no faster, so the BVH does without.
///
/// Malloc may hand out heap memory that earlier allocations touched, which the advice
/// then misses: the demo street's 10 MiB power-sampling table came on small pages that
/// way (the process's huge pages 78 MiB, 88 with it on them). Tried on 2026-12-24 and not
/// kept: collapsing the range's whole 2 MiB pages at allocation (`MADV_COLLAPSE`, Linux
/// 6.1+), which put it on huge pages; the street ran 0.987x side by side (six rounds,
/// `bench_pair.py builds`), so that table's TLB misses were not what its prefetch waits on.
pub(crate) fn vec_on_huge_pages<T>(n: usize) -> Vec<T> {
    let v: Vec<T> = Vec::with_capacity(n);
    let bytes = n.saturating_mul(size_of::<T>());
    #[cfg(target_os = "linux")]
    if bytes >= HUGE_PAGES_FROM_BYTES {
        const PAGE: usize = 4096;
        let start = v.as_ptr() as usize;
        let first_page = start.next_multiple_of(PAGE);
        let end = start + bytes;
        if end > first_page {
            // SAFETY: the range lies inside the Vec's own allocation (its last page may
            // extend past it: advice is per page, and changes only how the kernel backs
            // memory, never its contents). A failure (THP off) leaves small pages.
            unsafe {
                libc::madvise(
                    first_page as *mut libc::c_void,
                    end - first_page,
                    libc::MADV_HUGEPAGE,
                );
            }
        }
    }
    #[cfg(not(target_os = "linux"))]
    let _ = (bytes, HUGE_PAGES_FROM_BYTES);
    v
}
