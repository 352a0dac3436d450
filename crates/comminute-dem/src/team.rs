//! A small team of persistent worker threads for the force loops of [`crate::world::World`].
//!
//! A time step of a few hundred balls takes tens of microseconds, so handing work to sleeping
//! threads every step (a thread pool's `join`) costs about as much as the work itself. Here the
//! workers spin on an epoch counter between the force evaluations of a run (the sequential parts
//! of a step are short), and go to sleep on a condition variable only after
//! [`SPIN_BEFORE_SLEEP`] without work, e.g. between two `World::run` calls.
//!
//! [`Team::broadcast`] runs one closure on the calling thread and on every worker and returns
//! when all of them have finished it. Which thread does which part of the work is left to the
//! closure (the world's force loop hands out blocks through an atomic counter, each block writing
//! its own output), so results never depend on the number of threads.

use std::cell::UnsafeCell;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How long an idle worker spins before it sleeps (a step's sequential part takes some
/// microseconds; on a busy machine a longer spin only takes the core from the thread it waits for).
pub(crate) const SPIN_BEFORE_SLEEP: Duration = Duration::from_micros(200);

/// How long the broadcasting thread spins for the workers to finish before it sleeps.
const SPIN_FOR_DONE: Duration = Duration::from_micros(100);

type Task = dyn Fn(usize) + Sync;

/// [`Shared::state`]: the current broadcast takes joiners.
const OPEN: usize = 1 << (usize::BITS - 1);

struct Shared {
    /// Bumped once per broadcast.
    epoch: AtomicU64,
    /// [`OPEN`] while workers may join the current broadcast, plus the number of workers
    /// running its task.
    state: AtomicUsize,
    /// A worker's task panicked.
    panicked: AtomicBool,
    exit: AtomicBool,
    /// Workers asleep on `wake`.
    sleeping: AtomicUsize,
    /// The broadcasting thread is asleep on `finished`.
    waiting: AtomicBool,
    lock: Mutex<()>,
    wake: Condvar,
    finished: Condvar,
    /// The task of the current broadcast; written by the broadcaster before it opens the
    /// broadcast, read by the workers that joined it, valid until the broadcast is closed and
    /// they have all left.
    task: UnsafeCell<Option<*const Task>>,
}

// SAFETY: `task` is written only by the broadcasting thread while no worker is inside a
// broadcast (closed, count zero), and read by a worker only between its joining (an acquire CAS
// on the open state, released after the write) and its leaving.
unsafe impl Sync for Shared {}
unsafe impl Send for Shared {}

/// Persistent worker threads (the calling thread is the team's first member).
pub(crate) struct Team {
    shared: Arc<Shared>,
    handles: Vec<JoinHandle<()>>,
}

impl Team {
    /// A team of `threads` threads in all: `threads - 1` workers are spawned.
    pub(crate) fn new(threads: usize) -> std::io::Result<Self> {
        let shared = Arc::new(Shared {
            epoch: AtomicU64::new(0),
            state: AtomicUsize::new(0),
            panicked: AtomicBool::new(false),
            exit: AtomicBool::new(false),
            sleeping: AtomicUsize::new(0),
            waiting: AtomicBool::new(false),
            lock: Mutex::new(()),
            wake: Condvar::new(),
            finished: Condvar::new(),
            task: UnsafeCell::new(None),
        });
        let mut team = Team { shared, handles: Vec::new() };
        for k in 1..threads.max(1) {
            let s = Arc::clone(&team.shared);
            let h = std::thread::Builder::new().name(format!("comminute-dem-{k}")).spawn(move || worker(&s, k))?;
            team.handles.push(h);
        }
        Ok(team)
    }

    /// Threads in all, the caller's included.
    pub(crate) fn threads(&self) -> usize {
        self.handles.len() + 1
    }

    /// Runs `task` on this thread and on the workers that are awake to join it; returns when it
    /// has finished everywhere. The task must do all the work when it runs alone (a worker that
    /// is late, e.g. descheduled on a busy machine, does not join once this thread has finished
    /// its run). Panics if the task panicked on a worker.
    pub(crate) fn broadcast(&self, task: &(dyn Fn(usize) + Sync + '_)) {
        let s = &*self.shared;
        if self.handles.is_empty() {
            task(0);
            return;
        }
        // SAFETY: no worker is inside a broadcast (the last one was closed and all its workers
        // left), so none reads `task` now; the reference outlives this broadcast.
        unsafe {
            let erased: &'static Task = std::mem::transmute::<&(dyn Fn(usize) + Sync + '_), &'static Task>(task);
            *s.task.get() = Some(erased as *const Task);
        }
        s.state.store(OPEN, Ordering::SeqCst);
        s.epoch.fetch_add(1, Ordering::SeqCst);
        if s.sleeping.load(Ordering::SeqCst) > 0 {
            let _g = s.lock.lock().unwrap_or_else(|e| e.into_inner());
            s.wake.notify_all();
        }
        let mine = catch_unwind(AssertUnwindSafe(|| task(0)));
        // Close: no more joiners; wait for those inside.
        s.state.fetch_and(!OPEN, Ordering::SeqCst);
        let mut spins = 0u32;
        let mut since: Option<Instant> = None;
        while s.state.load(Ordering::Acquire) != 0 {
            spins = spins.wrapping_add(1);
            if spins.is_multiple_of(128) && since.get_or_insert_with(Instant::now).elapsed() > SPIN_FOR_DONE {
                // A worker is late (descheduled on a busy machine): sleep until it is done.
                let mut g = s.lock.lock().unwrap_or_else(|e| e.into_inner());
                s.waiting.store(true, Ordering::SeqCst);
                while s.state.load(Ordering::SeqCst) != 0 {
                    g = s.finished.wait(g).unwrap_or_else(|e| e.into_inner());
                }
                s.waiting.store(false, Ordering::SeqCst);
                break;
            }
            std::hint::spin_loop();
        }
        // SAFETY: closed, and every worker that joined has left.
        unsafe {
            *s.task.get() = None;
        }
        if let Err(p) = mine {
            std::panic::resume_unwind(p);
        }
        if s.panicked.swap(false, Ordering::Relaxed) {
            panic!("a DEM worker thread panicked");
        }
    }
}

impl Drop for Team {
    fn drop(&mut self) {
        self.shared.exit.store(true, Ordering::SeqCst);
        {
            let _g = self.shared.lock.lock().unwrap_or_else(|e| e.into_inner());
            self.shared.wake.notify_all();
        }
        for h in self.handles.drain(..) {
            let _ = h.join();
        }
    }
}

impl std::fmt::Debug for Team {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Team").field("threads", &self.threads()).finish()
    }
}

fn worker(s: &Shared, who: usize) {
    // The epoch at the team's creation: a broadcast may come before this thread runs.
    let mut seen = 0;
    loop {
        let mut idle_since: Option<Instant> = None;
        let mut spins = 0u32;
        loop {
            let e = s.epoch.load(Ordering::Acquire);
            if e != seen {
                seen = e;
                break;
            }
            if s.exit.load(Ordering::Relaxed) {
                return;
            }
            spins = spins.wrapping_add(1);
            if spins.is_multiple_of(128) {
                let t0 = *idle_since.get_or_insert_with(Instant::now);
                if t0.elapsed() > SPIN_BEFORE_SLEEP {
                    let mut g = s.lock.lock().unwrap_or_else(|e| e.into_inner());
                    s.sleeping.fetch_add(1, Ordering::SeqCst);
                    while s.epoch.load(Ordering::SeqCst) == seen && !s.exit.load(Ordering::SeqCst) {
                        g = s.wake.wait(g).unwrap_or_else(|e| e.into_inner());
                    }
                    s.sleeping.fetch_sub(1, Ordering::SeqCst);
                    idle_since = None;
                }
            }
            std::hint::spin_loop();
        }
        if s.exit.load(Ordering::Relaxed) {
            return;
        }
        // Join the broadcast if it is still open.
        let mut st = s.state.load(Ordering::Acquire);
        let joined = loop {
            if st & OPEN == 0 {
                break false;
            }
            match s.state.compare_exchange_weak(st, st + 1, Ordering::AcqRel, Ordering::Acquire) {
                Ok(_) => break true,
                Err(now) => st = now,
            }
        };
        if !joined {
            continue;
        }
        // SAFETY: the broadcaster stored the task before opening the broadcast we joined, and
        // keeps it alive until we have left below.
        let task = unsafe { (*s.task.get()).map(|p| &*p) };
        if let Some(task) = task
            && catch_unwind(AssertUnwindSafe(|| task(who))).is_err()
        {
            s.panicked.store(true, Ordering::Relaxed);
        }
        if s.state.fetch_sub(1, Ordering::SeqCst) == 1 && s.waiting.load(Ordering::SeqCst) {
            let _g = s.lock.lock().unwrap_or_else(|e| e.into_inner());
            s.finished.notify_all();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn broadcasts_run_the_task_and_return_when_all_are_done() {
        let team = Team::new(3).unwrap();
        assert_eq!(team.threads(), 3);
        for round in 0..300 {
            if round == 200 {
                // After the workers have gone to sleep.
                std::thread::sleep(SPIN_BEFORE_SLEEP * 3);
            }
            let count = AtomicUsize::new(0);
            let inside = AtomicUsize::new(0);
            team.broadcast(&|_| {
                inside.fetch_add(1, Ordering::SeqCst);
                count.fetch_add(1, Ordering::SeqCst);
                std::thread::yield_now();
                inside.fetch_sub(1, Ordering::SeqCst);
            });
            // The caller ran it; nobody is still inside.
            let c = count.load(Ordering::SeqCst);
            assert!((1..=3).contains(&c));
            assert_eq!(inside.load(Ordering::SeqCst), 0);
        }
    }

    #[test]
    fn work_is_shared_through_a_counter() {
        let team = Team::new(2).unwrap();
        let next = AtomicUsize::new(0);
        let sums: Vec<AtomicUsize> = (0..100).map(|_| AtomicUsize::new(0)).collect();
        team.broadcast(&|_| {
            loop {
                let k = next.fetch_add(1, Ordering::Relaxed);
                if k >= sums.len() {
                    break;
                }
                sums[k].fetch_add(k, Ordering::Relaxed);
            }
        });
        assert!(sums.iter().enumerate().all(|(k, s)| s.load(Ordering::Relaxed) == k));
    }
}
