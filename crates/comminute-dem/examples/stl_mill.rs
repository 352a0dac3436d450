//! The standard lab mill (0.30 x 0.30 m, 467 balls of 25 mm, J = 0.30, 68 % of critical, 8
//! square lifters 10 x 10 mm) on the analytic drum and on the STL drum of the LIGGGHTS reference,
//! side by side: power (torque and dissipation), collision frequencies and speed.
//!
//! `cargo run --release -p comminute-dem --example stl_mill -- PATH [warmup_revs] [measure_revs] [edem|liggghts]`
//!
//! PATH is the reference STL, e.g. `../shared/benchmarks/liggghts/meshes/mill_D300_L300_8sq10.stl`
//! (metres, drum axis +y through the origin, first lifter at +x: the analytic drum's frame at
//! `theta = 0`). Both runs use the same procedure as `mill::run_mill` (settling in the still drum,
//! warm-up at speed, a measuring window); the STL run replaces the drum's analytic walls by the
//! mesh, turning with the drum ([`Drum::without_walls`] + [`MeshWall::rotating`]).

use std::time::Instant;

use comminute_dem::contact::RollingModel;
use comminute_dem::events::CollisionEvent;
use comminute_dem::mesh::{MeshWall, TriMesh};
use comminute_dem::mill::MillSpec;
use comminute_dem::spectrum::{AngularHistogram, Spectrum, SpectrumOptions};
use comminute_dem::walls::Drum;
use comminute_dem::world::{DrumState, World};

struct Outcome {
    power_torque_w: f64,
    power_torque_no_rolling_w: f64,
    power_dissipation_w: f64,
    power_wall_work_w: f64,
    mean_contacts: [f64; 2],
    spectrum: Spectrum,
    toe_shoulder_deg: Option<(f64, f64)>,
    particle_steps_per_s: f64,
    wall_s: f64,
}

/// `run_mill`'s procedure on a world built by the caller.
fn run(spec: &MillSpec, mut w: World) -> Outcome {
    let dt = w.dt;
    let omega = spec.omega();
    let rev_s = std::f64::consts::TAU / omega;
    let steps = |s: f64| (s / dt).ceil() as u64;
    w.run(steps(spec.settle_s)).expect("settles");
    if let Some(d) = &mut w.drum {
        d.omega = omega;
    }
    let t0 = Instant::now();
    let s0 = w.steps;
    w.run(steps(spec.warmup_revolutions * rev_s)).expect("warms up");
    w.take_events();
    w.reset_totals();
    w.shell_histogram = Some(AngularHistogram::new(360).unwrap());
    let window_start = w.time;
    let mut events: Vec<CollisionEvent> = Vec::new();
    let mut left = steps(spec.measure_revolutions * rev_s);
    while left > 0 {
        let k = left.min(1024);
        w.run(k).expect("runs");
        left -= k;
        events.extend(w.take_events().into_iter().filter(|e| e.e_normal_j >= spec.cutoff_j * 1e-3));
    }
    let wall_s = t0.elapsed().as_secs_f64();
    let mut opts = SpectrumOptions::new(window_start, w.time + 0.5 * dt);
    opts.cutoff_j = spec.cutoff_j;
    let tot = w.totals;
    Outcome {
        power_torque_w: -(tot.drum_torque_integral / tot.time) * omega,
        power_torque_no_rolling_w: -(tot.drum_torque_integral_no_rolling / tot.time) * omega,
        power_dissipation_w: (tot.e_normal + tot.e_tangential + tot.e_rolling) / tot.time,
        power_wall_work_w: tot.wall_work / tot.time,
        mean_contacts: [
            tot.pair_contact_steps as f64 / tot.steps as f64,
            tot.wall_contact_steps as f64 / tot.steps as f64,
        ],
        spectrum: Spectrum::from_events(&events, &opts).expect("spectrum"),
        toe_shoulder_deg: w.shell_histogram.as_ref().and_then(|h| h.smoothed(2).toe_shoulder(0.10)),
        particle_steps_per_s: (w.len() as u64 * (w.steps - s0)) as f64 / wall_s,
        wall_s,
    }
}

fn print(name: &str, o: &Outcome) {
    let s = &o.spectrum;
    println!("{name}:");
    println!(
        "  power: torque {:.2} W (without the rolling reaction {:.2} W, wall work {:.2} W), dissipation {:.2} W",
        o.power_torque_w, o.power_torque_no_rolling_w, o.power_wall_work_w, o.power_dissipation_w
    );
    println!(
        "  collisions/s >= {} J: ball-ball {:.0} (median {:.3e} J), ball-wall {:.0} (median {:.3e} J)",
        s.cutoff_j,
        s.ball_ball.frequency_per_s,
        s.ball_ball.median_energy_j.unwrap_or(f64::NAN),
        s.ball_wall.frequency_per_s,
        s.ball_wall.median_energy_j.unwrap_or(f64::NAN)
    );
    println!(
        "  mean contacts: ball-ball {:.1}, ball-wall {:.1}; toe/shoulder {:?} deg",
        o.mean_contacts[0], o.mean_contacts[1], o.toe_shoulder_deg
    );
    println!("  speed: {:.3e} particle-steps/s ({:.1} s of warm-up + measurement)", o.particle_steps_per_s, o.wall_s);
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let Some(path) = args.get(1) else {
        eprintln!("usage: stl_mill PATH_TO_STL [warmup_revs] [measure_revs] [edem|liggghts]");
        std::process::exit(2);
    };
    let warm: f64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1.0);
    let measure: f64 = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(1.0);
    let rolling = match args.get(4).map(String::as_str) {
        Some("liggghts") => RollingModel::Liggghts,
        _ => RollingModel::Edem,
    };
    let spec = MillSpec { warmup_revolutions: warm, measure_revolutions: measure, rolling, ..MillSpec::default() };
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("reading {path}: {e}"));
    let t = Instant::now();
    // Grid: 10 mm cells reaching a ball radius (one cell per query).
    let mesh = TriMesh::from_stl_bytes(&bytes, 1.0)
        .and_then(|m| m.with_grid(0.010, 0.5 * spec.ball_diameter_m))
        .expect("a valid STL");
    let (lo, hi) = mesh.bounds();
    println!(
        "{path}: {} triangles, {} patches, bounds {lo:.4} .. {hi:.4} m, grid cell {:.1} mm, built in {:.1} ms",
        mesh.len(),
        mesh.patches(),
        mesh.cell_size() * 1e3,
        t.elapsed().as_secs_f64() * 1e3
    );
    println!(
        "lab mill: {} balls, {:.2} rpm, dt {:.3e} s, settle {} s, warm-up {warm} rev, measure {measure} rev, rolling {}",
        spec.ball_count(),
        spec.omega() * 60.0 / std::f64::consts::TAU,
        spec.time_step(),
        spec.settle_s,
        spec.rolling.name()
    );
    let analytic = run(&spec, spec.build().expect("the mill builds"));
    print("analytic drum", &analytic);
    let mut w = spec.build().expect("the mill builds");
    let drum = Drum::smooth(spec.diameter_m, spec.length_m).expect("drum").without_walls();
    w.drum = Some(DrumState { drum, theta: 0.0, omega: 0.0 });
    w.meshes.push(MeshWall::rotating(mesh));
    let stl = run(&spec, w);
    print("STL drum", &stl);
    println!(
        "STL / analytic: power (torque) {:.3}, ball-ball collisions {:.3}, ball-wall collisions {:.3}, speed {:.3}",
        stl.power_torque_w / analytic.power_torque_w,
        stl.spectrum.ball_ball.frequency_per_s / analytic.spectrum.ball_ball.frequency_per_s,
        stl.spectrum.ball_wall.frequency_per_s / analytic.spectrum.ball_wall.frequency_per_s,
        stl.particle_steps_per_s / analytic.particle_steps_per_s
    );
}
