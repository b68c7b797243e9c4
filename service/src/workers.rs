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
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::{mpsc, OwnedSemaphorePermit, Semaphore};

/// The pool. See the module docs.
#[derive(Debug)]
pub struct Pool {
    workers: usize,
    capacity: usize,
    admission: Arc<Semaphore>,
    running: Arc<Semaphore>,
    cancel: Arc<AtomicBool>,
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
            done_tx: Some(done_tx),
            done_rx,
        }
    }

    /// Admits one job, or `None` when `workers + queue_depth` are admitted already (or the
    /// pool is draining).
    pub fn try_admit(&self) -> Option<Admitted> {
        let done = self.done_tx.clone()?;
        let permit = self.admission.clone().try_acquire_owned().ok()?;
        Some(Admitted { _admission: permit, running: self.running.clone(), cancel: self.cancel.clone(), _done: done })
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
    /// (planners poll it and stop with `timeout`) and waits up to `grace` again.
    ///
    /// # Returns
    /// Whether every job finished.
    pub async fn drain(mut self, grace: Duration) -> bool {
        self.done_tx = None;
        if tokio::time::timeout(grace, self.done_rx.recv()).await.is_ok() {
            return true;
        }
        tracing::warn!(grace_s = grace.as_secs_f64(), "plans still running after the grace period: cancelling them");
        self.cancel.store(true, Ordering::Relaxed);
        tokio::time::timeout(grace, self.done_rx.recv()).await.is_ok()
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
    /// going away.
    pub async fn run<T, F>(&self, job: F) -> Result<T, JobError>
    where
        F: FnOnce() -> T + Send + 'static,
        T: Send + 'static,
    {
        let _slot = self.running.clone().acquire_owned().await.map_err(|_| JobError::Closed)?;
        match tokio::task::spawn_blocking(job).await {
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
}
