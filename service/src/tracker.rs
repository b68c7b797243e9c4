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

/// The schedules waiting to go out, newest per map: the tracker's thread leaves each one
/// here and goes on, a thread of its own encodes and puts it. Encoding 40 robots'
/// itineraries and putting them took the tracker 0.5-1.2 ms ten times a second, in the
/// middle of the fleet's bursts of states (5% of its time at 40 robots, bench
/// `replan_latency`). A schedule not yet sent when a newer one of its map comes is replaced:
/// readers want the current one.
#[derive(Debug, Default)]
struct ScheduleOutbox {
    state: std::sync::Mutex<Outgoing>,
    ready: std::sync::Condvar,
}

/// What a [`ScheduleOutbox`] holds.
#[derive(Debug, Default)]
struct Outgoing {
    /// The newest unsent schedule of each map.
    waiting: std::collections::BTreeMap<String, Schedule>,
    /// No more come.
    closed: bool,
}

impl ScheduleOutbox {
    fn lock(&self) -> std::sync::MutexGuard<'_, Outgoing> {
        self.state.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    /// Leaves `schedule` to be sent, in place of an unsent one of its map.
    fn leave(&self, schedule: Schedule) {
        self.lock().waiting.insert(schedule.map_id.clone(), schedule);
        self.ready.notify_one();
    }

    /// No more schedules come: the sender sends what waits and ends.
    fn close(&self) {
        self.lock().closed = true;
        self.ready.notify_one();
    }

    /// The schedules waiting, once there is one; `None` once closed and empty.
    fn take(&self) -> Option<Vec<Schedule>> {
        let mut o = self.lock();
        loop {
            if !o.waiting.is_empty() {
                return Some(std::mem::take(&mut o.waiting).into_values().collect());
            }
            if o.closed {
                return None;
            }
            o = self.ready.wait(o).unwrap_or_else(std::sync::PoisonError::into_inner);
        }
    }
}

/// Runs a [`Tracker`] on a thread of its own, reading `world`. Each Replan it produces is
/// passed to `publish` (which puts it on zenoh) on that thread; each schedule to
/// `publish_schedule` on a second thread ([`ScheduleOutbox`]). The threads end when every
/// [`TrackerHandle`] is dropped.
///
/// # Errors
/// The OS refused to start a thread.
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
    let outbox = Arc::new(ScheduleOutbox::default());
    let sender = {
        let outbox = outbox.clone();
        std::thread::Builder::new().name("nomopp-schedule".into()).spawn(move || {
            while let Some(schedules) = outbox.take() {
                schedules.into_iter().for_each(&mut publish_schedule);
            }
        })?
    };
    let closer = outbox.clone();
    let publish_schedule = {
        let outbox = outbox.clone();
        move |s: Schedule| outbox.leave(s)
    };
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
        // The last schedules go out before the thread ends.
        outbox.close();
        if sender.join().is_err() {
            tracing::error!("the schedule's sender panicked");
        }
    });
    match thread {
        Ok(thread) => Ok((handle, thread)),
        Err(e) => {
            closer.close();
            Err(e)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn schedule(map_id: &str, stamp: f64) -> Schedule {
        Schedule { map_id: map_id.into(), instance: "i".into(), stamp, coordination: "reactive".into(), robots: Vec::new() }
    }

    #[test]
    fn the_outbox_keeps_the_newest_schedule_of_each_map_and_ends_when_closed() {
        let outbox = ScheduleOutbox::default();
        outbox.leave(schedule("a", 1.0));
        outbox.leave(schedule("b", 1.0));
        outbox.leave(schedule("a", 2.0));
        let sent: Vec<(String, f64)> = outbox.take().unwrap_or_default().into_iter().map(|s| (s.map_id, s.stamp)).collect();
        assert_eq!(sent, [("a".to_string(), 2.0), ("b".to_string(), 1.0)]);
        // What waits when it closes is still sent, then the sender ends.
        outbox.leave(schedule("a", 3.0));
        outbox.close();
        assert_eq!(outbox.take().map(|v| v.len()), Some(1));
        assert!(outbox.take().is_none());
    }

    #[test]
    fn a_sender_waiting_for_schedules_wakes_for_one() {
        let outbox = Arc::new(ScheduleOutbox::default());
        let sender = {
            let outbox = outbox.clone();
            std::thread::spawn(move || outbox.take().map(|v| v.len()))
        };
        outbox.leave(schedule("a", 1.0));
        assert_eq!(sender.join().ok().flatten(), Some(1));
    }
}
