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
//!
//! # Limits
//! A loader reads at most [`MAX_MAP_FILE_BYTES`] of a map file or image (the network's
//! payload limit, `Limits::default().max_payload_bytes`) and [`MAX_YAML_BYTES`] of a ROS
//! `.yaml`: a longer regular file is refused from its size before it is read, and anything
//! else (a device such as `/dev/zero`, a pipe) is read through a bound and refused once it
//! passes it. The cells a file declares are limited as over the network
//! (`Limits::default().max_map_cells`), and so are its resolution and extent
//! (`nomopp_proto::validate::check_map_geometry`).
pub mod json;
pub mod movingai;
pub mod ros_map;
pub mod scen;

use super::{GridError, OccupancyGrid};
use std::io::Read;
use std::path::Path;

/// Most bytes read of a map file (`.map`, `.json`) or a ROS map's image: 64 MiB, the
/// network's payload limit.
pub const MAX_MAP_FILE_BYTES: u64 = nomopp_proto::validate::Limits::DEFAULT_MAX_PAYLOAD_BYTES as u64;

/// Most bytes read of a ROS map `.yaml`: 1 MiB (map_server files are a few lines).
pub const MAX_YAML_BYTES: u64 = 1 << 20;

/// Reads a whole map file of at most [`MAX_MAP_FILE_BYTES`], naming it in the error.
pub(crate) fn read_file(path: &Path) -> Result<Vec<u8>, GridError> {
    read_file_limited(path, MAX_MAP_FILE_BYTES)
}

/// Reads a whole file of at most `limit` bytes: a regular file is refused from its size
/// before any read, anything else is read through a bound of `limit + 1` bytes.
///
/// # Errors
/// [`GridError::Io`] if it cannot be opened or read, [`GridError::Invalid`] (naming the
/// file and the limit) if it is longer than `limit`.
pub fn read_file_limited(path: &Path, limit: u64) -> Result<Vec<u8>, GridError> {
    let name = || path.display().to_string();
    let io = |source| GridError::Io { path: name(), source };
    let file = std::fs::File::open(path).map_err(io)?;
    let meta = file.metadata().map_err(io)?;
    if meta.is_file() && meta.len() > limit {
        return Err(GridError::Invalid(format!("{}: {} bytes, over the limit of {limit} bytes for this file", name(), meta.len())));
    }
    let hint = if meta.is_file() { meta.len() } else { 0 };
    let mut bytes = Vec::with_capacity(hint as usize);
    file.take(limit.saturating_add(1)).read_to_end(&mut bytes).map_err(io)?;
    if bytes.len() as u64 > limit {
        return Err(GridError::Invalid(format!("{}: more than the limit of {limit} bytes for this file (not a map file?)", name())));
    }
    Ok(bytes)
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
