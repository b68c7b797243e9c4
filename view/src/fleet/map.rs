//! Decoding a Map payload for the view: size checks under the view's limits, then every
//! occupancy value reduced to one [`cell`] class byte.
use crate::limits::{Reason, ViewLimits};
use nomopp_proto::msg::{Map, Point};
use nomopp_proto::validate::{self, Limits};
#[cfg(doc)]
use super::{Fleet, MapEntry};

/// Cell classes of [`MapEntry::cells`].
pub mod cell {
    /// 0..49.
    pub const FREE: u8 = 0;
    /// 50..100.
    pub const OCCUPIED: u8 = 1;
    /// -1.
    pub const UNKNOWN: u8 = 2;
}

/// A decoded map, ready to be stored by [`Fleet::put_map`] (decoding is done outside the
/// fleet's lock, see [`decode_map`]).
#[derive(Debug)]
pub struct DecodedMap {
    pub(super) width: u32,
    pub(super) height: u32,
    pub(super) resolution: f64,
    pub(super) origin: Point,
    pub(super) cells: Vec<u8>,
}

/// Decodes and checks a Map payload under `limits`.
///
/// # Errors
/// The refusal reason and a message.
pub fn decode_map(bytes: &[u8], limits: &ViewLimits) -> Result<DecodedMap, (Reason, String)> {
    if bytes.len() > limits.max_payload_bytes {
        return Err((Reason::PayloadTooLarge, format!("{} bytes", bytes.len())));
    }
    let map: Map = serde_json::from_slice(bytes).map_err(|e| (Reason::Malformed, e.to_string()))?;
    let cells = map.width as u64 * map.height as u64;
    if cells > limits.max_map_cells {
        return Err((Reason::MapTooLarge, format!("{cells} cells, over {}", limits.max_map_cells)));
    }
    let proto_limits = Limits { max_map_cells: limits.max_map_cells, max_payload_bytes: limits.max_payload_bytes, ..Limits::default() };
    validate::check_map(&map, &proto_limits).map_err(|e| (Reason::Malformed, e.message))?;
    let classes = map
        .data
        .iter()
        .map(|&v| match v {
            -1 => cell::UNKNOWN,
            v if v >= 50 => cell::OCCUPIED,
            _ => cell::FREE,
        })
        .collect();
    Ok(DecodedMap { width: map.width, height: map.height, resolution: map.resolution, origin: map.origin, cells: classes })
}
