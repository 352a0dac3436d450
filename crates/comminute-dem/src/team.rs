//! A small team of persistent worker threads for the force loops of [`crate::world::World`].
//!
//! A time step of a few hundred balls takes tens of microseconds, so handing work to sleeping
//! threads every step (a thread pool's `join`) costs about as much as the work itself. Here the
//! workers spin on an epoch counter between the force evaluations of a run (the sequential parts
//! of a step are short), and go to sleep on a condition variable only after
//! [`SPIN_BEFORE_SLEEP`] without work, e.g. between two `World::run` calls.
//!
//! [`Team::broadcast`] runs one closure on the calling thread and on every worker and returns
//! when all of them have finished it. [`phases`] shares two lists of work items out over a
//! broadcast: each item has a preferred thread, so that a thread works on the same particles
//! and contacts from step to step (they stay in its core's cache: at a few hundred balls,
//! moving them between cores costs more than the work), and is run exactly once, writing only
//! itself, so that results never depend on the number of threads.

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
    /// The item slots of [`phases`], kept from call to call (no allocation per step).
    claims: Mutex<Claims>,
}

/// The slots of the items of the two phases of [`phases`] and the threads' arrivals. Each holds
/// the number of the call in which it was last claimed, finished or arrived, so that a new call
/// (a new number) finds them all free without resetting them.
#[derive(Default)]
struct Claims {
    call: u64,
    a: Vec<Padded<Slot>>,
    b: Vec<Padded<Slot>>,
    arrived: Vec<Padded<AtomicU64>>,
}

impl Claims {
    /// At least `n` slots of `v`, the first `n` of them.
    fn slots<T: Default>(v: &mut Vec<Padded<T>>, n: usize) -> &[Padded<T>] {
        if v.len() < n {
            v.resize_with(n, || Padded(T::default()));
        }
        &v[..n]
    }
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
        let mut team = Team { shared, handles: Vec::new(), claims: Mutex::new(Claims::default()) };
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

/// A value on cache lines of its own (flags and counters that different threads write do not
/// share a line, which the cores would otherwise pass back and forth).
#[repr(align(128))]
#[derive(Debug, Default)]
pub(crate) struct Padded<T>(pub(crate) T);

impl<T> std::ops::Deref for Padded<T> {
    type Target = T;
    fn deref(&self) -> &T {
        &self.0
    }
}

impl<T> std::ops::DerefMut for Padded<T> {
    fn deref_mut(&mut self) -> &mut T {
        &mut self.0
    }
}

/// A raw pointer to the items of a phase, shared by the team's threads (see [`phases`]).
struct Items<T>(*mut T, usize);

// SAFETY: through the pointer, an item is mutated by one thread only (the one that claimed it,
// see [`Phase`]), i.e. it is sent to that thread: `T: Send` suffices. Items are read by other
// threads only once finished, through [`Finished::get`], which requires `A: Sync`.
unsafe impl<T: Send> Send for Items<T> {}
unsafe impl<T: Send> Sync for Items<T> {}

/// How long a thread done with its share of a phase waits for a thread that has joined but not
/// finished before it takes that thread's items that have not been started (the other thread
/// was descheduled on a busy machine). Taking them earlier, whenever a thread finishes first,
/// would move their data between the cores' caches at every step.
const STEAL_AFTER: Duration = Duration::from_micros(20);

/// Spins before a waiting thread starts yielding its core.
const SPINS_BEFORE_YIELD: u32 = 1 << 14;

/// The state of one item of a phase: the numbers of the calls of [`phases`] in which it was
/// last claimed and finished (see [`Claims`]).
#[derive(Default)]
struct Slot {
    /// A thread has taken the item in this call (exactly one wins the swap).
    claimed: AtomicU64,
    /// Its run in this call is over (released by the thread that ran it).
    finished: AtomicU64,
}

/// The claims of one phase of call `call`: each item is run by exactly one thread.
struct Phase<'s> {
    slots: &'s [Padded<Slot>],
    done: Padded<AtomicUsize>,
    call: u64,
}

/// The threads that have joined a broadcast (in the call whose number they hold).
type Arrived = [Padded<AtomicU64>];

/// Marks an item finished when its run ends, even by a panic (other threads wait for it).
struct Finish<'a>(&'a Slot, &'a AtomicUsize, u64);

impl Drop for Finish<'_> {
    fn drop(&mut self) {
        self.0.finished.store(self.2, Ordering::Release);
        self.1.fetch_add(1, Ordering::Release);
    }
}

impl<'s> Phase<'s> {
    fn new(slots: &'s [Padded<Slot>], call: u64) -> Self {
        Self { slots, done: Padded(AtomicUsize::new(0)), call }
    }

    /// Runs item `k` if no thread has taken it; whether this thread did.
    fn take(&self, k: usize, run: &mut dyn FnMut(usize)) -> bool {
        let slot = &self.slots[k];
        if slot.claimed.load(Ordering::Relaxed) == self.call
            || slot.claimed.swap(self.call, Ordering::Acquire) == self.call
        {
            return false;
        }
        let _finish = Finish(slot, &self.done, self.call);
        run(k);
        true
    }

    /// Runs thread `who`'s share of the items (those `owner` gives it, in order), then those of
    /// the threads that have not joined the broadcast (from the back: owners work from the
    /// front).
    fn run_own(
        &self,
        who: usize,
        arrived: &Arrived,
        owner: &(dyn Fn(usize) -> usize + Sync),
        run: &mut dyn FnMut(usize),
    ) {
        let n = self.slots.len();
        for k in (0..n).filter(|&k| owner(k) == who) {
            self.take(k, run);
        }
        for k in (0..n).rev() {
            if arrived.get(owner(k)).is_none_or(|a| a.load(Ordering::Relaxed) != self.call) {
                self.take(k, run);
            }
        }
    }

    /// Waits until every item is finished, taking the items not yet started by a thread that
    /// is late by [`STEAL_AFTER`].
    fn finish(&self, run: &mut dyn FnMut(usize)) {
        let n = self.slots.len();
        let mut spins = 0u32;
        let mut since: Option<Instant> = None;
        while self.done.load(Ordering::Acquire) < n {
            spins = spins.saturating_add(1);
            if spins.is_multiple_of(64) && since.get_or_insert_with(Instant::now).elapsed() > STEAL_AFTER {
                for k in (0..n).rev() {
                    self.take(k, run);
                }
            }
            pause(spins);
        }
    }

    /// Waits until item `k` is finished, running it here if no thread has taken it.
    fn wait_for(&self, k: usize, run: &mut dyn FnMut(usize)) {
        let mut spins = 0u32;
        while self.slots[k].finished.load(Ordering::Acquire) != self.call {
            if self.slots[k].claimed.load(Ordering::Relaxed) != self.call {
                self.take(k, run);
            }
            spins = spins.saturating_add(1);
            pause(spins);
        }
    }
}

/// One round of a wait: spin, and after [`SPINS_BEFORE_YIELD`] rounds give the core away (the
/// thread waited for was descheduled on a busy machine).
fn pause(spins: u32) {
    if spins > SPINS_BEFORE_YIELD {
        std::thread::yield_now();
    } else {
        std::hint::spin_loop();
    }
}

/// The items of a first phase as the second phase of [`phases`] sees them: each readable once
/// it is finished.
pub(crate) struct Finished<'s, A> {
    inner: FinishedInner<'s, A>,
}

enum FinishedInner<'s, A> {
    /// Without a team: the first phase is over.
    Done(&'s [A]),
    /// On the team: items are read as they finish.
    Running { items: &'s Items<A>, phase: &'s Phase<'s>, first: &'s (dyn Fn(&mut A) + Sync) },
}

impl<A: Sync> Finished<'_, A> {
    /// Item `k` of the first phase, once finished (this waits for it, or runs it if no thread
    /// has started it).
    pub(crate) fn get(&self, k: usize) -> &A {
        match &self.inner {
            FinishedInner::Done(a) => &a[k],
            FinishedInner::Running { items, phase, first } => {
                assert!(k < items.1, "item {k} of {}", items.1);
                // SAFETY: the item is mutated only by the thread that claimed it, inside
                // `take`; we hold no reference to it while we may be that thread.
                phase.wait_for(k, &mut |k| first(unsafe { &mut *items.0.add(k) }));
                // SAFETY: finished (acquired after its runner's release): no thread mutates it
                // any more in this broadcast.
                unsafe { &*items.0.add(k) }
            }
        }
    }

    /// Items of the first phase.
    pub(crate) fn len(&self) -> usize {
        match &self.inner {
            FinishedInner::Done(a) => a.len(),
            FinishedInner::Running { items, .. } => items.1,
        }
    }
}

/// Runs `first` on every item of `a` and `second` on every item of `b`; an item of `b` reads
/// the items of `a` it needs through [`Finished::get`], which waits for them (there is no
/// barrier between the phases: a thread goes on with its share of `b` while others finish their
/// share of `a`). On the team's threads, in one broadcast, or on this thread alone (all of `a`
/// first) without a team. Item `k` of `a` is run preferably by thread `a_owner(k)` (of `b`:
/// `b_owner(k)`), so that a thread keeps working on the same data from step to step; see
/// [`Phase`] for the items of late threads. Each item is run exactly once and on its own, so
/// that, when items write only themselves, the outcome does not depend on which thread ran
/// what.
#[allow(clippy::too_many_arguments)]
pub(crate) fn phases<A: Send + Sync, B: Send>(
    team: Option<&Team>,
    a: &mut [A],
    a_owner: &(dyn Fn(usize) -> usize + Sync),
    first: &(dyn Fn(&mut A) + Sync),
    b: &mut [B],
    b_owner: &(dyn Fn(usize) -> usize + Sync),
    second: &(dyn Fn(&mut B, &Finished<'_, A>) + Sync),
) {
    let Some(team) = team.filter(|t| t.threads() > 1) else {
        a.iter_mut().for_each(first);
        let done = Finished { inner: FinishedInner::Done(a) };
        b.iter_mut().for_each(|x| second(x, &done));
        return;
    };
    // If a panic in an earlier call poisoned the lock, the slots are still good: a new call
    // number frees them all, and no thread is still inside that call.
    let mut claims = team.claims.lock().unwrap_or_else(|e| e.into_inner());
    claims.call += 1;
    let Claims { call, a: slots_a, b: slots_b, arrived } = &mut *claims;
    let (pa, pb) =
        (Phase::new(Claims::slots(slots_a, a.len()), *call), Phase::new(Claims::slots(slots_b, b.len()), *call));
    let arrived = Claims::slots(arrived, team.threads());
    let ia = Items(a.as_mut_ptr(), a.len());
    let ib = Items(b.as_mut_ptr(), b.len());
    let (ia, ib, pa, pb) = (&ia, &ib, &pa, &pb);
    team.broadcast(&|who| {
        // SAFETY (both closures): item `k` is reached only by the thread that claimed it (the
        // claim is an atomic swap that one thread wins), and read by others only once finished.
        let mut run_a = |k: usize| first(unsafe { &mut *ia.0.add(k) });
        let finished = Finished { inner: FinishedInner::Running { items: ia, phase: pa, first } };
        let mut run_b = |k: usize| second(unsafe { &mut *ib.0.add(k) }, &finished);
        arrived[who.min(arrived.len() - 1)].store(pa.call, Ordering::Relaxed);
        pa.run_own(who, arrived, a_owner, &mut run_a);
        pb.run_own(who, arrived, b_owner, &mut run_b);
        pa.finish(&mut run_a);
        pb.finish(&mut run_b);
    });
}

/// Runs `f` on every item of `items`, on the team's threads, item `k` preferably on thread
/// `owner(k)` (see [`phases`]).
pub(crate) fn one_phase<A: Send + Sync>(
    team: Option<&Team>,
    items: &mut [A],
    owner: &(dyn Fn(usize) -> usize + Sync),
    f: &(dyn Fn(&mut A) + Sync),
) {
    phases::<A, ()>(team, items, owner, f, &mut [], &|_| 0, &|_, _| {});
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
            assert!((1..=3).contains(&c), "round {round}: the task ran {c} times on 3 threads");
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

    #[test]
    fn a_panicking_item_fails_the_phases_and_leaves_the_team_usable() {
        let team = Team::new(2).unwrap();
        for bad in [0usize, 5] {
            // Item `bad` panics, on whichever thread runs it: the other items still finish, the
            // call panics, and the team runs the next call normally.
            let result = std::panic::catch_unwind(AssertUnwindSafe(|| {
                let mut a: Vec<usize> = (0..6).collect();
                let mut b = vec![0usize; 2];
                phases(
                    Some(&team),
                    &mut a,
                    &|k| k % 2,
                    &|x| {
                        if *x == bad {
                            panic!("item {bad}");
                        }
                    },
                    &mut b,
                    &|k| k,
                    &|y, all_a| *y = (0..all_a.len()).map(|k| *all_a.get(k)).sum(),
                );
            }));
            assert!(result.is_err(), "item {bad}");
            let mut a: Vec<usize> = (0..6).collect();
            let mut b = vec![0usize; 2];
            phases(Some(&team), &mut a, &|k| k % 2, &|x| *x += 1, &mut b, &|k| k, &|y, all_a| {
                *y = (0..all_a.len()).map(|k| *all_a.get(k)).sum()
            });
            assert_eq!(a, [1, 2, 3, 4, 5, 6]);
            assert_eq!(b, [21, 21]);
        }
    }

    #[test]
    fn phases_run_every_item_once_and_the_second_after_the_first() {
        for threads in [1, 2, 3] {
            let team = Team::new(threads).unwrap();
            for round in 0..200 {
                // First phase: each item counts its runs; second: each reads all of the first.
                let mut a: Vec<(usize, u32)> = (0..7 + round % 5).map(|k| (k, 0)).collect();
                let mut b: Vec<(usize, u64)> = (0..threads + round % 3).map(|k| (k, 0)).collect();
                let n_a = a.len();
                phases(
                    Some(&team),
                    &mut a,
                    &|k| k * threads / n_a,
                    &|x| {
                        x.1 += 1;
                        std::thread::yield_now();
                    },
                    &mut b,
                    &|k| k % threads,
                    &|y, all_a| {
                        // Every first-phase item read is finished.
                        let items: Vec<&(usize, u32)> = (0..all_a.len()).map(|k| all_a.get(k)).collect();
                        assert!(items.iter().all(|x| x.1 == 1));
                        y.1 += items.iter().map(|x| x.0 as u64).sum::<u64>() + 1000 * y.0 as u64;
                    },
                );
                assert!(a.iter().all(|x| x.1 == 1), "{threads} threads: {a:?}");
                let sum_a = (0..n_a as u64).sum::<u64>();
                assert!(b.iter().all(|y| y.1 == sum_a + 1000 * y.0 as u64), "{threads} threads: {b:?}");
            }
        }
    }
}
