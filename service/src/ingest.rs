//! From the network into the [`World`]: the three subscriptions (maps, obstacles, robot
//! states) and the late-joiner fetch of maps from their publishers' queryables.
//!
//! Every payload is decoded and checked by `nomopp_proto::validate` under the service's
//! [`Limits`](nomopp_proto::validate::Limits). A payload that fails is counted and logged
//! (`warn`, with the key and the reason, rate-limited: [`crate::stats::Refusals`]) and
//! dropped; the state from before stays. A delete on a map, an obstacle or a robot's state
//! key removes it (a robot with its tracked plan). Map payloads are
//! decoded and their distance fields built on blocking threads, at most
//! [`Settings::map_builders`] at once; the subscriber waits for a free builder, so a flood
//! of maps pushes back through zenoh's bounded channel instead of queueing without end.
use super::settings::Settings;
use super::stats::Refusal;
use super::world::{Arrival, Installed, MapVersion, World};
use nomopp_planning::grid::OccupancyGrid;
use nomopp_proto::keys;
use nomopp_proto::validate;
use std::collections::HashMap;
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::{watch, Semaphore};
use zenoh::query::ConsolidationMode;
use zenoh::sample::{Sample, SampleKind};
use zenoh::Session;

/// Shared by the map subscriber, the start-up fetch and the fetch on a missing map.
#[derive(Debug, Clone)]
pub(crate) struct MapLoader {
    pub(crate) world: Arc<World>,
    pub(crate) settings: Arc<Settings>,
    pub(crate) builders: Arc<Semaphore>,
    /// One fetch at a time per missing map id: the requests that find the map missing
    /// while one fetch for it runs wait for that one instead of fetching it again.
    missing: Arc<std::sync::Mutex<HashMap<String, Arc<tokio::sync::Mutex<()>>>>>,
}

impl MapLoader {
    pub(crate) fn new(world: Arc<World>, settings: Arc<Settings>) -> Self {
        let builders = Arc::new(Semaphore::new(settings.map_builders.max(1)));
        MapLoader { world, settings, builders, missing: Arc::default() }
    }

    /// Decodes, checks and installs one map payload; returns whether it was installed.
    pub(crate) async fn load(&self, map_id: &str, bytes: Vec<u8>) -> bool {
        let key = keys::map(&self.settings.prefix, map_id);
        let refusals = &self.world.stats().refusals;
        let ticket = match self.world.map_arriving(map_id) {
            Ok(t) => t,
            Err(e) => {
                refusals.refuse(e.reason(), &key, &e.to_string());
                return false;
            }
        };
        let installed = match self.builders.clone().acquire_owned().await {
            Ok(permit) => {
                let limits = *self.world.limits();
                let world = self.world.clone();
                let (id, seq) = (map_id.to_string(), ticket.seq);
                let same = ticket.clone();
                let job = tokio::task::spawn_blocking(move || {
                    let _permit = permit;
                    let map = validate::decode_map(&bytes, &limits).map_err(|e| e.message)?;
                    drop(bytes);
                    let grid = OccupancyGrid::from_map(&map).map_err(|e| e.to_string())?;
                    drop(map);
                    // The same grid again: no distance field to build, no version to make.
                    if world.map_unchanged(&same, &grid) {
                        return Ok::<_, String>(None);
                    }
                    Ok(Some(MapVersion::build(id, seq, grid)))
                });
                match job.await {
                    Ok(Ok(Some(v))) => self.world.map_built(&ticket, Some(v)),
                    Ok(Ok(None)) => Ok(Installed::Same),
                    Ok(Err(reason)) => {
                        refusals.refuse(Refusal::Invalid, &key, &format!("{reason} (the last good version is kept)"));
                        self.world.map_built(&ticket, None)
                    }
                    Err(e) => {
                        tracing::error!(map_id, error = %e, "map build failed");
                        self.world.map_built(&ticket, None)
                    }
                }
            }
            Err(_) => self.world.map_built(&ticket, None),
        };
        match installed {
            Ok(Installed::New) => {
                tracing::info!(map_id, version = ticket.seq, "map installed");
                true
            }
            Ok(Installed::Same) => {
                tracing::info!(map_id, version = ?self.world.map_version(map_id), "map unchanged: the installed version is kept");
                true
            }
            Ok(Installed::Nothing) => false,
            Err(e) => {
                refusals.refuse(e.reason(), &key, &format!("version {}: {e}", ticket.seq));
                false
            }
        }
    }

    /// Fetches a map a request found missing from its publisher, unless it arrived
    /// meanwhile. Concurrent calls for one id make one fetch: a fleet's first plan requests
    /// all come before its map (the map is large, the requests small), and each fetching
    /// and building it again put every plan behind forty builds of its distance field.
    pub(crate) async fn fetch_missing(&self, session: &Session, map_id: &str) {
        let lock = self.missing.lock().unwrap_or_else(|p| p.into_inner()).entry(map_id.to_string()).or_default().clone();
        {
            let _one = lock.lock().await;
            if self.world.map(map_id).is_none() {
                self.fetch(session, &keys::map(&self.settings.prefix, map_id)).await;
            }
        }
        // The last one out removes the entry, so junk ids leave nothing behind.
        let mut locks = self.missing.lock().unwrap_or_else(|p| p.into_inner());
        if Arc::strong_count(&lock) == 2 {
            locks.remove(map_id);
        }
    }

    /// Asks the maps' publishers for their latest Map (`get` on `selector`, e.g. `{p}/maps/*`
    /// or one map's key) and loads what comes back. Returns how many were installed.
    ///
    /// A get that matches no queryable ends at once with no reply, so this costs nothing when
    /// no publisher is there.
    pub(crate) async fn fetch(&self, session: &Session, selector: &str) -> usize {
        let replies = match session
            .get(selector)
            .consolidation(ConsolidationMode::None)
            .timeout(self.settings.map_fetch_timeout)
            .await
        {
            Ok(r) => r,
            Err(e) => {
                tracing::warn!(selector, error = %e, "map fetch failed");
                return 0;
            }
        };
        let mut installed = 0;
        // The get's own timeout ends the stream; the outer one only guards against a bug.
        let deadline = tokio::time::Instant::now() + self.settings.map_fetch_timeout + Duration::from_secs(1);
        while let Ok(Ok(reply)) = tokio::time::timeout_at(deadline, replies.recv_async()).await {
            match reply.into_result() {
                Ok(sample) => {
                    let key = sample.key_expr().as_str().to_string();
                    match map_id_of(&key, &self.settings.prefix) {
                        Some(id) if payload_fits(&self.world, &sample) => {
                            if self.load(&id, sample.payload().to_bytes().into_owned()).await {
                                installed += 1;
                            }
                        }
                        Some(_) => {}
                        None => self.world.stats().refusals.refuse(Refusal::BadKey, &key, "a map reply on a key that is not {p}/maps/{id}"),
                    }
                }
                Err(e) => {
                    tracing::warn!(selector, error = %String::from_utf8_lossy(&e.payload().to_bytes()), "map publisher replied with an error")
                }
            }
        }
        installed
    }
}

/// A subscriber with zenoh's default bounded FIFO handler.
pub(crate) type Sub = zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<Sample>>;

fn map_id_of(key: &str, prefix: &str) -> Option<String> {
    let rest = key.strip_prefix(prefix)?.strip_prefix("/maps/")?;
    keys::valid_id(rest).then(|| rest.to_string())
}

/// Whether a sample's payload is within `--max-payload-bytes` (a larger one is refused).
fn payload_fits(world: &World, sample: &Sample) -> bool {
    let (n, max) = (sample.payload().len(), world.limits().max_payload_bytes);
    if n > max {
        world.stats().refusals.refuse(Refusal::Oversized, sample.key_expr().as_str(), &format!("{n} bytes, over the limit of {max}"));
        return false;
    }
    true
}

/// Serves the `{p}/maps/*` subscription until `stop` fires.
pub(crate) async fn maps_task(sub: Sub, loader: MapLoader, mut stop: watch::Receiver<bool>) -> zenoh::Result<()> {
    let prefix = loader.settings.prefix.clone();
    loop {
        tokio::select! {
            _ = stop.changed() => break,
            s = sub.recv_async() => {
                let Ok(sample) = s else { break };
                let key = sample.key_expr().as_str().to_string();
                let Some(map_id) = map_id_of(&key, &prefix) else {
                    loader.world.stats().refusals.refuse(Refusal::BadKey, &key, "the map id is not a valid key chunk");
                    continue;
                };
                match sample.kind() {
                    SampleKind::Delete => {
                        if loader.world.remove_map(&map_id) {
                            tracing::info!(map_id, "map deleted");
                        }
                    }
                    SampleKind::Put => {
                        if payload_fits(&loader.world, &sample) {
                            let bytes = sample.payload().to_bytes().into_owned();
                            drop(sample);
                            loader.load(&map_id, bytes).await;
                        }
                    }
                }
            }
        }
    }
    sub.undeclare().await
}

/// Serves the `{p}/obstacles/*/*` subscription until `stop` fires.
pub(crate) async fn obstacles_task(
    sub: Sub,
    world: Arc<World>,
    prefix: String,
    mut stop: watch::Receiver<bool>,
) -> zenoh::Result<()> {
    loop {
        tokio::select! {
            _ = stop.changed() => break,
            s = sub.recv_async() => {
                let Ok(sample) = s else { break };
                let key = sample.key_expr().as_str();
                let Some((map_id, obstacle_id)) = keys::parse_obstacle(key, &prefix)
                    .filter(|(m, o)| keys::valid_id(m) && keys::valid_id(o)) else {
                    world.stats().refusals.refuse(Refusal::BadKey, key, "not {p}/obstacles/{map_id}/{obstacle_id} with valid ids");
                    continue;
                };
                match sample.kind() {
                    SampleKind::Delete => {
                        world.remove_obstacle(map_id, obstacle_id);
                    }
                    SampleKind::Put => {
                        if !payload_fits(&world, &sample) {
                            continue;
                        }
                        match validate::decode_obstacle(&sample.payload().to_bytes(), world.limits()) {
                            Ok(o) => {
                                if let Err(e) = world.put_obstacle(map_id, obstacle_id, o) {
                                    world.stats().refusals.refuse(e.reason(), key, &e.to_string());
                                }
                            }
                            Err(e) => world.stats().refusals.refuse(Refusal::Invalid, key, &e.message),
                        }
                    }
                }
            }
        }
    }
    sub.undeclare().await
}

/// Serves the `{p}/robots/*/state` subscription until `stop` fires. A shard
/// ([`Settings::maps`]) keeps only the states on maps it serves.
pub(crate) async fn robots_task(
    sub: Sub,
    world: Arc<World>,
    settings: Arc<Settings>,
    mut stop: watch::Receiver<bool>,
) -> zenoh::Result<()> {
    let prefix = settings.prefix.as_str();
    loop {
        tokio::select! {
            _ = stop.changed() => break,
            s = sub.recv_async() => {
                let Ok(sample) = s else { break };
                let key = sample.key_expr().as_str();
                let Some(robot_id) = keys::chunk_after(key, prefix, "robots").filter(|r| keys::valid_id(r)) else {
                    world.stats().refusals.refuse(Refusal::BadKey, key, "the robot id is not a valid key chunk");
                    continue;
                };
                if sample.kind() == SampleKind::Delete {
                    if world.remove_robot(robot_id) {
                        tracing::info!(robot_id, "robot deleted: state and tracked plan forgotten");
                    }
                    continue;
                }
                if !payload_fits(&world, &sample) {
                    continue;
                }
                match validate::decode_robot_state(&sample.payload().to_bytes(), world.limits()) {
                    Ok(state) if !settings.serves(&state.map_id) => {
                        // Every shard sees every robot's states (no map id in the key); the
                        // ones on other shards' maps are counted, not logged one by one.
                        world.stats().refusals.refuse(Refusal::NotServed, key, &format!("map {} is served by another shard", state.map_id));
                    }
                    Ok(state) => match world.put_robot_state(robot_id, state) {
                        Ok(Arrival::NewSession) => tracing::info!(robot_id, "a new session of the robot: what was held of it is replaced"),
                        Ok(_) => {}
                        Err(e) => world.stats().refusals.refuse(e.reason(), key, &e.to_string()),
                    },
                    Err(e) => world.stats().refusals.refuse(Refusal::Invalid, key, &e.message),
                }
            }
        }
    }
    sub.undeclare().await
}

#[cfg(test)]
mod tests {
    #[test]
    fn map_ids_come_from_the_last_chunk() {
        assert_eq!(super::map_id_of("nomopp/maps/m1", "nomopp").as_deref(), Some("m1"));
        assert_eq!(super::map_id_of("nomopp/maps/a/b", "nomopp"), None);
        assert_eq!(super::map_id_of("x/maps/m1", "nomopp"), None);
    }
}
