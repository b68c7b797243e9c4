//! The tracker's inbox: the world changes waiting for the tracker, one entry per thing that
//! changed. A robot that reports ten states while the tracker is busy is examined once, on
//! its newest state (the world holds it), instead of ten times on states it has left; the
//! entry keeps the arrival of the oldest, so the latency figures count the whole wait. The
//! inbox holds at most one entry per robot, obstacle and map, and no more than its cap; the
//! caller counts what it refuses.
use indexmap::IndexMap;
use nomopp_planning::supervise::Trigger;
use std::sync::{Condvar, Mutex, MutexGuard};
use std::time::{Duration, Instant};

/// What became of a trigger put in the inbox.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Put {
    /// Queued, behind the ones before it.
    Queued,
    /// The same trigger was already waiting: it stands for both.
    Coalesced,
    /// The inbox is at its cap: refused, and handed back.
    Full(Trigger),
}

/// What [`Inbox::take_all`] found.
#[derive(Debug, PartialEq)]
pub enum Taken {
    /// Every waiting trigger with its (oldest) arrival, oldest first.
    Batch(Vec<(Trigger, f64)>),
    /// Nothing arrived within the wait.
    TimedOut,
    /// Closed, and nothing is left.
    Closed,
}

/// A set of waiting triggers in arrival order, with a condition variable for the tracker's
/// thread to block on.
#[derive(Debug)]
pub struct Inbox {
    state: Mutex<State>,
    ready: Condvar,
    cap: usize,
}

#[derive(Debug, Default)]
struct State {
    pending: IndexMap<Trigger, f64>,
    closed: bool,
}

impl Inbox {
    /// An empty inbox holding at most `cap` (at least 1) triggers.
    pub fn new(cap: usize) -> Self {
        Inbox { state: Mutex::new(State::default()), ready: Condvar::new(), cap: cap.max(1) }
    }

    fn lock(&self) -> MutexGuard<'_, State> {
        // A panic while holding this lock leaves the map whole (inserts and drains only).
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Puts `trigger`, which arrived at service time `arrived_s`.
    pub fn put(&self, trigger: Trigger, arrived_s: f64) -> Put {
        let mut s = self.lock();
        if s.pending.contains_key(&trigger) {
            return Put::Coalesced;
        }
        if s.pending.len() >= self.cap {
            return Put::Full(trigger);
        }
        s.pending.insert(trigger, arrived_s);
        drop(s);
        self.ready.notify_one();
        Put::Queued
    }

    /// Whether nothing waits.
    pub fn is_empty(&self) -> bool {
        self.lock().pending.is_empty()
    }

    /// No more triggers will come: [`Inbox::take_all`] returns what is left, then `Closed`.
    pub fn close(&self) {
        self.lock().closed = true;
        self.ready.notify_all();
    }

    /// Takes every waiting trigger, blocking until there is one, for at most `wait` (for
    /// ever without one).
    pub fn take_all(&self, wait: Option<Duration>) -> Taken {
        let deadline = wait.map(|w| Instant::now() + w);
        let mut s = self.lock();
        loop {
            if !s.pending.is_empty() {
                return Taken::Batch(s.pending.drain(..).collect());
            }
            if s.closed {
                return Taken::Closed;
            }
            s = match deadline {
                None => self.ready.wait(s).unwrap_or_else(|e| e.into_inner()),
                Some(d) => {
                    let now = Instant::now();
                    if now >= d {
                        return Taken::TimedOut;
                    }
                    self.ready.wait_timeout(s, d - now).unwrap_or_else(|e| e.into_inner()).0
                }
            };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    fn state(id: &str) -> Trigger {
        Trigger::RobotState(id.into())
    }

    #[test]
    fn a_busy_robot_waits_once_with_its_oldest_arrival_and_the_cap_holds() {
        let inbox = Inbox::new(3);
        assert_eq!(inbox.put(state("r1"), 1.0), Put::Queued);
        assert_eq!(inbox.put(state("r2"), 2.0), Put::Queued);
        assert_eq!(inbox.put(state("r1"), 3.0), Put::Coalesced);
        assert_eq!(inbox.put(Trigger::Plan("r1".into()), 4.0), Put::Queued);
        assert_eq!(inbox.put(state("r3"), 5.0), Put::Full(state("r3")));
        let batch = inbox.take_all(Some(Duration::ZERO));
        assert_eq!(batch, Taken::Batch(vec![(state("r1"), 1.0), (state("r2"), 2.0), (Trigger::Plan("r1".into()), 4.0)]));
        // Taken: the same robot queues again, and nothing else waits.
        assert_eq!(inbox.put(state("r1"), 6.0), Put::Queued);
        assert_eq!(inbox.take_all(Some(Duration::ZERO)), Taken::Batch(vec![(state("r1"), 6.0)]));
        assert_eq!(inbox.take_all(Some(Duration::from_millis(5))), Taken::TimedOut);
    }

    #[test]
    fn a_blocked_taker_wakes_on_a_put_and_ends_on_close_after_the_rest() {
        let inbox = Arc::new(Inbox::new(8));
        let taker = {
            let inbox = inbox.clone();
            std::thread::spawn(move || inbox.take_all(None))
        };
        inbox.put(state("r1"), 1.0);
        assert_eq!(taker.join().ok(), Some(Taken::Batch(vec![(state("r1"), 1.0)])));
        inbox.put(state("r2"), 2.0);
        inbox.close();
        assert_eq!(inbox.take_all(None), Taken::Batch(vec![(state("r2"), 2.0)]));
        assert_eq!(inbox.take_all(None), Taken::Closed);
    }
}
