//! Studies over MPI ranks (cargo feature `mpi`): `mpirun -np N comminute sweep CONFIG --out
//! DIR` and `mpirun -np N comminute validate ct13`. The library does the science
//! ([`comminute_sim::sweep`]); this module moves the work:
//!
//! 1. Rank 0 reads and checks the inputs and stages the output folder, then tells the other
//!    ranks whether to go on (with a sweep's configuration text). Every rank checks that its
//!    threads fit its cores, and that it sees the same work (the same mills and materials).
//! 2. Rank 0 hands out the work as ranks ask for it ([`Schedule`]): the DEM mills the largest
//!    first, then each model task of a sweep once its mill's DEM is in the cache folder, which
//!    all ranks share (a folder on a shared file system; entries are written atomically). Rank
//!    0 works too, on a thread of its own, while its main thread answers the others.
//! 3. Rank 0 gathers the mills' summaries and the models' numbers (sent as CBOR, every f64
//!    exact) and writes the outputs with the single-process code ([`SweepPlan::assemble`],
//!    [`super::sweep::write`]; `validate` goes on from the cache): the same outputs, whatever
//!    the number of ranks.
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
use comminute_io::simulate_config::{MillToml, parse_simulate_config, read_simulate_config};
use comminute_sim::record::DemRecord;
use comminute_sim::sweep::{
    MillSummary, ModelTask, Outcome, Schedule, SweepPlan, Work, cached_dem_on, describe_mill, largest_first,
    load_cached_dem,
};
use mpi::point_to_point::MatchedReceiveVec;
use mpi::topology::SimpleCommunicator;
use mpi::traits::*;
use serde::{Deserialize, Serialize};

use super::mpi_args::MpiArgs;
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

/// The work of a study: its DEM mills and, for a sweep, its model tasks.
struct Farm<'a> {
    mills: &'a [MillToml],
    /// A sweep's plan and library (`None` for `validate`, which has no model tasks).
    sweep: Option<(&'a SweepPlan, &'a MaterialLibrary)>,
    /// The sweep's model tasks ([`SweepPlan::model_tasks`]), once.
    tasks: Vec<ModelTask>,
    cache: &'a Path,
    threads: usize,
    allow_large: bool,
}

impl<'a> Farm<'a> {
    fn new(
        mills: &'a [MillToml],
        sweep: Option<(&'a SweepPlan, &'a MaterialLibrary)>,
        cache: &'a Path,
        threads: usize,
        allow_large: bool,
    ) -> Self {
        let tasks = sweep.map_or_else(Vec::new, |(p, _)| p.model_tasks());
        Self { mills, sweep, tasks, cache, threads, allow_large }
    }

    fn schedule(&self) -> Schedule {
        let task_mill = self.sweep.map_or_else(Vec::new, |(p, _)| self.tasks.iter().map(|t| p.task_mill(t)).collect());
        Schedule::from_parts(largest_first(self.mills), self.mills.len(), task_mill)
    }

    /// A fingerprint of the work (its mills and model tasks), to check that every rank sees the
    /// same.
    fn fingerprint(&self) -> u64 {
        let mut h = std::collections::hash_map::DefaultHasher::new();
        format!("{:?} {:?}", self.mills, self.tasks).hash(&mut h);
        h.finish()
    }
}

/// One rank's worker: runs the work it is handed.
struct Worker<'a> {
    farm: &'a Farm<'a>,
    pool: rayon::ThreadPool,
    /// The last DEM record this worker ran or loaded (model tasks of one mill come together).
    last: Option<(usize, DemRecord)>,
}

impl<'a> Worker<'a> {
    fn new(farm: &'a Farm<'a>) -> Self {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(farm.threads).build().expect("a thread pool");
        Self { farm, pool, last: None }
    }

    fn work(&mut self, w: &Work) -> Report {
        let f = self.farm;
        match *w {
            Work::Dem(k) => {
                let t0 = Instant::now();
                let r = self
                    .pool
                    .install(|| cached_dem_on(&f.mills[k], f.cache, f.threads, f.allow_large, &mut |_: f64| {}));
                let result = r.map(|(rec, cached)| {
                    let s = MillSummary::of(&rec, cached);
                    // Only a sweep's models read the record again.
                    if f.sweep.is_some() {
                        self.last = Some((k, rec));
                    }
                    s
                });
                Report::Dem { k, result: result.map_err(|e| e.to_string()), wall_s: t0.elapsed().as_secs_f64() }
            }
            Work::Model(t) => {
                let (plan, lib) = f.sweep.expect("model tasks belong to a sweep");
                let task = &f.tasks[t];
                let k = plan.task_mill(task);
                if self.last.as_ref().is_none_or(|l| l.0 != k) {
                    self.last = load_cached_dem(&f.mills[k], f.cache).map(|r| (k, r));
                }
                let result = match &self.last {
                    Some((_, dem)) => self.pool.install(|| plan.solve(lib, task, dem)).map_err(|e| e.to_string()),
                    None => Err(format!(
                        "the DEM record of its mill is not in the cache folder {} on this rank: the ranks must share it (a folder on a shared file system)",
                        f.cache.display()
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

/// What the work of a study gave: the summary of each mill's DEM (or its error) and the
/// outcome of each model task (or its error).
type Gathered = (Vec<std::result::Result<MillSummary, String>>, Vec<std::result::Result<Outcome, String>>);

/// Rank 0: hands out the work of `farm` and gathers what it gives, telling stderr (`talk`) of
/// each DEM and each failure.
fn serve(world: &SimpleCommunicator, farm: &Farm<'_>, talk: bool) -> Gathered {
    let size = world.size() as usize;
    let tasks = &farm.tasks;
    let mut schedule = farm.schedule();
    let mut mills: Vec<std::result::Result<MillSummary, String>> = vec![Err("not run".into()); farm.mills.len()];
    let mut outcomes: Vec<std::result::Result<Outcome, String>> = vec![Err("not run".into()); tasks.len()];
    let (to_local, local_work) = mpsc::channel::<Work>();
    let (local_report, from_local) = mpsc::channel::<Report>();
    std::thread::scope(|s| {
        // Rank 0's own worker: no MPI calls off the main thread (MPI_THREAD_FUNNELED).
        s.spawn(move || {
            let mut w = Worker::new(farm);
            let _ = local_report.send(Report::Ready);
            while let Ok(work) = local_work.recv() {
                if work == Work::Stop || local_report.send(w.work(&work)).is_err() {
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
            let rank = match who {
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
                    let mill = describe_mill(&farm.mills[k]);
                    match &result {
                        Ok(m) if talk => eprintln!(
                            "DEM {dems_done}/{} on rank {rank}: {mill}: {}",
                            farm.mills.len(),
                            if m.cached {
                                "from the cache".to_string()
                            } else {
                                format!("{} balls, {wall_s:.1} s", m.n_balls)
                            }
                        ),
                        Err(e) if talk => eprintln!("DEM of {mill} failed on rank {rank}: {e}"),
                        _ => {}
                    }
                    mills[k] = result;
                }
                Report::Model { t, result } => {
                    schedule.model_finished();
                    if let (Err(e), true, Some((plan, _))) = (&result, talk, farm.sweep) {
                        eprintln!("model of {} failed on rank {rank}: {e}", plan.describe_task(&tasks[t]));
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
    (mills, outcomes)
}

/// A rank other than 0: asks rank 0 for work and does it until told to stop.
fn follow(world: &SimpleCommunicator, farm: &Farm<'_>) {
    let mut worker = Worker::new(farm);
    let root = world.process_at_rank(0);
    let mut report = Report::Ready;
    loop {
        root.send(&encode(&report)[..]);
        let (bytes, _) = root.receive_vec::<u8>();
        let work: Work = decode(&bytes);
        if work == Work::Stop {
            return;
        }
        report = worker.work(&work);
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

/// Starts MPI for `command`, runs `body` with the world communicator, and ends MPI. A panic on
/// any thread aborts the job with its message. Ranks other than 0 that stop because rank 0
/// reported an error ([`Quiet`]) end cleanly, so that the launcher does not kill rank 0 before
/// it has printed.
fn with_mpi<T: Default>(command: &str, body: impl FnOnce(&SimpleCommunicator) -> Result<T>) -> Result<T> {
    let Some((universe, threading)) = mpi::initialize_with_threading(mpi::Threading::Funneled) else {
        bail!("MPI was initialised twice");
    };
    let world = universe.world();
    let (rank, size) = (world.rank(), world.size());
    let host = mpi::environment::processor_name().unwrap_or_else(|_| "?".into());
    let command = command.to_string();
    std::panic::set_hook(Box::new(move |info| {
        eprintln!("comminute {command}: rank {rank} of {size} on {host} panicked: {info}");
        SimpleCommunicator::world().abort(70)
    }));
    if threading < mpi::Threading::Funneled {
        bail!("the MPI library offers no thread support (MPI_THREAD_FUNNELED is needed)");
    }
    let result = body(&world);
    drop(universe);
    match result {
        Err(e) if rank != 0 && e.is::<Quiet>() => Ok(T::default()),
        r => r,
    }
}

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

/// The checks every rank makes before the work: the cores, then the same work everywhere
/// (`farm`: `None` where this rank could not read its inputs).
fn check_ranks(world: &SimpleCommunicator, m: &MpiArgs, farm: Option<&Farm<'_>>) -> Result<()> {
    let cores = if m.oversubscribe { None } else { oversubscribed(world, m.threads_per_rank as usize) };
    if let Some(why) = &cores {
        eprintln!("comminute: {why}");
    }
    if !all_ok(world, cores.is_none()) {
        bail!("the ranks would oversubscribe their cores (see above)");
    }
    // The same work on every rank: rank 0's fingerprint against each one's.
    let mut root_fp = farm.map_or(0, Farm::fingerprint);
    world.process_at_rank(0).broadcast_into(&mut root_fp);
    let same = farm.is_some_and(|f| f.fingerprint() == root_fp);
    if !same {
        eprintln!(
            "comminute: rank {} sees other work than rank 0 (its configuration or material files differ: they must be the same files for all ranks)",
            world.rank()
        );
    }
    if !all_ok(world, same) {
        bail!("the ranks do not see the same work (see above)");
    }
    Ok(())
}

/// Sends rank 0's verdict on its inputs (`None`: it failed, the others stop) and, when they are
/// fine, a text (a sweep's configuration).
fn share(world: &SimpleCommunicator, text: Option<&str>) -> Option<String> {
    let root = world.process_at_rank(0);
    let mut len: u64 = text.map_or(u64::MAX, |t| t.len() as u64);
    root.broadcast_into(&mut len);
    if len == u64::MAX {
        return None;
    }
    let mut bytes = text.map_or_else(|| vec![0u8; len as usize], |t| t.as_bytes().to_vec());
    // An empty buffer is not a valid broadcast (OpenMPI: MPI_ERR_ARG).
    if len > 0 {
        root.broadcast_into(&mut bytes[..]);
    }
    Some(String::from_utf8(bytes).expect("rank 0 sent UTF-8"))
}

/// `comminute sweep` over the ranks of the MPI job this process belongs to. Rank 0 returns what
/// the command prints, or the error; the other ranks return nothing (also when rank 0 reports
/// an error: they stop silently).
pub fn sweep(global: &Global, a: &SweepArgs) -> Result<String> {
    with_mpi(
        "sweep",
        |world| if world.rank() == 0 { sweep_root(global, a, world) } else { sweep_follower(global, a, world) },
    )
}

fn sweep_follower(global: &Global, a: &SweepArgs, world: &SimpleCommunicator) -> Result<String> {
    let Some(text) = share(world, None) else { return Err(Quiet.into()) };
    let lib = global.library()?;
    let plan = parse_simulate_config(&a.config, &text)
        .map_err(anyhow::Error::from)
        .and_then(|cfg| Ok(SweepPlan::new(&cfg, lib)?));
    if let Err(e) = &plan {
        eprintln!("comminute sweep: rank {}: {e:#}", world.rank());
    }
    let cache = super::sweep::cache_dir(a);
    let threads = a.mpi.threads_per_rank as usize;
    let farm = plan.as_ref().ok().map(|p| Farm::new(&p.mills, Some((p, lib)), &cache, threads, a.allow_large));
    if check_ranks(world, &a.mpi, farm.as_ref()).is_err() {
        return Err(Quiet.into());
    }
    follow(world, farm.as_ref().expect("checked with the others"));
    Ok(String::new())
}

fn sweep_root(global: &Global, a: &SweepArgs, world: &SimpleCommunicator) -> Result<String> {
    let t0 = Instant::now();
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
            share(world, Some(&p.0.config.text));
            p
        }
        Err(e) => {
            share(world, None);
            return Err(e);
        }
    };
    let lib = global.library()?;
    let farm = Farm::new(&plan.mills, Some((&plan, lib)), &cache, a.mpi.threads_per_rank as usize, a.allow_large);
    check_ranks(world, &a.mpi, Some(&farm))?;
    let talk = !(a.quiet || global.json);
    if talk {
        super::sweep::warn_unrunnable(&plan);
        eprintln!(
            "sweep: {} grid points, {} mills (DEM), {} model runs, over {} MPI ranks x {} thread(s)",
            plan.points.len(),
            plan.mills.len(),
            farm.tasks.len(),
            world.size(),
            a.mpi.threads_per_rank
        );
    }
    let (mills, outcomes) = serve(world, &farm, talk);
    let outcomes: Vec<(ModelTask, std::result::Result<Outcome, String>)> =
        farm.tasks.iter().cloned().zip(outcomes).collect();
    let sweep = plan.assemble(&mills, &outcomes, t0.elapsed().as_secs_f64())?;
    super::sweep::write(global, a, &plan, &sweep, od, t0)
}

/// Each mill's DEM record, with whether it was in the cache before the run.
pub type DemRuns = Vec<(DemRecord, bool)>;

/// The DEM runs of a study that goes on in rank 0 alone (`validate ct13`): the ranks run
/// `mills` into the shared cache folder `cache`, the largest first. On rank 0, `prepare` runs
/// first (it stages the output; its error stops every rank) and the result is what it gave and
/// each mill's record (read back from the cache) with whether it was there before the run; the
/// other ranks get `None` and have nothing more to do. A mill that fails fails the study.
/// `talk`: the study's name, to tell stderr of the runs (`None`: quiet).
pub fn dem_runs<T>(
    m: &MpiArgs,
    mills: &[MillToml],
    cache: &Path,
    talk: Option<&str>,
    prepare: impl FnOnce() -> Result<T>,
) -> Result<Option<(T, DemRuns)>> {
    with_mpi("validate", |world| {
        let farm = Farm::new(mills, None, cache, m.threads_per_rank as usize, false);
        if world.rank() != 0 {
            share(world, None).ok_or(Quiet)?;
            if check_ranks(world, m, Some(&farm)).is_err() {
                return Err(Quiet.into());
            }
            follow(world, &farm);
            return Ok(None);
        }
        let prepared = prepare().and_then(|t| {
            std::fs::create_dir_all(cache).map_err(|e| anyhow::anyhow!("{}: creating: {e}", cache.display()))?;
            Ok(t)
        });
        share(world, prepared.as_ref().ok().map(|_| ""));
        let t = prepared?;
        check_ranks(world, m, Some(&farm))?;
        if let Some(what) = talk {
            eprintln!(
                "{what}: {} DEM mills over {} MPI ranks x {} thread(s)",
                mills.len(),
                world.size(),
                m.threads_per_rank
            );
        }
        let (summaries, _) = serve(world, &farm, talk.is_some());
        let mut dems = Vec::with_capacity(mills.len());
        for (mill, s) in mills.iter().zip(summaries) {
            let s = s.map_err(|e| anyhow::anyhow!("{}: {e}", describe_mill(mill)))?;
            let rec = load_cached_dem(mill, cache).ok_or_else(|| {
                anyhow::anyhow!("{}: the DEM record is not in the cache {}", describe_mill(mill), cache.display())
            })?;
            dems.push((rec, s.cached));
        }
        Ok(Some((t, dems)))
    })
}
