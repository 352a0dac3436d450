//! The cost of a time step of the running lab mill, for comparing versions of the engine on a
//! noisy machine: the wall-clock throughput of a shared 2-core machine moves by tens of percent
//! from minute to minute, the instruction count of the same steps does not.
//!
//! ```text
//! cargo run --release -p comminute-dem --example step_cost -- prep [analytic|stl] FILE.json
//! cargo run --release -p comminute-dem --example step_cost -- run FILE.json STEPS [THREADS]
//! ```
//!
//! `prep` builds the standard lab mill (LIGGGHTS rolling, dt 7.5e-6 s; `stl`: on the reference's
//! triangle drum, read from `../shared/benchmarks/liggghts/meshes/`; `d900`: the 0.9 m x 0.3 m
//! mill of 4,199 balls), settles it for 0.3 s, spins
//! it for 0.2 s and writes the world (a checkpoint) to `FILE.json`. `run` reads it back, advances
//! `STEPS` steps and prints the throughput and the normal dissipation (the same for every version
//! that keeps the trajectory). Instructions per step, with valgrind (the difference of two runs
//! removes the cost of reading the file):
//!
//! ```text
//! valgrind --tool=callgrind --callgrind-out-file=/dev/null target/release/examples/step_cost run F.json 1000
//! valgrind --tool=callgrind --callgrind-out-file=/dev/null target/release/examples/step_cost run F.json 0
//! ```

use comminute_dem::contact::RollingModel;
use comminute_dem::mesh::TriMesh;
use comminute_dem::mill::MillSpec;
use comminute_dem::world::World;

const REFERENCE_STL: &str =
    concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/benchmarks/liggghts/meshes/mill_D300_L300_8sq10.stl");

fn usage() -> ! {
    eprintln!("usage: step_cost prep [analytic|stl|d900] FILE.json | step_cost run FILE.json STEPS [THREADS]");
    std::process::exit(2)
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.first().map(String::as_str) {
        Some("prep") if args.len() == 3 => {
            let mut spec = MillSpec { rolling: RollingModel::Liggghts, dt_s: Some(7.5e-6), ..MillSpec::default() };
            match args[1].as_str() {
                "analytic" => {}
                "d900" => spec.diameter_m = 0.9,
                "stl" => {
                    let bytes = std::fs::read(REFERENCE_STL).unwrap_or_else(|e| panic!("{REFERENCE_STL}: {e}"));
                    spec.drum_mesh = Some(TriMesh::from_stl_bytes(&bytes, 1.0).expect("the reference STL parses"));
                }
                _ => usage(),
            }
            let mut w = spec.build().expect("the lab mill builds");
            w.run((0.3 / w.dt).ceil() as u64).expect("the balls settle");
            if let Some(d) = &mut w.drum {
                d.omega = spec.omega();
            }
            w.run((0.2 / w.dt).ceil() as u64).expect("the mill spins up");
            let text = serde_json::to_string(&w).expect("the world serialises");
            std::fs::write(&args[2], text).unwrap_or_else(|e| panic!("{}: {e}", args[2]));
        }
        Some("run") if (3..=4).contains(&args.len()) => {
            let text = std::fs::read_to_string(&args[1]).unwrap_or_else(|e| panic!("{}: {e}", args[1]));
            let mut w: World = serde_json::from_str(&text).expect("a world written by `prep`");
            let steps: u64 = args[2].parse().unwrap_or_else(|_| usage());
            let threads: usize = args.get(3).map_or(Ok(1), |t| t.parse()).unwrap_or_else(|_| usage());
            w.set_threads(threads).expect("the threads start");
            let t0 = std::time::Instant::now();
            w.run(steps).expect("the mill runs");
            let wall = t0.elapsed().as_secs_f64();
            println!(
                "{} balls, {steps} steps on {threads} thread(s): {:.4e} particle-steps/s; normal dissipation {:.9e} J",
                w.len(),
                w.len() as f64 * steps as f64 / wall.max(1e-12),
                w.totals.e_normal
            );
        }
        _ => usage(),
    }
}
