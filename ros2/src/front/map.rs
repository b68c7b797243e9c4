//! The `/map` side: each sample checked, converted and installed on `{p}/maps/{map_id}`,
//! and the map installed last kept with its ROS frame.
use super::stats::refuse;
use super::{lock, Shared};
use crate::cdr;
use crate::convert;
use nomopp_proto::msg::Map;
use std::sync::atomic::Ordering;
use zenoh::bytes::ZBytes;

/// The map the front installed last, as the protocol holds it, with its ROS frame.
#[derive(Debug, Clone)]
pub(super) struct InstalledMap {
    pub(super) map: Map,
    pub(super) frame_id: String,
}

/// Converts and installs one `/map` sample.
pub(super) async fn install_map(shared: &Shared, publisher: &mut Option<nomopp_net::MapPublisher>, payload: &ZBytes) {
    let s = &shared.settings;
    if payload.len() > s.max_map_bytes {
        refuse(&shared.stats.refused_oversized, "map", &format!("a /map of {} bytes, limit {}", payload.len(), s.max_map_bytes));
        return;
    }
    let bytes = payload.to_bytes();
    let grid: cdr::OccupancyGrid = match cdr::decode(&bytes, s.max_map_bytes) {
        Ok(g) => g,
        Err(e) => return refuse(&shared.stats.refused_malformed, "map", &e),
    };
    let map = match convert::map_from_occupancy_grid(&grid, s.unknown) {
        Ok(m) => m,
        Err(e) => return refuse(&shared.stats.refused_malformed, "map", &e),
    };
    let frame_id = if grid.header.frame_id.0.is_empty() { "map".to_string() } else { grid.header.frame_id.0.clone() };
    let result = match publisher {
        Some(p) => p.put(&map).await,
        None => match nomopp_net::MapPublisher::declare(&shared.session, &s.prefix, &s.map_id, &map).await {
            Ok(p) => {
                *publisher = Some(p);
                Ok(())
            }
            Err(e) => Err(e),
        },
    };
    match result {
        Ok(()) => {
            shared.stats.maps_installed.fetch_add(1, Ordering::Relaxed);
            tracing::info!(map_id = %s.map_id, width = map.width, height = map.height, resolution = map.resolution, frame = %frame_id, "ROS map installed");
            *lock(&shared.map) = Some(InstalledMap { map, frame_id });
        }
        Err(e) => tracing::warn!(error = %e, "installing the ROS map failed"),
    }
}
