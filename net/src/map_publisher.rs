//! The publisher side of the late-joiner design: put a map on `{p}/maps/{id}` *and* answer
//! gets on that key with the latest one, so a planner that starts (or reconnects) after the
//! put still obtains it.
//!
//! A zenoh put reaches only the subscribers that exist when it is sent. Every map publisher
//! therefore declares a queryable beside it (`complete(true)`) that replies with its latest
//! Map. The planner service does a `get` on `{p}/maps/*` at start-up and a `get` on one map's
//! key when a request names a map it does not hold. This needs nothing beyond stable zenoh;
//! see docs/protocol.md for why it was chosen over zenoh-ext's `AdvancedPublisher`.
//!
//! ```no_run
//! # async fn demo(session: zenoh::Session, map: nomopp_proto::msg::Map) -> zenoh::Result<()> {
//! use nomopp_net::MapPublisher;
//! let publisher = MapPublisher::declare(&session, "nomopp", "warehouse", &map).await?;
//! // ... later, a new version: put to every subscriber, and the queryable answers with it.
//! publisher.put(&map).await?;
//! // Withdraw the map: a delete on its key, and the queryable goes away.
//! publisher.delete().await?;
//! # Ok(()) }
//! ```
use nomopp_proto::keys;
use nomopp_proto::msg::Map;
use std::sync::{Arc, Mutex};
use zenoh::bytes::{Encoding, ZBytes};
use zenoh::qos::CongestionControl;
use zenoh::query::Queryable;
use zenoh::{Session, Wait};

/// One map's publisher: put plus a queryable answering with the latest version.
#[derive(Debug)]
pub struct MapPublisher {
    session: Session,
    key: String,
    latest: Arc<Mutex<ZBytes>>,
    queryable: Queryable<()>,
}

impl MapPublisher {
    /// Declares the queryable on `{prefix}/maps/{map_id}` and puts `map` there.
    ///
    /// # Errors
    /// A zenoh error from declaring or putting, or an invalid `map_id`.
    pub async fn declare(session: &Session, prefix: &str, map_id: &str, map: &Map) -> zenoh::Result<Self> {
        let bytes = serde_json::to_vec(map)?;
        Self::declare_raw(session, prefix, map_id, bytes).await
    }

    /// Like [`MapPublisher::declare`] with an already serialised Map (the bytes are sent as
    /// they are, which also lets tests publish malformed maps).
    ///
    /// # Errors
    /// A zenoh error from declaring or putting, or an invalid `map_id`.
    pub async fn declare_raw(session: &Session, prefix: &str, map_id: &str, bytes: Vec<u8>) -> zenoh::Result<Self> {
        if !keys::valid_id(map_id) {
            return Err(format!("map id {map_id:?} is not a valid key chunk").into());
        }
        let key = keys::map(prefix, map_id);
        let latest = Arc::new(Mutex::new(ZBytes::from(bytes)));
        let answer = latest.clone();
        let reply_key = key.clone();
        let queryable = session
            .declare_queryable(&key)
            .complete(true)
            .callback(move |query| {
                // ZBytes clones share the buffer; the lock is held for a pointer copy only.
                let payload = answer.lock().unwrap_or_else(|p| p.into_inner()).clone();
                if let Err(e) = query.reply(&reply_key, payload).encoding(Encoding::APPLICATION_JSON).wait() {
                    tracing::warn!(key = %reply_key, error = %e, "map reply failed");
                }
            })
            .await?;
        let publisher = MapPublisher { session: session.clone(), key, latest, queryable };
        publisher.put_current().await?;
        Ok(publisher)
    }

    /// The key, `{prefix}/maps/{map_id}`.
    pub fn key(&self) -> &str {
        &self.key
    }

    async fn put_current(&self) -> zenoh::Result<()> {
        let payload = self.latest.lock().unwrap_or_else(|p| p.into_inner()).clone();
        // A map is state, and big: it is fragmented, and under the default congestion
        // control for puts (drop) a busy link may lose a fragment and so the whole map.
        self.session
            .put(&self.key, payload)
            .encoding(Encoding::APPLICATION_JSON)
            .congestion_control(CongestionControl::Block)
            .await
    }

    /// Publishes a new version: it becomes what the queryable answers, then it is put.
    ///
    /// # Errors
    /// A zenoh error from the put.
    pub async fn put(&self, map: &Map) -> zenoh::Result<()> {
        self.put_raw(serde_json::to_vec(map)?).await
    }

    /// [`MapPublisher::put`] with already serialised bytes.
    ///
    /// # Errors
    /// A zenoh error from the put.
    pub async fn put_raw(&self, bytes: Vec<u8>) -> zenoh::Result<()> {
        *self.latest.lock().unwrap_or_else(|p| p.into_inner()) = ZBytes::from(bytes);
        self.put_current().await
    }

    /// Withdraws the map: undeclares the queryable, then deletes the key.
    ///
    /// # Errors
    /// A zenoh error from either step.
    pub async fn delete(self) -> zenoh::Result<()> {
        let MapPublisher { session, key, queryable, .. } = self;
        queryable.undeclare().await?;
        session.delete(&key).await
    }

    /// Stops answering gets (the map stays where subscribers have it).
    ///
    /// # Errors
    /// A zenoh error from undeclaring.
    pub async fn undeclare(self) -> zenoh::Result<()> {
        self.queryable.undeclare().await
    }
}
