//! How a stage process keeps the memory it frees: for the next cycle, not for the kernel.
//!
//! glibc's malloc hands a large block (from 128 KiB, a threshold it then raises as it sees
//! them freed) to `mmap` and back to the kernel when it is freed, and trims the heap's free top
//! above 128 KiB. Every cycle of a stage allocates such blocks (a scan's labels, a target's
//! features, the planner's visibility tables), and each one handed back costs a page fault per
//! 4 KiB page when it is allocated again: in `vantage bench` a first view's registration was
//! 10 ms slower in the graph than in one process, most of it in the kernel clearing pages.
//! Raising both thresholds keeps freed blocks in the heap, ready for the next cycle, at the
//! cost of holding the process's peak (tens of MiB: `vantage bench`'s peak MiB column).
//!
//! A fresh process still takes those faults once, in its first cycle (the segmenter's first
//! view of scene 1: about 1,500). Writing the heap and the shared-memory samples at start
//! took them out of the cycle but left the graph's first-view latency as it was, over 72
//! cycles side by side, while doubling the segmenter's peak: not kept.

/// Blocks up to this size come from the heap, and a free top up to this size stays.
const KEEP_BYTES: i32 = 512 << 20;

/// Applies the policy above to this process; nothing to do under an allocator other than
/// glibc's.
pub fn keep_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only sets malloc's tunables; it is called before any thread is started.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, KEEP_BYTES);
        libc::mallopt(libc::M_TRIM_THRESHOLD, KEEP_BYTES);
    }
}
