//! Process-wide settings a host program chooses once at start-up; the
//! `modpol` binary applies them, programs that embed [`crate::Runtime`] may.

/// Keep freed heap memory in the process instead of handing it back to the
/// kernel at once.
///
/// glibc returns the top of the heap to the kernel as soon as more than
/// 128 KiB of it are free, and serves blocks of 128 KiB and more straight from
/// `mmap`. A script that makes and drops the same values over and over (100
/// sampled trajectories are 640 KB) then takes a page fault, and the kernel
/// clears a page, for every 4 KiB it touches: 30 % of the time of `sample`
/// in the benchmarks went there. With this, up to 256 MiB of freed heap
/// stay mapped for reuse and blocks below 32 MiB come from the heap. Only
/// the allocator's bookkeeping changes, never a result. A no-op on other C
/// libraries.
pub fn keep_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        // SAFETY: mallopt only sets allocator parameters; it is safe to call
        // at any time, and a refused value leaves the default in place.
        unsafe {
            libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
            libc::mallopt(libc::M_TRIM_THRESHOLD, 256 << 20);
            libc::mallopt(libc::M_TOP_PAD, 16 << 20);
        }
    }
}
