//! Where the tests and benches of this crate find their data (shared by each of them).
#![allow(dead_code)]
use std::path::{Path, PathBuf};

/// The repository root.
pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The Moving AI benchmark folder: `$NOMOPP_MOVINGAI_DIR` if set, else the copy vendored in
/// the repository (`bench/movingai`).
pub fn benchmark_dir() -> PathBuf {
    match std::env::var_os("NOMOPP_MOVINGAI_DIR") {
        Some(d) => PathBuf::from(d),
        None => repo().join("bench/movingai"),
    }
}

/// The `.scen` files of the benchmark folder ([`benchmark_dir`]), sorted by name.
///
/// # Panics
/// When the folder cannot be read.
pub fn scenario_files() -> Vec<PathBuf> {
    let dir = benchmark_dir();
    let mut scens: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("benchmark folder {}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "scen"))
        .collect();
    scens.sort();
    scens
}
