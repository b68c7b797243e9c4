//! The zenoh side of the view: subscribers on the whole key space of a prefix feeding the
//! [`Fleet`], a late-joiner get for maps, a liveliness subscriber for planners and a
//! periodic get of their status.
//!
//! Nothing here blocks a zenoh thread: small messages (states, obstacles, Replans,
//! schedules) are parsed in the subscriber's callback and applied under a short lock; maps
//! go through a bounded queue to a decoder task (a full queue is a `decoder_busy` refusal).
use crate::fleet::{decode_map, Fleet};
use crate::limits::Reason;
use crate::ViewError;
use nomopp_proto::keys;
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Duration;
use tokio::sync::mpsc;
use tokio::task::JoinHandle;
use zenoh::bytes::ZBytes;
use zenoh::pubsub::Subscriber;
use zenoh::query::ConsolidationMode;
use zenoh::sample::{Sample, SampleKind};
use zenoh::Session;

/// The fleet behind its lock.
pub type SharedFleet = Arc<Mutex<Fleet>>;

/// Locks the fleet, carrying on after a panic elsewhere (the state stays usable).
pub fn lock(fleet: &SharedFleet) -> MutexGuard<'_, Fleet> {
    fleet.lock().unwrap_or_else(|p| p.into_inner())
}

/// How the view asks the network.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IngestSettings {
    /// How long the late-joiner get on `{p}/maps/*` waits for replies.
    pub map_fetch_timeout: Duration,
    /// Seconds between two gets on `{p}/status/*`.
    pub status_every: Duration,
}

impl Default for IngestSettings {
    fn default() -> Self {
        IngestSettings { map_fetch_timeout: Duration::from_secs(2), status_every: Duration::from_secs(1) }
    }
}

/// The running subscribers and tasks; dropping it undeclares them and stops the tasks.
pub struct Ingest {
    _subscribers: Vec<Subscriber<()>>,
    tasks: Vec<JoinHandle<()>>,
}

impl Drop for Ingest {
    fn drop(&mut self) {
        for t in &self.tasks {
            t.abort();
        }
    }
}

/// Maps waiting for the decoder.
const MAP_QUEUE: usize = 4;

type MapMsg = (String, SampleKind, ZBytes);

fn map_id_of<'k>(key: &'k str, prefix: &str) -> Option<&'k str> {
    keys::chunk_after(key, prefix, "maps")
}

fn robot_of<'k>(key: &'k str, prefix: &str, leaf: &str) -> Option<&'k str> {
    let rest = key.strip_prefix(prefix)?.strip_prefix("/robots/")?;
    let (id, tail) = rest.split_once('/')?;
    (tail == leaf).then_some(id)
}

fn planner_of<'k>(key: &'k str, prefix: &str) -> Option<&'k str> {
    key.strip_prefix(prefix)?.strip_prefix("/alive/planner/")
}

fn on_sample(fleet: &SharedFleet, prefix: &str, sample: &Sample, section: Section) {
    let key = sample.key_expr().as_str();
    let bytes = sample.payload().to_bytes();
    let mut f = lock(fleet);
    let put = sample.kind() == SampleKind::Put;
    match section {
        Section::Obstacle => match keys::parse_obstacle(key, prefix) {
            Some((m, o)) if put => f.put_obstacle(m, o, key, &bytes),
            Some((m, o)) => f.delete_obstacle(m, o),
            None => f.refuse(Reason::BadKey, key, "not an obstacle key"),
        },
        Section::State => match robot_of(key, prefix, "state") {
            Some(r) if put => f.put_robot_state(r, key, &bytes),
            Some(_) => {}
            None => f.refuse(Reason::BadKey, key, "not a robot state key"),
        },
        Section::Replan => match robot_of(key, prefix, "replan") {
            Some(r) if put => f.put_replan(r, key, &bytes),
            Some(_) => {}
            None => f.refuse(Reason::BadKey, key, "not a replan key"),
        },
        Section::Schedule => match keys::chunk_after(key, prefix, "schedule") {
            Some(m) if put => f.put_schedule(m, key, &bytes),
            Some(_) => {}
            None => f.refuse(Reason::BadKey, key, "not a schedule key"),
        },
    }
}

#[derive(Clone, Copy)]
enum Section {
    Obstacle,
    State,
    Replan,
    Schedule,
}

async fn fetch_maps(session: &Session, key: &str, timeout: Duration, to: &mpsc::Sender<MapMsg>) {
    let replies = match session.get(key).consolidation(ConsolidationMode::None).timeout(timeout).await {
        Ok(r) => r,
        Err(e) => return tracing::warn!(key, error = %e, "view: map get failed"),
    };
    while let Ok(reply) = replies.recv_async().await {
        if let Ok(sample) = reply.result() {
            let msg = (sample.key_expr().as_str().to_string(), SampleKind::Put, sample.payload().clone());
            if to.send(msg).await.is_err() {
                return;
            }
        }
    }
}

fn zerr(what: &'static str) -> impl FnOnce(zenoh::Error) -> ViewError {
    move |e| ViewError::Zenoh { what, message: e.to_string() }
}

impl Ingest {
    /// Declares every subscriber on `session` and starts the map decoder, the late-joiner
    /// get and the status poll.
    ///
    /// # Errors
    /// [`ViewError::Zenoh`] when a declaration fails.
    pub async fn start(session: &Session, fleet: SharedFleet, settings: IngestSettings) -> Result<Ingest, ViewError> {
        let prefix = lock(&fleet).prefix().to_string();
        let limits = *lock(&fleet).limits();
        let mut subscribers = Vec::new();
        let mut tasks = Vec::new();

        let (map_tx, mut map_rx) = mpsc::channel::<MapMsg>(MAP_QUEUE);
        let decoder_fleet = fleet.clone();
        let decoder_prefix = prefix.clone();
        tasks.push(tokio::spawn(async move {
            while let Some((key, kind, payload)) = map_rx.recv().await {
                let Some(id) = map_id_of(&key, &decoder_prefix).map(str::to_string) else {
                    lock(&decoder_fleet).refuse(Reason::BadKey, &key, "not a map key");
                    continue;
                };
                if kind == SampleKind::Delete {
                    lock(&decoder_fleet).delete_map(&id);
                    continue;
                }
                let decoded = tokio::task::spawn_blocking(move || decode_map(&payload.to_bytes(), &limits)).await;
                let mut f = lock(&decoder_fleet);
                match decoded {
                    Ok(Ok(map)) => f.put_map(&id, &key, map),
                    Ok(Err((reason, detail))) => f.refuse(reason, &key, &detail),
                    Err(e) => f.refuse(Reason::Malformed, &key, &format!("decoder failed: {e}")),
                }
            }
        }));

        let (tx, busy_fleet) = (map_tx.clone(), fleet.clone());
        subscribers.push(
            session
                .declare_subscriber(keys::maps_all(&prefix))
                .callback(move |s: Sample| {
                    let key = s.key_expr().as_str().to_string();
                    if tx.try_send((key.clone(), s.kind(), s.payload().clone())).is_err() {
                        lock(&busy_fleet).refuse(Reason::DecoderBusy, &key, "map queue full");
                    }
                })
                .await
                .map_err(zerr("declare map subscriber"))?,
        );
        for (key, section) in [
            (keys::obstacles_all(&prefix), Section::Obstacle),
            (keys::robot_states_all(&prefix), Section::State),
            (format!("{prefix}/robots/*/replan"), Section::Replan),
            (format!("{prefix}/schedule/*"), Section::Schedule),
        ] {
            let (f, p) = (fleet.clone(), prefix.clone());
            subscribers.push(
                session
                    .declare_subscriber(key)
                    .callback(move |s: Sample| on_sample(&f, &p, &s, section))
                    .await
                    .map_err(zerr("declare subscriber"))?,
            );
        }
        let (f, p) = (fleet.clone(), prefix.clone());
        subscribers.push(
            session
                .liveliness()
                .declare_subscriber(keys::alive_planner_all(&prefix))
                .history(true)
                .callback(move |s: Sample| {
                    let key = s.key_expr().as_str();
                    match planner_of(key, &p) {
                        Some(instance) => lock(&f).planner_alive(instance, key, s.kind() == SampleKind::Put),
                        None => lock(&f).refuse(Reason::BadKey, key, "not a liveliness key"),
                    }
                })
                .await
                .map_err(zerr("declare liveliness subscriber"))?,
        );

        // Late joiners: every map publisher answers a get on its key with its latest map. Ask
        // for every map at start, then for each map a robot or an obstacle names that the
        // view does not hold (once per fetch timeout each).
        let (s, p, f) = (session.clone(), prefix.clone(), fleet.clone());
        tasks.push(tokio::spawn(async move {
            fetch_maps(&s, &keys::maps_all(&p), settings.map_fetch_timeout, &map_tx).await;
            let mut tick = tokio::time::interval(Duration::from_millis(250));
            loop {
                tick.tick().await;
                let wanted = lock(&f).maps_to_fetch(settings.map_fetch_timeout);
                for id in wanted {
                    fetch_maps(&s, &keys::map(&p, &id), settings.map_fetch_timeout, &map_tx).await;
                }
                if map_tx.is_closed() {
                    return;
                }
            }
        }));

        let (s, f) = (session.clone(), fleet.clone());
        tasks.push(tokio::spawn(async move {
            let key = keys::status_all(&prefix);
            let mut tick = tokio::time::interval(settings.status_every);
            tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
            loop {
                tick.tick().await;
                lock(&f).prune();
                let replies = match s.get(&key).timeout(settings.status_every).await {
                    Ok(r) => r,
                    Err(e) => {
                        tracing::debug!(error = %e, "view: status get failed");
                        continue;
                    }
                };
                while let Ok(reply) = replies.recv_async().await {
                    if let Ok(sample) = reply.result() {
                        lock(&f).put_status(sample.key_expr().as_str(), &sample.payload().to_bytes());
                    }
                }
            }
        }));
        Ok(Ingest { _subscribers: subscribers, tasks })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_parse() {
        assert_eq!(robot_of("p/q/robots/r1/state", "p/q", "state"), Some("r1"));
        assert_eq!(robot_of("p/robots/r1/replan", "p", "state"), None);
        assert_eq!(map_id_of("p/maps/m1", "p"), Some("m1"));
        assert_eq!(planner_of("p/alive/planner/i1", "p"), Some("i1"));
    }
}
