//! The allocator of a long-running `serve`: how many glibc malloc arenas it may use.
//!
//! glibc gives threads that allocate at the same time arenas of their own, up to 8 per
//! core, and returns little of an arena's free memory to the system. A service whose plans
//! run on a pool of blocking threads (which come and go) then grows in resident memory
//! under plan queries alone: 14 -> 332 MB over 8 minutes at 20 queries/s, where the same
//! load with `MALLOC_ARENA_MAX=2` stayed at 93-138 MB. [`limit_arenas`] sets that limit at
//! start-up (`mallopt(M_ARENA_MAX)`), before the runtime starts its threads; an explicit
//! `MALLOC_ARENA_MAX` in the environment wins. Elsewhere than Linux with glibc it does
//! nothing.

/// The arenas `serve` allows by default (`--malloc-arenas`).
pub const DEFAULT_ARENAS: u32 = 2;

/// Limits glibc's malloc to `arenas` arenas (0: leave glibc's default). Returns whether a
/// limit was set: not when `arenas` is 0, when `MALLOC_ARENA_MAX` is set in the
/// environment (glibc read it already), or on another C library.
pub fn limit_arenas(arenas: u32) -> bool {
    if arenas == 0 || std::env::var_os("MALLOC_ARENA_MAX").is_some() {
        return false;
    }
    set_arena_max(arenas)
}

#[cfg(all(target_os = "linux", target_env = "gnu"))]
fn set_arena_max(arenas: u32) -> bool {
    let n = i32::try_from(arenas).unwrap_or(i32::MAX);
    // SAFETY: mallopt only changes a malloc parameter; called before the runtime's threads.
    unsafe { libc::mallopt(libc::M_ARENA_MAX, n) == 1 }
}

#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
fn set_arena_max(_arenas: u32) -> bool {
    false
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
}
