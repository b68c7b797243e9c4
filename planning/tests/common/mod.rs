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
