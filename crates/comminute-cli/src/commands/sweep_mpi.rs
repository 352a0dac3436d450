//! `mpirun -np N comminute sweep CONFIG --out DIR`: a sweep over MPI ranks (cargo feature
//! `mpi`). The library does the science ([`comminute_sim::sweep`]); this module moves the work:
//!
//! 1. Rank 0 reads and checks the configuration, stages the output folder and sends the
//!    configuration's text to the other ranks. Every rank checks that its threads fit its
//!    cores, and that it sees the same plan (the same materials).
//! 2. Rank 0 hands out the work as ranks ask for it ([`Schedule`]): the DEM mills the largest
//!    first, then each model task once its mill's DEM is in the cache folder, which all ranks
//!    share (a folder on a shared file system; entries are written atomically). Rank 0 works
//!    too, on a thread of its own, while its main thread answers the others.
//! 3. Rank 0 gathers the mills' summaries and the models' numbers (sent as CBOR, every f64
//!    exact) and writes the outputs with the single-process code ([`SweepPlan::assemble`],
//!    [`super::sweep::write`]): the same `sweep.json`, whatever the number of ranks.
//!
//! A failing condition is reported with its condition while the others finish (the run exits
//! non-zero and writes no outputs; the DEM records that finished are in the cache). A rank
//! that panics aborts the job with its message (`MPI_Abort`); one that dies is reported by the
//! launcher, which ends the job.

use std::collections::VecDeque;
use std::hash::{Hash, Hasher};
use std::path::Path;
use std::sync::mpsc;
use std::time::{Duration, Instant};

use anyhow::{Result, bail};
use comminute_io::materials::MaterialLibrary;
use comminute_io::simulate_config::{parse_simulate_config, read_simulate_config};
use comminute_sim::record::DemRecord;
use comminute_sim::sweep::{
    MillSummary, ModelTask, Outcome, Schedule, SweepPlan, Work, describe_mill, load_cached_dem,
};
use mpi::point_to_point::MatchedReceiveVec;
use mpi::topology::SimpleCommunicator;
use mpi::traits::*;
use serde::{Deserialize, Serialize};

use super::sweep::SweepArgs;
use crate::Global;

/// What a worker tells rank 0: that it is ready, or what its last work gave.
#[derive(Debug, Serialize, Deserialize)]
enum Report {
    /// Ready for work (the first message of each worker).
    Ready,
    /// The DEM of mill `k`: its summary or its error, and the wall time (s).
    Dem { k: usize, result: std::result::Result<MillSummary, String>, wall_s: f64 },
    /// Model task `t`: its numbers or its error.
    Model { t: usize, result: std::result::Result<Outcome, String> },
}

fn encode<T: Serialize>(x: &T) -> Vec<u8> {
    let mut b = Vec::new();
    ciborium::into_writer(x, &mut b).expect("a message encodes");
    b
}

fn decode<T: for<'de> Deserialize<'de>>(b: &[u8]) -> T {
    ciborium::from_reader(b).expect("a message of this program decodes")
}

/// One rank's worker: runs the work it is handed.
struct Worker<'a> {
    plan: &'a SweepPlan,
    lib: &'a MaterialLibrary,
    tasks: Vec<ModelTask>,
    cache: &'a Path,
    threads: usize,
    allow_large: bool,
    pool: rayon::ThreadPool,
    /// The last DEM record this worker ran or loaded (model tasks of one mill come together).
    last: Option<(usize, DemRecord)>,
}

impl<'a> Worker<'a> {
    fn new(plan: &'a SweepPlan, lib: &'a MaterialLibrary, cache: &'a Path, threads: usize, allow_large: bool) -> Self {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("a thread pool");
        Self { plan, lib, tasks: plan.model_tasks(), cache, threads, allow_large, pool, last: None }
    }

    fn work(&mut self, w: &Work) -> Report {
        let plan = self.plan;
        match *w {
            Work::Dem(k) => {
                let t0 = Instant::now();
                let r =
                    self.pool.install(|| plan.run_dem(k, self.cache, self.threads, self.allow_large, &mut |_: f64| {}));
                let result = r.map(|(rec, cached)| {
                    let s = MillSummary::of(&rec, cached);
                    self.last = Some((k, rec));
                    s
                });
                Report::Dem { k, result: result.map_err(|e| e.to_string()), wall_s: t0.elapsed().as_secs_f64() }
            }
            Work::Model(t) => {
                let task = &self.tasks[t];
                let k = plan.task_mill(task);
                if self.last.as_ref().is_none_or(|l| l.0 != k) {
                    self.last = load_cached_dem(&plan.mills[k], self.cache).map(|r| (k, r));
                }
                let result = match &self.last {
                    Some((_, dem)) => self.pool.install(|| plan.solve(self.lib, task, dem)).map_err(|e| e.to_string()),
                    None => Err(format!(
                        "the DEM record of its mill is not in the cache folder {} on this rank: the ranks must share it (a folder on a shared file system)",
                        self.cache.display()
                    )),
                };
                Report::Model { t, result }
            }
            Work::Stop => unreachable!("a stop is not work"),
        }
    }
}

/// Who asked for work: rank 0's own worker thread or another rank.
#[derive(Debug, Clone, Copy)]
enum Who {
    Local,
    Rank(i32),
}

/// Runs the sweep of `a` over the ranks of the MPI job this process belongs to. Rank 0 returns
/// what the command prints, or the error; the other ranks return nothing (also when rank 0
/// reports an error: they stop silently).
pub fn run(global: &Global, a: &SweepArgs) -> Result<String> {
    let Some((universe, threading)) = mpi::initialize_with_threading(mpi::Threading::Funneled) else {
        bail!("MPI was initialised twice");
    };
    let world = universe.world();
    let (rank, size) = (world.rank(), world.size());
    let host = mpi::environment::processor_name().unwrap_or_else(|_| "?".into());
    // A panic anywhere (a worker thread included) ends the whole job with its message.
    std::panic::set_hook(Box::new(move |info| {
        eprintln!("comminute sweep: rank {rank} of {size} on {host} panicked: {info}");
        SimpleCommunicator::world().abort(70)
    }));
    if threading < mpi::Threading::Funneled {
        bail!("the MPI library offers no thread support (MPI_THREAD_FUNNELED is needed)");
    }
    let result = if rank == 0 { root(global, a, &world) } else { follower(global, a, &world).map(|()| String::new()) };
    drop(universe);
    match result {
        // Rank 0 prints the error and exits non-zero, which `mpirun` reports; the others end
        // cleanly so that the launcher does not kill rank 0 before it has printed.
        Err(e) if rank != 0 && e.is::<Quiet>() => Ok(String::new()),
        r => r,
    }
}

/// A rank other than 0 stops because rank 0 reported the error.
#[derive(Debug)]
struct Quiet;

impl std::fmt::Display for Quiet {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("stopped: rank 0 reported the error")
    }
}

impl std::error::Error for Quiet {}

/// Whether every rank is fine (`ok`), by a reduction over them all.
fn all_ok(world: &SimpleCommunicator, ok: bool) -> bool {
    let mine = i32::from(!ok);
    let mut any = 0i32;
    world.all_reduce_into(&mine, &mut any, mpi::collective::SystemOperation::max());
    any == 0
}

/// Why `threads` threads per rank would oversubscribe this machine, if they would (unless
/// `--oversubscribe`): more than the cores this rank may run on (the launcher's binding), or
/// more ranks times threads than the machine's cores.
fn oversubscribed(world: &SimpleCommunicator, threads: usize) -> Option<String> {
    let node = world.split_shared(world.rank());
    let ranks_here = node.size() as usize;
    let mine = std::thread::available_parallelism().map_or(1, |n| n.get());
    // SAFETY: sysconf has no preconditions.
    let online = unsafe { libc::sysconf(libc::_SC_NPROCESSORS_ONLN) }.max(1) as usize;
    let host = mpi::environment::processor_name().unwrap_or_else(|_| "?".into());
    if threads > mine {
        return Some(format!(
            "rank {} on {host} may run on {mine} core(s), fewer than --threads-per-rank {threads}: bind each rank to {threads} cores (mpirun --map-by slot:PE={threads}, Slurm's --cpus-per-task={threads}), or pass --oversubscribe",
            world.rank()
        ));
    }
    if ranks_here * threads > online {
        return Some(format!(
            "{ranks_here} ranks x {threads} thread(s) on {host}, which has {online} cores: launch fewer ranks per machine or fewer threads per rank, or pass --oversubscribe"
        ));
    }
    None
}

/// A fingerprint of a plan (its mills and model tasks), to check that every rank sees the same.
fn fingerprint(plan: &SweepPlan) -> u64 {
    let mut h = std::collections::hash_map::DefaultHasher::new();
    format!("{:?} {:?}", plan.mills, plan.model_tasks()).hash(&mut h);
    h.finish()
}

/// The checks every rank makes before the work: the cores, then the same plan everywhere.
fn check_ranks(world: &SimpleCommunicator, a: &SweepArgs, plan: Option<&SweepPlan>) -> std::result::Result<(), String> {
    let cores = if a.oversubscribe { None } else { oversubscribed(world, a.threads_per_rank as usize) };
    if let Some(why) = &cores {
        eprintln!("comminute sweep: {why}");
    }
    if !all_ok(world, cores.is_none()) {
        return Err("the ranks would oversubscribe their cores (see above)".into());
    }
    // The same plan on every rank: rank 0's fingerprint against each one's.
    let mut root_fp = plan.map_or(0, fingerprint);
    world.process_at_rank(0).broadcast_into(&mut root_fp);
    let same = plan.is_some_and(|p| fingerprint(p) == root_fp);
    if !same {
        eprintln!(
            "comminute sweep: rank {} sees another sweep than rank 0 (its configuration or material files differ: they must be the same files for all ranks)",
            world.rank()
        );
    }
    if !all_ok(world, same) {
        return Err("the ranks do not see the same sweep (see above)".into());
    }
    Ok(())
}

/// Sends rank 0's verdict on the configuration (`ok`) and, when it is fine, its text.
fn share_config(world: &SimpleCommunicator, text: Option<&str>) -> Option<String> {
    let root = world.process_at_rank(0);
    let mut len: u64 = text.map_or(u64::MAX, |t| t.len() as u64);
    root.broadcast_into(&mut len);
    if len == u64::MAX {
        return None;
    }
    let mut bytes = text.map_or_else(|| vec![0u8; len as usize], |t| t.as_bytes().to_vec());
    root.broadcast_into(&mut bytes[..]);
    Some(String::from_utf8(bytes).expect("rank 0 sent UTF-8"))
}

fn follower(global: &Global, a: &SweepArgs, world: &SimpleCommunicator) -> Result<()> {
    let Some(text) = share_config(world, None) else { return Err(Quiet.into()) };
    let plan = parse_simulate_config(&a.config, &text)
        .map_err(anyhow::Error::from)
        .and_then(|cfg| Ok(SweepPlan::new(&cfg, global.library()?)?));
    if let Err(e) = &plan {
        eprintln!("comminute sweep: rank {}: {e:#}", world.rank());
    }
    if check_ranks(world, a, plan.as_ref().ok()).is_err() {
        return Err(Quiet.into());
    }
    let plan = plan?;
    let cache = super::sweep::cache_dir(a);
    let mut worker = Worker::new(&plan, global.library()?, &cache, a.threads_per_rank as usize, a.allow_large);
    let root = world.process_at_rank(0);
    let mut report = Report::Ready;
    loop {
        root.send(&encode(&report)[..]);
        let (bytes, _) = root.receive_vec::<u8>();
        let work: Work = decode(&bytes);
        if work == Work::Stop {
            return Ok(());
        }
        report = worker.work(&work);
    }
}

fn root(global: &Global, a: &SweepArgs, world: &SimpleCommunicator) -> Result<String> {
    let t0 = Instant::now();
    let size = world.size() as usize;
    // The configuration, the plan and the staged output, before anything is sent.
    let prepared = (|| -> Result<_> {
        let cfg = read_simulate_config(&a.config)?;
        let plan = SweepPlan::new(&cfg, global.library()?)?;
        let od = super::sweep::stage(global, a)?;
        let cache = super::sweep::cache_dir(a);
        std::fs::create_dir_all(&cache).map_err(|e| anyhow::anyhow!("{}: creating: {e}", cache.display()))?;
        Ok((plan, od, cache))
    })();
    let (plan, od, cache) = match prepared {
        Ok(p) => {
            share_config(world, Some(&p.0.config.text));
            p
        }
        Err(e) => {
            share_config(world, None);
            return Err(e);
        }
    };
    if let Err(why) = check_ranks(world, a, Some(&plan)) {
        bail!("{why}");
    }
    let lib = global.library()?;
    let tasks = plan.model_tasks();
    let talk = !(a.quiet || global.json);
    if talk {
        super::sweep::warn_unrunnable(&plan);
        eprintln!(
            "sweep: {} grid points, {} mills (DEM), {} model runs, over {size} MPI ranks x {} thread(s)",
            plan.points.len(),
            plan.mills.len(),
            tasks.len(),
            a.threads_per_rank
        );
    }
    let mut schedule = Schedule::new(&plan);
    let mut mills: Vec<std::result::Result<MillSummary, String>> = vec![Err("not run".into()); plan.mills.len()];
    let mut outcomes: Vec<std::result::Result<Outcome, String>> = vec![Err("not run".into()); tasks.len()];
    let (to_local, local_work) = mpsc::channel::<Work>();
    let (local_report, from_local) = mpsc::channel::<Report>();
    let threads = a.threads_per_rank as usize;
    std::thread::scope(|s| {
        // Rank 0's own worker: no MPI calls off the main thread (MPI_THREAD_FUNNELED).
        let (plan, cache) = (&plan, &cache);
        s.spawn(move || {
            let mut w = Worker::new(plan, lib, cache, threads, a.allow_large);
            let _ = local_report.send(Report::Ready);
            while let Ok(work) = local_work.recv() {
                if work == Work::Stop {
                    break;
                }
                if local_report.send(w.work(&work)).is_err() {
                    break;
                }
            }
        });
        let mut idle: VecDeque<Who> = VecDeque::new();
        let (mut stopped, mut dems_done) = (0usize, 0usize);
        while stopped < size {
            let (who, report) = if let Some(probed) = world.any_process().immediate_matched_probe() {
                let (bytes, status) = probed.matched_receive_vec::<u8>();
                (Who::Rank(status.source_rank()), decode::<Report>(&bytes))
            } else if let Ok(r) = from_local.try_recv() {
                (Who::Local, r)
            } else {
                std::thread::sleep(Duration::from_millis(1));
                continue;
            };
            let rank_of = |w: Who| match w {
                Who::Local => 0,
                Who::Rank(r) => r,
            };
            match report {
                Report::Ready => {}
                Report::Dem { k, result, wall_s } => {
                    dems_done += 1;
                    for t in schedule.dem_finished(k, result.is_ok()) {
                        outcomes[t] = Err("the DEM of its mill failed".into());
                    }
                    let mill = describe_mill(&plan.mills[k]);
                    match &result {
                        Ok(m) if talk => eprintln!(
                            "sweep: DEM {dems_done}/{} on rank {}: {mill}: {}",
                            plan.mills.len(),
                            rank_of(who),
                            if m.cached {
                                "from the cache".to_string()
                            } else {
                                format!("{} balls, {wall_s:.1} s", m.n_balls)
                            }
                        ),
                        Err(e) if talk => eprintln!("sweep: DEM of {mill} failed on rank {}: {e}", rank_of(who)),
                        _ => {}
                    }
                    mills[k] = result;
                }
                Report::Model { t, result } => {
                    schedule.model_finished();
                    if let (Err(e), true) = (&result, talk) {
                        eprintln!(
                            "sweep: model of {} failed on rank {}: {e}",
                            plan.describe_task(&tasks[t]),
                            rank_of(who)
                        );
                    }
                    outcomes[t] = result;
                }
            }
            idle.push_back(who);
            while let Some(&w) = idle.front() {
                let Some(work) = schedule.next_work() else { break };
                idle.pop_front();
                stopped += usize::from(work == Work::Stop);
                match w {
                    Who::Local => {
                        let _ = to_local.send(work);
                    }
                    Who::Rank(r) => world.process_at_rank(r).send(&encode(&work)[..]),
                }
            }
        }
    });
    let outcomes: Vec<(ModelTask, std::result::Result<Outcome, String>)> = tasks.into_iter().zip(outcomes).collect();
    let sweep = plan.assemble(&mills, &outcomes, t0.elapsed().as_secs_f64())?;
    super::sweep::write(global, a, &plan, &sweep, od, t0)
}
