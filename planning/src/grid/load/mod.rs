//! Map loaders: the contract's JSON Map, Moving AI `.map` (and its `.scen` scenario files),
//! ROS map_server `.yaml` + `.pgm`.
//!
//! [`load_map`] picks the reader from the file's extension. Every reader returns an
//! [`OccupancyGrid`] in the contract layout (`data[cy*width + cx]`) or a [`GridError`] that
//! names the file and the line or field at fault; none panics on outside data.
//!
//! # Layout
//! - [`json`]: the contract Map, through `nomopp_proto::validate` with default limits.
//! - [`movingai`]: Moving AI `.map` (`cx` = column, `cy` = row from the file's first row).
//! - [`scen`]: Moving AI `.scen` scenario rows.
//! - [`ros_map`]: map_server `.yaml` (a small flat `key: value` reader) and its PGM image.
pub mod json;
pub mod movingai;
pub mod ros_map;
pub mod scen;

use super::{GridError, OccupancyGrid};
use std::path::Path;

/// Reads a whole file, naming it in the error.
pub(crate) fn read_file(path: &Path) -> Result<Vec<u8>, GridError> {
    std::fs::read(path).map_err(|source| GridError::Io { path: path.display().to_string(), source })
}

/// Loads a map, choosing the format from the extension: `.map` (Moving AI), `.yaml` / `.yml`
/// (ROS map_server, with its image next to it), `.json` (contract Map).
///
/// # Errors
/// [`GridError::Field`] with field `extension` for any other extension; otherwise whatever
/// the format's reader returns ([`GridError::Io`], [`GridError::Line`], [`GridError::Field`],
/// [`GridError::Invalid`]).
pub fn load_map(path: impl AsRef<Path>) -> Result<OccupancyGrid, GridError> {
    let path = path.as_ref();
    let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("map") => movingai::load_movingai(path),
        Some("yaml") | Some("yml") => ros_map::load_ros_map(path),
        Some("json") => json::load_json_map(path),
        other => Err(GridError::Field {
            path: path.display().to_string(),
            field: "extension".into(),
            message: format!(
                "unknown map format {:?} (expected .map, .yaml, .yml or .json)",
                other.unwrap_or("")
            ),
        }),
    }
}

/// The map id the command line gives a map file: its file stem (`maps/demo.yaml` -> `demo`).
pub fn map_id_for(path: impl AsRef<Path>) -> String {
    path.as_ref()
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| "map".into())
}
