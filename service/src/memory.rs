//! The allocator of a long-running service: how many glibc malloc arenas it may use, what
//! the heap holds, and handing free pages back to the system.
//!
//! glibc gives threads that allocate at the same time arenas of their own, up to 8 per
//! core, and returns little of an arena's free memory to the system. A service whose plans
//! run on a pool of blocking threads (which come and go) then grows in resident memory
//! under plan queries alone: 14 -> 332 MB over 8 minutes at 20 queries/s, where the same
//! load with `MALLOC_ARENA_MAX=2` stayed at 93-138 MB. [`limit_arenas`] sets that limit at
//! start-up (`mallopt(M_ARENA_MAX)`), before the runtime starts its threads; an explicit
//! `MALLOC_ARENA_MAX` in the environment wins.
//!
//! Free memory inside an arena is returned only from the arena's top, so a burst (a fleet of
//! plans at once, a large map decoded) leaves pages resident that nothing uses. [`trim_task`]
//! calls `malloc_trim(0)` every `--malloc-trim-s`, which gives every arena's free pages back
//! (`madvise(MADV_DONTNEED)`), and [`usage`] tells a leak (heap in use grows) from retention
//! (free heap grows) in the status (docs/protocol.md, "Status").
//!
//! Elsewhere than Linux with glibc, all of it does nothing and [`usage`] is `None`.
use nomopp_proto::status::MemoryStatus;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;
use tokio::sync::watch;

/// The arenas `serve` allows by default (`--malloc-arenas`).
pub const DEFAULT_ARENAS: u32 = 2;

/// How often `serve` trims the heap by default (`--malloc-trim-s`).
pub const DEFAULT_TRIM_PERIOD: Duration = Duration::from_secs(30);

/// Trims done since the process started.
static TRIMS: AtomicU64 = AtomicU64::new(0);

/// Limits glibc's malloc to `arenas` arenas (0: leave glibc's default). Returns whether a
/// limit was set: not when `arenas` is 0, when `MALLOC_ARENA_MAX` is set in the
/// environment (glibc read it already), or on another C library.
pub fn limit_arenas(arenas: u32) -> bool {
    if arenas == 0 || std::env::var_os("MALLOC_ARENA_MAX").is_some() {
        return false;
    }
    sys::set_arena_max(arenas)
}

/// Gives the heap's free pages back to the system; returns whether any were.
pub fn trim() -> bool {
    TRIMS.fetch_add(1, Ordering::Relaxed);
    sys::trim()
}

/// The process's memory now: resident set, heap in use and free (every arena), mapped
/// chunks, trims so far. `None` where it cannot be read.
pub fn usage() -> Option<MemoryStatus> {
    let heap = sys::heap()?;
    Some(MemoryStatus {
        resident_bytes: resident_bytes().unwrap_or(0),
        heap_in_use_bytes: heap.in_use,
        heap_free_bytes: heap.free,
        mmapped_bytes: heap.mmapped,
        trims: TRIMS.load(Ordering::Relaxed),
    })
}

/// Trims the heap every `period` until `stop` fires; `None` never trims.
pub(crate) async fn trim_task(period: Option<Duration>, mut stop: watch::Receiver<bool>) -> zenoh::Result<()> {
    let Some(period) = period else { return Ok(()) };
    let mut tick = tokio::time::interval(period);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    tick.tick().await;
    loop {
        tokio::select! {
            _ = stop.changed() => break,
            _ = tick.tick() => {
                // malloc_trim walks every arena under its lock: off the executor.
                match tokio::task::spawn_blocking(trim).await {
                    Ok(released) => tracing::debug!(released, "heap trimmed"),
                    Err(e) => tracing::warn!(error = %e, "heap trim did not run"),
                }
            }
        }
    }
    Ok(())
}

/// Resident set size from `/proc/self/statm` (pages times the page size).
fn resident_bytes() -> Option<u64> {
    let statm = std::fs::read_to_string("/proc/self/statm").ok()?;
    let pages: u64 = statm.split_whitespace().nth(1)?.parse().ok()?;
    Some(pages * sys::page_size())
}

/// The heap as the allocator counts it.
struct Heap {
    in_use: u64,
    free: u64,
    mmapped: u64,
}

#[cfg(all(target_os = "linux", target_env = "gnu"))]
mod sys {
    pub fn set_arena_max(arenas: u32) -> bool {
        let n = i32::try_from(arenas).unwrap_or(i32::MAX);
        // SAFETY: mallopt only changes a malloc parameter; called before the runtime's threads.
        unsafe { libc::mallopt(libc::M_ARENA_MAX, n) == 1 }
    }

    pub fn trim() -> bool {
        // SAFETY: malloc_trim takes the arenas' locks itself; any thread may call it.
        unsafe { libc::malloc_trim(0) == 1 }
    }

    pub fn heap() -> Option<super::Heap> {
        // SAFETY: mallinfo2 reads the allocator's counters under its locks (glibc >= 2.33).
        let m = unsafe { libc::mallinfo2() };
        Some(super::Heap { in_use: m.uordblks as u64, free: m.fordblks as u64, mmapped: m.hblkhd as u64 })
    }

    pub fn page_size() -> u64 {
        // SAFETY: sysconf has no preconditions.
        let n = unsafe { libc::sysconf(libc::_SC_PAGESIZE) };
        u64::try_from(n).unwrap_or(4096)
    }
}

#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
mod sys {
    pub fn set_arena_max(_arenas: u32) -> bool {
        false
    }

    pub fn trim() -> bool {
        false
    }

    pub fn heap() -> Option<super::Heap> {
        None
    }

    pub fn page_size() -> u64 {
        4096
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zero_leaves_the_default_and_a_limit_is_taken() {
        assert!(!limit_arenas(0));
        #[cfg(all(target_os = "linux", target_env = "gnu"))]
        if std::env::var_os("MALLOC_ARENA_MAX").is_none() {
            assert!(limit_arenas(DEFAULT_ARENAS));
        }
    }

    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    #[test]
    fn usage_sees_memory_in_use_and_a_trim_hands_free_pages_back() {
        let before = usage().expect("glibc reports its heap");
        assert!(before.resident_bytes > 0);
        // 4096 blocks of 16 KiB (below the mmap threshold: they live in the heap).
        let blocks: Vec<Vec<u8>> = (0..4096).map(|i| vec![(i % 251) as u8; 16 << 10]).collect();
        let held = usage().expect("heap");
        assert!(held.heap_in_use_bytes >= before.heap_in_use_bytes + (60 << 20), "{before:?} -> {held:?}");
        // Free all but the last, which pins the heap's top: the free pages are inside it.
        let keep = blocks.last().cloned();
        drop(blocks);
        let freed = usage().expect("heap");
        assert!(freed.heap_free_bytes >= 60 << 20, "{freed:?}");
        let rss_freed = freed.resident_bytes;
        trim();
        let trimmed = usage().expect("heap");
        assert_eq!(trimmed.trims, freed.trims + 1);
        assert!(trimmed.resident_bytes + (30 << 20) < rss_freed, "trim gave back {} -> {}", rss_freed, trimmed.resident_bytes);
        drop(keep);
    }
}
