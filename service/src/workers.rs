//! The bounded planning pool: admission, a fixed number of running plans, cancellation and
//! draining on shutdown.
//!
//! Two semaphores: `admission` has `workers + queue_depth` permits and is taken with
//! `try_acquire` the moment a query arrives, so a full service answers `overloaded` at once
//! instead of letting queries pile up; `running` has `workers` permits and is awaited (off
//! nothing: a waiting query costs a parked task, no thread) before the plan goes to
//! `spawn_blocking`. At most `workers` plans therefore run at once, each on a blocking
//! thread, never on the async executor.
//!
//! Each admitted plan also holds a clone of an `mpsc::Sender<()>` (mini-redis's shutdown
//! trick): once the pool's own sender is dropped, `recv()` returns `None` exactly when the
//! last plan in flight has finished.
//!
//! Shutdown is bounded ([`Pool::drain`]): after the grace period the plans' budgets are
//! cancelled; a plan whose thread still has not returned a moment later is abandoned: its
//! [`Admitted::run`] returns [`JobError::Abandoned`] (answered `timeout`) and the thread is
//! left to the process's exit instead of holding it.
//!
//! Plans run below the tracker's priority ([`PLAN_NICE`]): a search can wait, a Replan that
//! keeps two robots apart cannot.
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::{mpsc, Notify, OwnedSemaphorePermit, Semaphore};

/// How long cancelled plans get to return before they are abandoned.
pub const CANCEL_WAIT: Duration = Duration::from_secs(1);

/// Set once a drain gives up on the plans still running.
#[derive(Debug, Default)]
struct Abandon {
    set: AtomicBool,
    notify: Notify,
}

impl Abandon {
    fn trigger(&self) {
        self.set.store(true, Ordering::SeqCst);
        self.notify.notify_waiters();
    }

    async fn wait(&self) {
        loop {
            let notified = self.notify.notified();
            tokio::pin!(notified);
            notified.as_mut().enable();
            if self.set.load(Ordering::SeqCst) {
                return;
            }
            notified.await;
        }
    }
}

/// Nice value the threads that run plans take (Linux), so that on a loaded machine the
/// tracker's decisions, which keep robots apart, get the CPU before a search does: with 40
/// robots on two cores, the searches of robots re-planning in a jam took more of the CPU
/// than the tracker got, and its Replans landed up to seconds of world time late. Not 10:
/// at nice 10 (a tenth of the CPU against busy normal threads) plans of two such
/// simulators run side by side waited past the simulator's 15 s query timeout by the
/// hundred.
pub const PLAN_NICE: i32 = 5;

/// Lowers the calling thread's priority to [`PLAN_NICE`], once per thread (a blocking thread
/// is reused; it stays lowered, which suits the background work that shares it). On Linux
/// the nice value is the thread's own. Elsewhere, and where the call fails, nothing changes
/// (logged once per thread).
fn yield_to_tracker() {
    thread_local! {
        static LOWERED: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
    }
    if LOWERED.with(|l| l.replace(true)) {
        return;
    }
    #[cfg(target_os = "linux")]
    {
        // A thread already nicer (the process started under `nice`) is left as it is.
        // SAFETY: gettid, getpriority and setpriority take plain integers and touch no
        // memory of ours.
        let ok = unsafe {
            let tid = libc::syscall(libc::SYS_gettid) as libc::id_t;
            libc::getpriority(libc::PRIO_PROCESS, tid) >= PLAN_NICE || libc::setpriority(libc::PRIO_PROCESS, tid, PLAN_NICE) == 0
        };
        if !ok {
            tracing::warn!(nice = PLAN_NICE, error = %std::io::Error::last_os_error(), "could not lower a planning thread's priority");
        }
    }
}

/// The pool. See the module docs.
#[derive(Debug)]
pub struct Pool {
    workers: usize,
    capacity: usize,
    admission: Arc<Semaphore>,
    running: Arc<Semaphore>,
    cancel: Arc<AtomicBool>,
    abandon: Arc<Abandon>,
    done_tx: Option<mpsc::Sender<()>>,
    done_rx: mpsc::Receiver<()>,
}

/// How full a [`Pool`] is: cheap to clone, read at any time.
#[derive(Debug, Clone)]
pub struct PoolGauge {
    admission: Arc<Semaphore>,
    running: Arc<Semaphore>,
    capacity: usize,
    workers: usize,
}

impl PoolGauge {
    /// Plans running now.
    pub fn running(&self) -> usize {
        self.workers.saturating_sub(self.running.available_permits())
    }

    /// Plans admitted and waiting for a worker.
    pub fn queued(&self) -> usize {
        self.capacity.saturating_sub(self.admission.available_permits()).saturating_sub(self.running())
    }
}

/// A plan admitted to the pool; dropping it frees its admission slot.
#[derive(Debug)]
pub struct Admitted {
    _admission: OwnedSemaphorePermit,
    running: Arc<Semaphore>,
    cancel: Arc<AtomicBool>,
    abandon: Arc<Abandon>,
    _done: mpsc::Sender<()>,
}

/// Why a job did not return a value.
#[derive(Debug, thiserror::Error)]
pub enum JobError {
    /// The job panicked (the panic was caught; the service goes on).
    #[error("worker panicked: {0}")]
    Panicked(String),
    /// The pool was closed or the runtime is shutting down.
    #[error("worker pool closed")]
    Closed,
    /// Shutdown gave up waiting: the job was cancelled after the grace period and had not
    /// returned [`CANCEL_WAIT`] later (its thread is left behind).
    #[error("abandoned at shutdown: still running after the grace period and its cancellation")]
    Abandoned,
}

impl Pool {
    /// A pool running `workers` jobs at once with `queue_depth` more waiting.
    pub fn new(workers: usize, queue_depth: usize) -> Self {
        let workers = workers.max(1);
        let (done_tx, done_rx) = mpsc::channel(1);
        Pool {
            workers,
            capacity: workers + queue_depth,
            admission: Arc::new(Semaphore::new(workers + queue_depth)),
            running: Arc::new(Semaphore::new(workers)),
            cancel: Arc::new(AtomicBool::new(false)),
            abandon: Arc::new(Abandon::default()),
            done_tx: Some(done_tx),
            done_rx,
        }
    }

    /// Admits one job, or `None` when `workers + queue_depth` are admitted already (or the
    /// pool is draining).
    pub fn try_admit(&self) -> Option<Admitted> {
        let done = self.done_tx.clone()?;
        let permit = self.admission.clone().try_acquire_owned().ok()?;
        Some(Admitted {
            _admission: permit,
            running: self.running.clone(),
            cancel: self.cancel.clone(),
            abandon: self.abandon.clone(),
            _done: done,
        })
    }

    /// Jobs admitted now (running or waiting).
    pub fn admitted(&self, capacity: usize) -> usize {
        capacity.saturating_sub(self.admission.available_permits())
    }

    /// A reading of how full the pool is, for the status.
    pub fn gauge(&self) -> PoolGauge {
        PoolGauge { admission: self.admission.clone(), running: self.running.clone(), capacity: self.capacity, workers: self.workers }
    }

    /// Stops admitting, waits up to `grace` for every admitted job, then sets the cancel flag
    /// (planners poll it and stop with `timeout`) and waits up to [`CANCEL_WAIT`] more; jobs
    /// still running then are abandoned (their [`Admitted::run`] returns
    /// [`JobError::Abandoned`] at once) and their answers get [`CANCEL_WAIT`] to go out. It
    /// returns within `grace + 2 * CANCEL_WAIT` whatever the jobs do.
    ///
    /// # Returns
    /// Whether every job finished by itself (`false`: some were abandoned).
    pub async fn drain(mut self, grace: Duration) -> bool {
        self.done_tx = None;
        if tokio::time::timeout(grace, self.done_rx.recv()).await.is_ok() {
            return true;
        }
        tracing::warn!(grace_s = grace.as_secs_f64(), "plans still running after the grace period: cancelling them");
        self.cancel.store(true, Ordering::Relaxed);
        if tokio::time::timeout(CANCEL_WAIT, self.done_rx.recv()).await.is_ok() {
            return true;
        }
        tracing::error!("plans still running after their cancellation: answering them timeout and leaving their threads");
        self.abandon.trigger();
        let _ = tokio::time::timeout(CANCEL_WAIT, self.done_rx.recv()).await;
        false
    }
}

impl Admitted {
    /// The flag that cancels this job's budget (set when a drain runs out of grace).
    pub fn cancel_flag(&self) -> Arc<AtomicBool> {
        self.cancel.clone()
    }

    /// Waits for a free worker, then runs `job` on a blocking thread.
    ///
    /// # Errors
    /// [`JobError::Panicked`] when `job` panics, [`JobError::Closed`] when the runtime is
    /// going away, [`JobError::Abandoned`] when a drain gave up on it.
    pub async fn run<T, F>(&self, job: F) -> Result<T, JobError>
    where
        F: FnOnce() -> T + Send + 'static,
        T: Send + 'static,
    {
        let _slot = tokio::select! {
            slot = self.running.clone().acquire_owned() => slot.map_err(|_| JobError::Closed)?,
            () = self.abandon.wait() => return Err(JobError::Abandoned),
        };
        let job = move || {
            yield_to_tracker();
            job()
        };
        let joined = tokio::select! {
            joined = tokio::task::spawn_blocking(job) => joined,
            () = self.abandon.wait() => return Err(JobError::Abandoned),
        };
        match joined {
            Ok(v) => Ok(v),
            Err(e) if e.is_panic() => {
                let p = e.into_panic();
                let msg = p
                    .downcast_ref::<&str>()
                    .map(|s| s.to_string())
                    .or_else(|| p.downcast_ref::<String>().cloned())
                    .unwrap_or_else(|| "non-string panic payload".to_string());
                Err(JobError::Panicked(msg))
            }
            Err(_) => Err(JobError::Closed),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn admission_is_bounded_and_panics_are_caught() {
        let pool = Pool::new(1, 1);
        let a = pool.try_admit().unwrap();
        let b = pool.try_admit().unwrap();
        assert!(pool.try_admit().is_none());
        assert_eq!(pool.admitted(2), 2);
        drop(b);
        assert!(pool.try_admit().is_some());
        let r: Result<(), _> = a.run(|| panic!("boom")).await;
        assert!(matches!(r, Err(JobError::Panicked(m)) if m == "boom"));
        assert_eq!(a.run(|| 7).await.unwrap(), 7);
        drop(a);
        assert!(tokio::time::timeout(Duration::from_secs(5), pool.drain(Duration::from_secs(1))).await.unwrap());
    }

    #[cfg(target_os = "linux")]
    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn plans_run_below_the_tracker_s_priority() {
        let pool = Pool::new(1, 1);
        let a = pool.try_admit().unwrap();
        // SAFETY: as in `yield_to_tracker`.
        let nice_here = || unsafe { libc::getpriority(libc::PRIO_PROCESS, libc::syscall(libc::SYS_gettid) as libc::id_t) };
        let outside = nice_here();
        let inside = a.run(nice_here).await.unwrap();
        assert!(inside >= PLAN_NICE, "a plan ran at nice {inside}, the runtime's thread is at {outside}");
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn drain_waits_for_jobs_in_flight() {
        let pool = Pool::new(1, 0);
        let a = pool.try_admit().unwrap();
        let job = tokio::spawn(async move {
            a.run(|| std::thread::sleep(Duration::from_millis(100))).await.unwrap();
            drop(a);
        });
        let t0 = std::time::Instant::now();
        assert!(pool.drain(Duration::from_secs(5)).await);
        assert!(t0.elapsed() >= Duration::from_millis(90));
        job.await.unwrap();
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn a_job_that_ignores_cancellation_is_abandoned_after_the_grace() {
        let pool = Pool::new(1, 1);
        let (stuck, queued) = (pool.try_admit().unwrap(), pool.try_admit().unwrap());
        // A blocking thread that never looks at its cancel flag: it waits for the test's
        // release at the end (the runtime's drop waits for it).
        let (release, released) = std::sync::mpsc::channel::<()>();
        let (running, is_running) = tokio::sync::oneshot::channel::<()>();
        let a = tokio::spawn(async move {
            stuck
                .run(move || {
                    let _ = running.send(());
                    released.recv()
                })
                .await
                .map(|_| ())
        });
        // The queued job is submitted only once the stuck one holds the worker.
        tokio::time::timeout(Duration::from_secs(5), is_running).await.expect("the stuck job starts").unwrap();
        let b = tokio::spawn(async move { queued.run(|| ()).await });
        let t0 = std::time::Instant::now();
        let grace = Duration::from_millis(300);
        assert!(!pool.drain(grace).await, "the stuck job cannot finish");
        assert!(t0.elapsed() < grace + 2 * CANCEL_WAIT + Duration::from_millis(500), "{:?}", t0.elapsed());
        for job in [a, b] {
            let r = tokio::time::timeout(Duration::from_secs(1), job).await.expect("answered at once").unwrap();
            assert!(matches!(r, Err(JobError::Abandoned)), "{r:?}");
        }
        let _ = release.send(());
    }
}
