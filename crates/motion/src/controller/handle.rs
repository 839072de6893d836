//! The controller on its own thread at the control rate, driven through a
//! command channel and observed through a watch snapshot: the API a CLI or
//! an async HTTP server drives. Requests are answered on oneshot channels
//! (await them, or block on them outside a runtime); the status is a
//! `tokio::sync::watch` receiver (`borrow()` any time, `changed().await`
//! to follow it). The e-stop bypasses the queue: an atomic flag checked
//! right before every frame is built.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use tokio::sync::{mpsc, oneshot, watch};

use super::engine::Controller;
use super::pacer::Pacer;
use super::types::{ControllerStatus, JobOutcome, RequestError, Waypoint};

/// How the loop keeps time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Pacing {
    /// Real links at the control rate on the host clock; the in-process
    /// simulator as fast as it goes while a job runs (its time is
    /// simulated), at the control rate otherwise.
    #[default]
    Auto,
    /// Always at the control rate on the host clock (benchmarks).
    RealTime,
}

enum Request {
    Submit(Vec<Waypoint>, oneshot::Sender<Result<u64, RequestError>>),
    Home(oneshot::Sender<Result<(), RequestError>>),
    Step(usize, f64, oneshot::Sender<Result<(), RequestError>>),
    Cancel,
    ClearFault(oneshot::Sender<Result<(), RequestError>>),
    Shutdown,
}

/// A running controller.
pub struct ControllerHandle {
    tx: mpsc::UnboundedSender<Request>,
    status: watch::Receiver<ControllerStatus>,
    estop: Arc<AtomicBool>,
    thread: Option<JoinHandle<Controller>>,
}

impl ControllerHandle {
    /// Start the loop thread with [`Pacing::Auto`].
    pub fn spawn(ctrl: Controller) -> Self {
        Self::spawn_with(ctrl, Pacing::Auto)
    }

    /// Start the loop thread.
    pub fn spawn_with(mut ctrl: Controller, pacing: Pacing) -> Self {
        let (tx, mut rx) = mpsc::unbounded_channel::<Request>();
        let (status_tx, status_rx) = watch::channel(ctrl.status());
        let estop = Arc::new(AtomicBool::new(false));
        let flag = estop.clone();
        let period = Duration::from_secs_f64(ctrl.period_s());
        let rt_priority = ctrl.config().rt_priority;
        let thread = std::thread::Builder::new()
            .name("serra-control".into())
            .spawn(move || {
                if rt_priority > 0 {
                    set_realtime(rt_priority);
                }
                ctrl.pacer_stats = Some(Pacer::new(period));
                loop {
                    loop {
                        match rx.try_recv() {
                            Ok(Request::Submit(w, reply)) => {
                                let _ = reply.send(ctrl.submit(w));
                            }
                            Ok(Request::Home(reply)) => {
                                let _ = reply.send(ctrl.home());
                            }
                            Ok(Request::Step(axis, v, reply)) => {
                                let _ = reply.send(ctrl.step_reference(axis, v));
                            }
                            Ok(Request::Cancel) => ctrl.cancel(),
                            Ok(Request::ClearFault(reply)) => {
                                let _ = reply.send(ctrl.clear_fault());
                            }
                            Ok(Request::Shutdown) => return ctrl,
                            Err(mpsc::error::TryRecvError::Empty) => break,
                            Err(mpsc::error::TryRecvError::Disconnected) => return ctrl,
                        }
                    }
                    if flag.swap(false, Ordering::SeqCst) {
                        ctrl.estop();
                    }
                    let free = pacing == Pacing::Auto
                        && ctrl.simulated_time()
                        && (ctrl.busy() || ctrl.state() == super::types::State::Homing);
                    if !free {
                        let missed = ctrl.pacer_stats.as_mut().is_some_and(|p| p.wait());
                        if missed {
                            ctrl.link_mut().note_missed_cycle();
                        }
                    }
                    if flag.swap(false, Ordering::SeqCst) {
                        ctrl.estop();
                    }
                    ctrl.tick();
                    status_tx.send_replace(ctrl.status());
                }
            });
        match thread {
            Ok(t) => Self {
                tx,
                status: status_rx,
                estop,
                thread: Some(t),
            },
            Err(e) => {
                // Without a thread there is no controller; report it as stopped.
                tracing::error!("cannot start the control thread: {e}");
                Self {
                    tx,
                    status: status_rx,
                    estop,
                    thread: None,
                }
            }
        }
    }

    /// The latest status.
    pub fn status(&self) -> ControllerStatus {
        self.status.borrow().clone()
    }

    /// A receiver of every status update (`changed().await`).
    pub fn subscribe(&self) -> watch::Receiver<ControllerStatus> {
        self.status.clone()
    }

    /// Start a job (async).
    pub async fn submit(&self, waypoints: Vec<Waypoint>) -> Result<u64, RequestError> {
        let (tx, rx) = oneshot::channel();
        self.send(Request::Submit(waypoints, tx))?;
        rx.await.map_err(|_| RequestError::Stopped)?
    }

    /// Start a job, blocking (not from inside an async runtime).
    pub fn submit_blocking(&self, waypoints: Vec<Waypoint>) -> Result<u64, RequestError> {
        let (tx, rx) = oneshot::channel();
        self.send(Request::Submit(waypoints, tx))?;
        rx.blocking_recv().map_err(|_| RequestError::Stopped)?
    }

    /// Home joint 1, blocking until the request is accepted.
    pub fn home_blocking(&self) -> Result<(), RequestError> {
        let (tx, rx) = oneshot::channel();
        self.send(Request::Home(tx))?;
        rx.blocking_recv().map_err(|_| RequestError::Stopped)?
    }

    /// Step one axis's reference (0-based), blocking until accepted.
    pub fn step_blocking(&self, axis: usize, value: f64) -> Result<(), RequestError> {
        let (tx, rx) = oneshot::channel();
        self.send(Request::Step(axis, value, tx))?;
        rx.blocking_recv().map_err(|_| RequestError::Stopped)?
    }

    /// Cancel the running job: a decelerated stop, then hold.
    pub fn cancel(&self) {
        let _ = self.tx.send(Request::Cancel);
    }

    /// E-stop: takes effect at the next frame, bypassing the queue.
    pub fn estop(&self) {
        self.estop.store(true, Ordering::SeqCst);
    }

    /// Clear a latched fault (async).
    pub async fn clear_fault(&self) -> Result<(), RequestError> {
        let (tx, rx) = oneshot::channel();
        self.send(Request::ClearFault(tx))?;
        rx.await.map_err(|_| RequestError::Stopped)?
    }

    /// Clear a latched fault, blocking.
    pub fn clear_fault_blocking(&self) -> Result<(), RequestError> {
        let (tx, rx) = oneshot::channel();
        self.send(Request::ClearFault(tx))?;
        rx.blocking_recv().map_err(|_| RequestError::Stopped)?
    }

    /// Wait for job `id` to end (async).
    pub async fn wait_outcome(&self, id: u64) -> Option<JobOutcome> {
        let mut rx = self.status.clone();
        loop {
            if let Some(o) = rx.borrow_and_update().last_outcome.as_ref() {
                if o.id == id {
                    return Some(o.clone());
                }
            }
            if rx.changed().await.is_err() {
                return None;
            }
        }
    }

    /// Wait for job `id` to end, blocking, at most `timeout`.
    pub fn wait_outcome_blocking(&self, id: u64, timeout: Duration) -> Option<JobOutcome> {
        let end = Instant::now() + timeout;
        loop {
            if let Some(o) = self.status.borrow().last_outcome.as_ref() {
                if o.id == id {
                    return Some(o.clone());
                }
            }
            if Instant::now() >= end || self.thread.as_ref().is_none_or(|t| t.is_finished()) {
                return None;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    /// Wait until `pred` holds for the status, at most `timeout`.
    pub fn wait_until(
        &self,
        timeout: Duration,
        mut pred: impl FnMut(&ControllerStatus) -> bool,
    ) -> Option<ControllerStatus> {
        let end = Instant::now() + timeout;
        loop {
            {
                let s = self.status.borrow();
                if pred(&s) {
                    return Some(s.clone());
                }
            }
            if Instant::now() >= end || self.thread.as_ref().is_none_or(|t| t.is_finished()) {
                return None;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    /// Stop the loop and take the controller back.
    pub fn shutdown(mut self) -> Option<Controller> {
        let _ = self.tx.send(Request::Shutdown);
        self.thread.take().and_then(|t| t.join().ok())
    }

    fn send(&self, r: Request) -> Result<(), RequestError> {
        self.tx.send(r).map_err(|_| RequestError::Stopped)
    }
}

impl Drop for ControllerHandle {
    fn drop(&mut self) {
        if let Some(t) = self.thread.take() {
            let _ = self.tx.send(Request::Shutdown);
            let _ = t.join();
        }
    }
}

/// Ask for SCHED_FIFO at `priority` for the calling thread; log the result.
#[cfg(target_os = "linux")]
fn set_realtime(priority: u8) {
    let param = libc::sched_param {
        sched_priority: i32::from(priority),
    };
    // SAFETY: sched_setscheduler with pid 0 changes only the calling
    // thread's policy; `param` is a valid, initialised struct that lives
    // across the call.
    let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
    if rc == 0 {
        tracing::info!(priority, "control thread runs SCHED_FIFO");
    } else {
        tracing::warn!(
            priority,
            error = %std::io::Error::last_os_error(),
            "cannot make the control thread real-time; it runs as an ordinary thread"
        );
    }
}

/// Real-time scheduling is only implemented on Linux.
#[cfg(not(target_os = "linux"))]
fn set_realtime(priority: u8) {
    tracing::warn!(
        priority,
        "real-time scheduling is not supported on this platform"
    );
}
