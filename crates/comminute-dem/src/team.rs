//! A small team of persistent worker threads for the force loops of [`crate::world::World`].
//!
//! A time step of a few hundred balls takes tens of microseconds, so handing work to sleeping
//! threads every step (a thread pool's `join`) costs about as much as the work itself. Here the
//! workers spin on the team's state word between the force evaluations of a run (the sequential
//! parts of a step are short), and go to sleep on a condition variable only after
//! [`SPIN_BEFORE_SLEEP`] without work, e.g. between two `World::run` calls.
//!
//! [`Team::broadcast`] runs one closure on the calling thread and on every worker and returns
//! when all of them have finished it. [`phases`] shares two lists of work items out over a
//! broadcast: each item has a preferred thread, so that a thread works on the same particles
//! and contacts from step to step (they stay in its core's cache: at a few hundred balls,
//! moving them between cores costs more than the work), and is run exactly once, writing only
//! itself, so that results never depend on the number of threads.
//!
//! # When the team runs alone
//!
//! A second thread pays only when it is on a core of its own at the moments of the hand-over:
//! on a machine whose other cores are taken by other processes, a descheduled worker holds up
//! the step it has joined for a whole time slice of the scheduler (milliseconds, a hundred
//! steps), and on a small world the hand-over costs as much as the work it shares. Neither is
//! known in advance, and both change from minute to minute, so [`phases`] measures: it runs the
//! calls in windows of a few milliseconds, now on the whole team, now on the calling thread
//! alone (the workers then go to sleep and leave their cores to others), compares the wall
//! time per call of the two (the sequential parts between the calls included), and keeps to
//! the faster, probing the other again from time to time ([`Policy`]). The outcome is the same
//! either way (each item is run once, on its own).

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
const OPEN: u64 = 1 << 63;
/// [`Shared::state`]: the bits of the number of workers inside the current broadcast.
const COUNT: u64 = (1 << GEN_SHIFT) - 1;
/// [`Shared::state`]: where the broadcast's number starts.
const GEN_SHIFT: u32 = 16;
/// [`Shared::state`]: the bits of the broadcast's number (47 bits: never wraps).
const GEN: u64 = !OPEN & !COUNT;

/// The number of the broadcast a state word belongs to.
#[inline]
fn generation(state: u64) -> u64 {
    (state & GEN) >> GEN_SHIFT
}

/// Whether a worker that last joined broadcast `joined` may join the broadcast of `state`: it
/// is open, and another one. (The broadcast's number is in the word a joiner changes, so that
/// a worker late by a whole broadcast cannot take the next one for the one it saw, nor join any
/// broadcast twice.)
#[inline]
fn joinable(state: u64, joined: u64) -> bool {
    state & OPEN != 0 && generation(state) != joined
}

struct Shared {
    /// The current broadcast's number, [`OPEN`] while workers may join it, and the number of
    /// workers running its task, in one word: a worker joins with one compare-and-swap that
    /// checks all three.
    state: AtomicU64,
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
    /// Tests: workers pause between seeing an open broadcast and joining it, as a worker
    /// descheduled there would.
    #[cfg(test)]
    late: AtomicBool,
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
    /// The item slots of [`phases`], kept from call to call (no allocation per step), and the
    /// choice between the whole team and the caller alone.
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
    policy: Policy,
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
            state: AtomicU64::new(0),
            panicked: AtomicBool::new(false),
            exit: AtomicBool::new(false),
            sleeping: AtomicUsize::new(0),
            waiting: AtomicBool::new(false),
            lock: Mutex::new(()),
            wake: Condvar::new(),
            finished: Condvar::new(),
            #[cfg(test)]
            late: AtomicBool::new(false),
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
        // Only this thread writes the state while no broadcast is open (workers join only an
        // open one), so the last state's number is the last broadcast's.
        let last = s.state.load(Ordering::Acquire);
        debug_assert_eq!(last & (OPEN | COUNT), 0, "a broadcast inside a broadcast");
        let next = ((generation(last) + 1) << GEN_SHIFT) & GEN;
        // SAFETY: no worker is inside a broadcast (the last one was closed and all its workers
        // left), so none reads `task` now; the reference outlives this broadcast.
        unsafe {
            let erased: &'static Task = std::mem::transmute::<&(dyn Fn(usize) + Sync + '_), &'static Task>(task);
            *s.task.get() = Some(erased as *const Task);
        }
        // Open (a new number, nobody inside): the release publishes the task to the joiners.
        s.state.store(next | OPEN, Ordering::SeqCst);
        if s.sleeping.load(Ordering::SeqCst) > 0 {
            let _g = s.lock.lock().unwrap_or_else(|e| e.into_inner());
            s.wake.notify_all();
        }
        let mine = catch_unwind(AssertUnwindSafe(|| task(0)));
        // Close: no more joiners; wait for those inside.
        s.state.fetch_and(!OPEN, Ordering::SeqCst);
        let mut spins = 0u32;
        let mut since: Option<Instant> = None;
        while s.state.load(Ordering::Acquire) & COUNT != 0 {
            spins = spins.wrapping_add(1);
            if spins.is_multiple_of(128) && since.get_or_insert_with(Instant::now).elapsed() > SPIN_FOR_DONE {
                // A worker is late (descheduled on a busy machine): sleep until it is done.
                let mut g = s.lock.lock().unwrap_or_else(|e| e.into_inner());
                s.waiting.store(true, Ordering::SeqCst);
                while s.state.load(Ordering::SeqCst) & COUNT != 0 {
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
    // The number of the broadcast this thread last joined (none yet: broadcasts start at 1).
    let mut joined = 0;
    loop {
        let mut idle_since: Option<Instant> = None;
        let mut spins = 0u32;
        let mut st = s.state.load(Ordering::Acquire);
        while !joinable(st, joined) {
            if s.exit.load(Ordering::Relaxed) {
                return;
            }
            spins = spins.wrapping_add(1);
            if spins.is_multiple_of(128) {
                let t0 = *idle_since.get_or_insert_with(Instant::now);
                if t0.elapsed() > SPIN_BEFORE_SLEEP {
                    let mut g = s.lock.lock().unwrap_or_else(|e| e.into_inner());
                    s.sleeping.fetch_add(1, Ordering::SeqCst);
                    while !joinable(s.state.load(Ordering::SeqCst), joined) && !s.exit.load(Ordering::SeqCst) {
                        g = s.wake.wait(g).unwrap_or_else(|e| e.into_inner());
                    }
                    s.sleeping.fetch_sub(1, Ordering::SeqCst);
                    idle_since = None;
                }
            }
            std::hint::spin_loop();
            st = s.state.load(Ordering::Acquire);
        }
        if s.exit.load(Ordering::Relaxed) {
            return;
        }
        // Join: the word must still be the open broadcast we saw, with its count; another
        // worker joining or leaving changes the count (then try again), the broadcaster
        // closing it or opening the next changes the rest.
        #[cfg(test)]
        if s.late.load(Ordering::Relaxed) && generation(st).is_multiple_of(2) {
            std::thread::sleep(Duration::from_micros(30));
        }
        let entered = loop {
            if !joinable(st, joined) {
                break false;
            }
            match s.state.compare_exchange_weak(st, st + 1, Ordering::AcqRel, Ordering::Acquire) {
                Ok(_) => break true,
                Err(now) => st = now,
            }
        };
        if !entered {
            continue;
        }
        joined = generation(st);
        // SAFETY: the broadcaster stored the task before opening the broadcast we joined, and
        // keeps it alive until we have left below.
        let task = unsafe { (*s.task.get()).map(|p| &*p) };
        if let Some(task) = task
            && catch_unwind(AssertUnwindSafe(|| task(who))).is_err()
        {
            s.panicked.store(true, Ordering::Relaxed);
        }
        if s.state.fetch_sub(1, Ordering::SeqCst) & COUNT == 1 && s.waiting.load(Ordering::SeqCst) {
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

/// A window of calls of [`phases`] lasts at least this long, so that its wall time per call
/// averages over the steps' sequential parts and the scheduler's short interruptions.
const WINDOW: Duration = Duration::from_millis(4);

/// And at least this many calls.
const WINDOW_CALLS: u32 = 4;

/// The team is kept only when its windows cost at most this fraction of the caller's alone
/// (a second core that gains less is better left to the machine's other work).
const TEAM_GAIN: f64 = 0.95;

/// Windows in the faster way after a probe of the slower; doubled (up to [`MAX_RUN`]) each time
/// a probe confirms the choice, so that a settled choice costs a probe in some tens of windows.
const MIN_RUN: u32 = 4;

/// The longest run between two probes (about half a second at [`WINDOW`]).
const MAX_RUN: u32 = 128;

/// A run ends early, with a probe of the other way, when its way costs this many times the
/// other's (a machine whose other work has come or gone); below, its windows' noise (a
/// scheduler's interruption doubles a window's cost) is not taken for a change.
const EARLY_PROBE: f64 = 1.5;

/// A pause between two calls longer than this, and than the call before it, is the world
/// idle between two runs, not a part of the step: the window is dropped. (A busy machine's
/// scheduler deschedules a thread for some milliseconds: such pauses belong to the cost.)
const IDLE: Duration = Duration::from_millis(20);

/// How the calls of [`phases`] on a team are run: on the whole team, or on the calling thread
/// alone, chosen by measurement (see the module documentation).
///
/// The calls come in windows of at least [`WINDOW`] and [`WINDOW_CALLS`] calls, each in one
/// way; a window's cost is its wall time (from its first call's start to the start of the call
/// after its last) over its calls. The first two windows measure both ways; then the faster one
/// (the team only if it costs at most [`TEAM_GAIN`] of the other) runs for `run` windows, then
/// one window probes the other way, and the choice is made again from the latest costs of both
/// (each the median of its last three windows: one window interrupted by the scheduler does
/// not decide). A run ends early, with a probe, when its own windows make it [`EARLY_PROBE`]
/// times as costly as the other way. A window with a pause of [`IDLE`] between two calls is
/// dropped.
#[derive(Debug, Clone)]
struct Policy {
    /// The way of the current window: `true` the caller alone.
    solo: bool,
    /// The current window's start and calls.
    window: Option<(Instant, u32)>,
    /// The last call's start and end.
    last: Option<(Instant, Instant)>,
    /// Latest costs (s per call) of the team's windows and of the caller's alone, the last
    /// three of each, the latest first.
    cost: [[Option<f64>; 3]; 2],
    /// Windows left in the current way before the next probe.
    left: u32,
    /// The length of the current run.
    run: u32,
    /// The current window is a probe of the way not chosen.
    probing: bool,
    /// Always this way, not measured: the team in this crate's unit tests (which test the
    /// team's hand-over whatever the machine) and with the environment variable
    /// `COMMINUTE_DEM_TEAM=always` (for measuring the team itself).
    fixed: Option<bool>,
}

impl Default for Policy {
    fn default() -> Self {
        // First window: the team; then a probe of the caller alone; then the choice.
        Self {
            solo: false,
            window: None,
            last: None,
            cost: [[None; 3]; 2],
            left: 1,
            run: MIN_RUN,
            probing: false,
            fixed: (cfg!(test) || std::env::var_os("COMMINUTE_DEM_TEAM").is_some_and(|v| v == "always"))
                .then_some(false),
        }
    }
}

impl Policy {
    /// The cost of a way: the median of its latest three windows (the mean of two, the one),
    /// `None` before its first window.
    fn estimate(&self, solo: bool) -> Option<f64> {
        match self.cost[usize::from(solo)] {
            [Some(a), Some(b), Some(c)] => Some(a.max(b).min(a.min(b).max(c))),
            [Some(a), Some(b), None] => Some(0.5 * (a + b)),
            [Some(a), ..] => Some(a),
            _ => None,
        }
    }

    /// Whether the faster way by the latest costs is the caller alone (the team only when it
    /// gains [`TEAM_GAIN`]; the team while either is unmeasured).
    fn faster_is_solo(&self) -> bool {
        match (self.estimate(false), self.estimate(true)) {
            (Some(team), Some(solo)) => team > TEAM_GAIN * solo,
            _ => false,
        }
    }

    /// Whether the current way costs [`EARLY_PROBE`] times the other.
    fn clearly_slower(&self) -> bool {
        match (self.estimate(self.solo), self.estimate(!self.solo)) {
            (Some(this), Some(other)) => this > EARLY_PROBE * other,
            _ => false,
        }
    }

    /// Records a finished window of the current way costing `per_call` seconds per call and
    /// chooses the way of the next.
    fn finish_window(&mut self, per_call: f64) {
        let c = &mut self.cost[usize::from(self.solo)];
        *c = [Some(per_call), c[0], c[1]];
        self.left = self.left.saturating_sub(1);
        if self.left > 0 && (self.probing || !self.clearly_slower()) {
            return;
        }
        // The run is over, or its way has become clearly the slower (the machine has
        // changed): probe the other way now.
        if self.probing {
            // A probe decides; one that confirms the choice lets it run longer.
            let best = self.faster_is_solo();
            let confirmed = best != self.solo;
            self.run = if confirmed { (self.run * 2).min(MAX_RUN) } else { MIN_RUN };
            self.solo = best;
            self.probing = false;
            self.left = self.run;
        } else {
            // The end of a run: probe the other way.
            self.solo = !self.solo;
            self.probing = true;
            self.left = 1;
        }
    }

    /// Whether the call starting at `now` runs on the caller alone.
    fn start(&mut self, now: Instant) -> bool {
        if let Some(fixed) = self.fixed {
            return fixed;
        }
        if let Some((start, end)) = self.last
            && now.saturating_duration_since(end) > (end - start).max(IDLE)
        {
            // The world was idle between these calls: the window measures nothing.
            self.window = None;
        }
        match &mut self.window {
            Some((t0, calls)) if *calls >= WINDOW_CALLS && now.saturating_duration_since(*t0) >= WINDOW => {
                let per_call = now.saturating_duration_since(*t0).as_secs_f64() / f64::from(*calls);
                self.finish_window(per_call);
                self.window = Some((now, 1));
            }
            Some((_, calls)) => *calls += 1,
            None => self.window = Some((now, 1)),
        }
        self.solo
    }

    /// The call that started at `start` ended at `end`.
    fn end(&mut self, start: Instant, end: Instant) {
        self.last = Some((start, end));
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
    let alone = |a: &mut [A], b: &mut [B]| {
        a.iter_mut().for_each(first);
        let done = Finished { inner: FinishedInner::Done(a) };
        b.iter_mut().for_each(|x| second(x, &done));
    };
    let Some(team) = team.filter(|t| t.threads() > 1) else {
        alone(a, b);
        return;
    };
    // If a panic in an earlier call poisoned the lock, the slots are still good: a new call
    // number frees them all, and no thread is still inside that call.
    let mut claims = team.claims.lock().unwrap_or_else(|e| e.into_inner());
    let started = Instant::now();
    if claims.policy.start(started) {
        alone(a, b);
        claims.policy.end(started, Instant::now());
        return;
    }
    claims.call += 1;
    let Claims { call, a: slots_a, b: slots_b, arrived, policy } = &mut *claims;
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
    policy.end(started, Instant::now());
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

    /// Workers that see a broadcast open and are late to join it (as if descheduled there)
    /// join it, or the next one, at most once each: never the same broadcast twice, nor the
    /// next one taken for the one they saw.
    #[test]
    fn a_late_worker_joins_each_broadcast_at_most_once() {
        let team = Team::new(3).unwrap();
        team.shared.late.store(true, Ordering::Relaxed);
        let mut joined = 0;
        for round in 0..3000u64 {
            let runs: [AtomicUsize; 3] = Default::default();
            team.broadcast(&|who| {
                runs[who].fetch_add(1, Ordering::SeqCst);
                if who == 0 && round % 3 == 0 {
                    // The caller lingers: the late workers may still find it open.
                    std::thread::sleep(Duration::from_micros(40));
                }
            });
            let runs = runs.map(|r| r.into_inner());
            assert_eq!(runs[0], 1, "round {round}: {runs:?}");
            assert!(runs.iter().all(|&r| r <= 1), "round {round}: a thread ran the task twice: {runs:?}");
            joined += runs[1] + runs[2];
        }
        // The workers did join (late or not), so the pause was exercised.
        assert!(joined > 100, "{joined} joins");
    }

    /// The windows of the policy: with the team at half the cost of the caller alone, the team
    /// runs, with a probe of the caller alone after runs doubling from 8 to 128 windows; when the
    /// team becomes the slower (a busy machine), the caller alone takes over within two windows.
    #[test]
    fn the_policy_keeps_the_faster_way_and_probes_the_other() {
        let mut p = Policy { fixed: None, ..Policy::default() };
        let mut solo_at = Vec::new();
        for w in 0..1000 {
            if p.solo {
                solo_at.push(w);
            }
            p.finish_window(if p.solo { 2.0 } else { 1.0 });
        }
        assert_eq!(solo_at, [1, 10, 27, 60, 125, 254, 383, 512, 641, 770, 899]);
        // Now the team costs four times the caller alone (twice what it was).
        let mut ways = Vec::new();
        for _ in 0..300 {
            ways.push(p.solo);
            p.finish_window(if p.solo { 1.0 } else { 4.0 });
        }
        let first_solo = ways.iter().position(|&s| s).unwrap();
        assert!(first_solo <= 2, "{ways:?}");
        let team_after = ways[first_solo..].iter().filter(|&&s| !s).count();
        assert!((3..=8).contains(&team_after), "{team_after} probes of the team in 300 windows: {ways:?}");
        // Equal costs: the caller alone (the team must gain 5 %).
        let mut p = Policy { fixed: None, ..Policy::default() };
        let mut solo = 0;
        for _ in 0..200 {
            solo += usize::from(p.solo);
            p.finish_window(1.0);
        }
        assert!(solo > 190, "{solo} of 200 windows alone");
    }

    /// A window closes at its first call after [`WINDOW`] and [`WINDOW_CALLS`] calls, costing
    /// its time over its calls; a pause between two calls drops it.
    #[test]
    fn policy_windows_span_calls_and_skip_pauses() {
        let mut p = Policy { fixed: None, ..Policy::default() };
        let t0 = Instant::now();
        let ms = |n: u64| t0 + Duration::from_millis(n);
        // Calls of 0.1 ms every 1 ms: the window of the calls at 0 to 3 ms closes at the call
        // at 4 ms, which starts the next (a probe of the caller alone).
        for k in 0..4 {
            assert!(!p.start(ms(k)));
            p.end(ms(k), ms(k) + Duration::from_micros(100));
        }
        assert_eq!(p.cost[0][0], None);
        assert!(p.start(ms(4)), "the second window probes the caller alone");
        assert_eq!(p.cost[0][0], Some(1e-3));
        p.end(ms(4), ms(4) + Duration::from_micros(100));
        // A pause of 30 ms: the window started at 4 ms is dropped (kept, it would close at the
        // call at 37 ms, at 8.25 ms a call), a new one starts at 34 ms.
        for k in 34..38 {
            assert!(p.start(ms(k)));
            p.end(ms(k), ms(k) + Duration::from_micros(100));
        }
        assert_eq!(p.cost[1][0], None, "the window across the pause was dropped");
        p.start(ms(38));
        assert_eq!(p.cost[1][0], Some(1e-3), "the window after the pause counts");
    }

    /// Phases give the same items, each run once, whichever way the policy takes (here both,
    /// in turn, on a team of 2).
    #[test]
    fn phases_under_the_policy_run_every_item_once() {
        let team = Team::new(2).unwrap();
        team.claims.lock().unwrap().policy.fixed = None;
        let mut ways = [0usize; 2];
        let mut round = 0;
        while round < 4000 || ways.iter().any(|&w| w < 100) {
            assert!(round < 2_000_000, "one way only: {ways:?}");
            round += 1;
            let mut a: Vec<(usize, u32)> = (0..9).map(|k| (k, 0)).collect();
            let mut b = vec![0u64; 2];
            phases(Some(&team), &mut a, &|k| k % 2, &|x| x.1 += 1, &mut b, &|k| k, &|y, all_a| {
                *y = (0..all_a.len()).map(|k| all_a.get(k).0 as u64 * u64::from(all_a.get(k).1)).sum()
            });
            assert!(a.iter().all(|x| x.1 == 1), "round {round}: {a:?}");
            assert_eq!(b, [36, 36]);
            ways[usize::from(team.claims.lock().unwrap().policy.solo)] += 1;
        }
        assert!(ways[0] > 0 && ways[1] > 0, "both ways taken: {ways:?}");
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
