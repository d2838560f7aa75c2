//! The render worker: takes [`Job`]s for the panes of one prepared scene and renders them off
//! the UI thread with the scene's shared [`Renderer`] (geometry prepared once; a job is one
//! `Renderer::render` of its camera, lights and method), produces [`JobResult`]s on a channel
//! and calls a notify hook (the window's repaint request) after each.
//!
//! One thread per pane, each with a mailbox of one pending job: a newer job for a pane replaces
//! the one still waiting there (a stale request is dropped, never rendered), so a pane whose
//! renders are slower than the user's edits renders only the newest state. The threads share
//! rayon's pool for the work inside a frame, so a slow reference pane does not hold back a fast
//! pane's frames. A job already rendering runs to its end (the renderer has no cancel hook); its
//! result is then judged by [`super::state::ViewState::accept`].

use super::state::{Job, JobResult};
use crate::pipeline::Renderer;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, Sender, channel};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

/// Called after each finished job (from the worker thread).
pub type Notify = Arc<dyn Fn() + Send + Sync>;

struct Slot {
    pending: Mutex<Option<Job>>,
    wake: Condvar,
    busy: AtomicBool,
}

struct Shared {
    shutdown: AtomicBool,
    /// Jobs replaced in a mailbox before they started.
    dropped: AtomicU64,
}

/// Renders jobs for one prepared scene; dropping it stops its threads after their current job.
pub struct Worker {
    renderer: Arc<Renderer>,
    slots: Vec<Arc<Slot>>,
    shared: Arc<Shared>,
    tx: Sender<JobResult>,
    rx: Receiver<JobResult>,
    notify: Notify,
}

impl Worker {
    pub fn new(renderer: Arc<Renderer>, notify: Notify) -> Worker {
        let (tx, rx) = channel();
        Worker {
            renderer,
            slots: Vec::new(),
            shared: Arc::new(Shared { shutdown: AtomicBool::new(false), dropped: AtomicU64::new(0) }),
            tx,
            rx,
            notify,
        }
    }

    pub fn renderer(&self) -> &Arc<Renderer> {
        &self.renderer
    }

    /// Queues `job` for its pane, replacing a job of that pane that has not started.
    pub fn submit(&mut self, job: Job) {
        while self.slots.len() <= job.pane {
            self.spawn();
        }
        let slot = &self.slots[job.pane];
        let mut p = slot.pending.lock().unwrap_or_else(|e| e.into_inner());
        if p.replace(job).is_some() {
            self.shared.dropped.fetch_add(1, Ordering::Relaxed);
        }
        slot.wake.notify_one();
    }

    fn spawn(&mut self) {
        let slot = Arc::new(Slot { pending: Mutex::new(None), wake: Condvar::new(), busy: AtomicBool::new(false) });
        self.slots.push(slot.clone());
        let (renderer, shared, tx, notify) = (self.renderer.clone(), self.shared.clone(), self.tx.clone(), self.notify.clone());
        let name = format!("penumbra-view-pane-{}", self.slots.len() - 1);
        let body = move || {
            loop {
                let job = {
                    let mut p = slot.pending.lock().unwrap_or_else(|e| e.into_inner());
                    loop {
                        if shared.shutdown.load(Ordering::Acquire) {
                            return;
                        }
                        if let Some(j) = p.take() {
                            slot.busy.store(true, Ordering::Release);
                            break j;
                        }
                        p = slot.wake.wait(p).unwrap_or_else(|e| e.into_inner());
                    }
                };
                let result = run_job(&renderer, job);
                slot.busy.store(false, Ordering::Release);
                if tx.send(result).is_err() {
                    return;
                }
                notify();
            }
        };
        // A thread that cannot be spawned leaves the pane without frames; the pane then says
        // so through its spinner never ending, which is better than a crash.
        if let Err(e) = std::thread::Builder::new().name(name).spawn(body) {
            eprintln!("penumbra view: cannot start a render thread: {e}");
        }
    }

    /// Every finished job so far (never blocks).
    pub fn poll(&self) -> Vec<JobResult> {
        self.rx.try_iter().collect()
    }

    /// The next finished job, waiting up to `timeout`.
    pub fn wait(&self, timeout: Duration) -> Option<JobResult> {
        self.rx.recv_timeout(timeout).ok()
    }

    /// Whether any pane's thread is rendering or has a job waiting.
    pub fn busy(&self) -> bool {
        self.slots.iter().any(|s| s.busy.load(Ordering::Acquire) || s.pending.lock().map(|p| p.is_some()).unwrap_or(false))
    }

    /// Jobs replaced before they started.
    pub fn dropped(&self) -> u64 {
        self.shared.dropped.load(Ordering::Relaxed)
    }
}

impl Drop for Worker {
    fn drop(&mut self) {
        self.shared.shutdown.store(true, Ordering::Release);
        for s in &self.slots {
            let _guard = s.pending.lock().unwrap_or_else(|e| e.into_inner());
            s.wake.notify_all();
        }
    }
}

/// Renders one job (a panic in the renderer is reported as the pane's error, not a crash).
pub fn run_job(renderer: &Renderer, job: Job) -> JobResult {
    let t = Instant::now();
    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| renderer.render(&job.params, &job.options)));
    let frame = match r {
        Ok(Ok(f)) => Ok(Arc::new(f)),
        Ok(Err(e)) => Err(e.to_string()),
        Err(p) => Err(format!(
            "the renderer panicked: {}",
            p.downcast_ref::<String>().map(String::as_str).or_else(|| p.downcast_ref::<&str>().copied()).unwrap_or("(no message)")
        )),
    };
    JobResult { pane: job.pane, id: job.id, view: job.view, spec: job.spec, samples: job.samples, frame, elapsed: t.elapsed() }
}
