//! The tracker's thread: local replanning (NO-MOPP's second level) runs on a thread of its
//! own, fed by the [`Inbox`] of [`Trigger`]s from the world, so the subscribers never wait
//! for it. The decisions are [`nomopp_planning::supervise::Tracker`]'s; this module owns the
//! thread, the latency figures and panic isolation.
use crate::inbox::{Inbox, Put, Taken};
use crate::stats::{Refusal, ServiceStats};
use crate::world::World;
use nomopp_planning::replan::ReplanParams;
use nomopp_planning::supervise::{Clock, SystemClock, Tracker, Trigger};
use nomopp_proto::msg::Replan;
use nomopp_proto::schedule::Schedule;
use std::sync::Arc;
use std::time::Duration;

/// The sending side of a running tracker: subscribers hand it triggers without waiting.
/// The tracker's thread ends when the last clone is dropped.
#[derive(Debug, Clone)]
pub struct TrackerHandle {
    inbox: Arc<Sender>,
    clock: SystemClock,
    stats: Arc<ServiceStats>,
}

/// Closes the inbox when the last [`TrackerHandle`] goes.
#[derive(Debug)]
struct Sender(Arc<Inbox>);

impl Drop for Sender {
    fn drop(&mut self) {
        self.0.close();
    }
}

impl TrackerHandle {
    /// Queues a trigger, stamped with the service clock for the latency figures. One that is
    /// already waiting stands for both (counted as coalesced): the tracker reads the newest
    /// state from the world. A full inbox (more distinct robots, obstacles and maps waiting
    /// than `Settings::tracker_queue`) refuses it, counted (refusal `tracker_queue_full`) and
    /// logged: the next update of the same robot or map triggers the same examination.
    pub fn notify(&self, trigger: Trigger) {
        match self.inbox.0.put(trigger, self.clock.now_s()) {
            Put::Queued => {}
            Put::Coalesced => self.stats.tracker.count_coalesced(),
            Put::Full(trigger) => {
                self.stats.tracker.count_dropped();
                self.stats.refusals.refuse(Refusal::TrackerQueueFull, &format!("{trigger:?}"), "the tracker's queue is full");
            }
        }
    }
}

/// Most knots of one robot's itinerary put in a published schedule.
const MAX_PUBLISHED_KNOTS: usize = 400;

/// Service seconds between two updates of the robots' summaries in the status.
const SUMMARY_EVERY_S: f64 = 0.1;

/// Runs a [`Tracker`] on a thread of its own, reading `world`. Each Replan it produces is
/// passed to `publish` (which puts it on zenoh). The thread ends when every
/// [`TrackerHandle`] is dropped.
///
/// # Errors
/// The OS refused to start the thread.
pub fn spawn(
    world: Arc<World>,
    params: ReplanParams,
    queue: usize,
    instance: String,
    mut publish: impl FnMut(Replan) + Send + 'static,
    mut publish_schedule: impl FnMut(Schedule) + Send + 'static,
) -> std::io::Result<(TrackerHandle, std::thread::JoinHandle<()>)> {
    let all = world.stats().clone();
    let inbox = Arc::new(Inbox::new(queue));
    let clock = SystemClock::new();
    let handle = TrackerHandle { inbox: Arc::new(Sender(inbox.clone())), clock, stats: all.clone() };
    let thread = std::thread::Builder::new().name("nomopp-tracker".into()).spawn(move || {
        let stats = &all.tracker;
        let mut tracker = Tracker::new(params, Arc::new(clock));
        let mut summarised_s = f64::NEG_INFINITY;
        let mut scheduled_s = f64::NEG_INFINITY;
        // A schedule held back by the rate limit: it goes out when the limit allows, even if
        // no trigger follows (else the last change of a quiet fleet would never be seen).
        let mut schedule_due = false;
        loop {
            // Block for the next triggers; with a schedule held back, only until the rate
            // limit lets it out. Blocking, not polling: an update is looked at the moment it
            // arrives (a 5 ms poll here held every update of a busy fleet for up to 5 ms).
            let wait = schedule_due.then(|| Duration::from_secs_f64((SUMMARY_EVERY_S - (clock.now_s() - scheduled_s)).clamp(0.0, SUMMARY_EVERY_S)));
            let batch = match inbox.take_all(wait) {
                Taken::Batch(batch) => batch,
                Taken::Closed => break,
                Taken::TimedOut => {
                    scheduled_s = clock.now_s();
                    schedule_due = false;
                    for map_id in tracker.schedule().maps() {
                        publish_schedule(tracker.schedule_message(&map_id, &instance, MAX_PUBLISHED_KNOTS));
                    }
                    continue;
                }
            };
            for (t, arrived_s) in &batch {
                let t_examine = clock.now_s();
                let mut replans = 0usize;
                // Each Replan is published the moment it is decided; its latency is taken then.
                let mut emit = |r: Replan| {
                    tracing::info!(robot_id = %r.robot_id, revision = r.revision, action = ?r.action, kind = %r.reason.kind, "replan");
                    publish(r);
                    stats.record(clock.now_s() - arrived_s, true);
                    replans += 1;
                };
                let handled = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                    tracker.handle_each(world.as_ref(), t, *arrived_s, &mut emit)
                }));
                if handled.is_err() {
                    tracing::error!(?t, "tracker panicked on a trigger; state reset");
                    tracker = Tracker::new(params, Arc::new(clock));
                }
                let took_s = clock.now_s() - t_examine;
                if took_s > 0.002 {
                    tracing::debug!(trigger = ?t, took_ms = took_s * 1e3, replans, "slow examination");
                }
                if replans == 0 {
                    stats.record(clock.now_s() - arrived_s, false);
                }
            }
            // What each robot is doing, for the status: whenever the queue runs dry, else at
            // most 10 times a second.
            if inbox.is_empty() || clock.now_s() - summarised_s >= SUMMARY_EVERY_S {
                summarised_s = clock.now_s();
                stats.set_robots(tracker.summaries());
            }
            // The schedule of each map, at most 10 times a second.
            if clock.now_s() - scheduled_s >= SUMMARY_EVERY_S {
                scheduled_s = clock.now_s();
                schedule_due = false;
                for map_id in tracker.schedule().maps() {
                    publish_schedule(tracker.schedule_message(&map_id, &instance, MAX_PUBLISHED_KNOTS));
                }
            } else {
                schedule_due = true;
            }
        }
    })?;
    Ok((handle, thread))
}
