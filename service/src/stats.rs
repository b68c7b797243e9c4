//! Figures the service keeps about itself: the tracker's latencies (an update's arrival to
//! the end of its examination, and to the Replan it produced) and the triggers it did not
//! examine.

/// Latency figures of a tracker: from an update's arrival in the world to the end of its
/// examination, and, for updates that produced a Replan, to the Replan's publication; and
/// the triggers it did not examine.
#[derive(Debug, Default)]
pub struct TrackerStats {
    inner: std::sync::Mutex<StatsInner>,
}

#[derive(Debug, Default)]
struct StatsInner {
    examined_s: Vec<f32>,
    replanned_s: Vec<f32>,
    /// Triggers handled together with an identical one queued beside them.
    coalesced: u64,
    /// Triggers dropped on a full queue.
    dropped: u64,
}

/// Most samples kept of each kind (the oldest are dropped beyond it).
const MAX_SAMPLES: usize = 1 << 20;

impl TrackerStats {
    fn lock(&self) -> std::sync::MutexGuard<'_, StatsInner> {
        self.inner.lock().unwrap_or_else(|p| p.into_inner())
    }

    pub(crate) fn record(&self, seconds: f64, replanned: bool) {
        let mut s = self.lock();
        let v = if replanned { &mut s.replanned_s } else { &mut s.examined_s };
        if v.len() >= MAX_SAMPLES {
            v.clear();
        }
        v.push(seconds as f32);
    }

    pub(crate) fn count_coalesced(&self) {
        self.lock().coalesced += 1;
    }

    pub(crate) fn count_dropped(&self) -> u64 {
        let mut s = self.lock();
        s.dropped += 1;
        s.dropped
    }

    /// `(examined, replanned)` latencies in seconds recorded so far, and clears them.
    pub fn take(&self) -> (Vec<f32>, Vec<f32>) {
        let mut s = self.lock();
        (std::mem::take(&mut s.examined_s), std::mem::take(&mut s.replanned_s))
    }

    /// Triggers coalesced with an identical one already queued.
    pub fn coalesced(&self) -> u64 {
        self.lock().coalesced
    }

    /// Triggers dropped because the tracker's queue was full.
    pub fn dropped(&self) -> u64 {
        self.lock().dropped
    }
}

