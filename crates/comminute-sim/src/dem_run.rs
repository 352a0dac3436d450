//! DEM runs of a mill or a scene as the front ends report them: a `[mill]` table to its spec
//! (with its STL drum read), and the summaries of a mill's and a scene's run (what
//! `comminute dem mill` / `dem run` print with `--json` and write as `summary.json`).

use std::path::Path;

use comminute_dem::mesh::TriMesh;
use comminute_dem::mill::{MillResult, MillSpec};
use comminute_dem::scene::{SceneResult, SceneSpec};
use comminute_dem::spectrum::Spectrum;
use comminute_io::simulate_config::MillToml;
use serde_json::json;

use crate::error::{Result, SimError};

/// Reads an STL drum (`scale` m per unit) for [`MillSpec::drum_mesh`].
pub fn read_drum_stl(path: &Path, scale: f64) -> Result<TriMesh> {
    let bytes =
        std::fs::read(path).map_err(|e| SimError::Input(format!("reading the drum STL {}: {e}", path.display())))?;
    TriMesh::from_stl_bytes(&bytes, scale)
        .map_err(|e| SimError::Input(format!("{}: not a valid STL drum: {e}", path.display())))
}

/// The `[mill]` table of a run as its summary records it: the keys and values of the table
/// (`ball_mm`, which keeps its default beside a mix, left out).
pub fn mill_table_json(m: &MillToml) -> serde_json::Value {
    let mut mill_json = serde_json::to_value(m).expect("a mill table is plain data");
    if m.ball_sizes_mm.is_some()
        && let Some(t) = mill_json.as_object_mut()
    {
        t.remove("ball_mm");
    }
    mill_json
}

/// Records an STL drum in a summary's mill table: the path, the scale and the triangle count, in
/// place of the liner's keys.
fn record_drum_stl(mill_json: &mut serde_json::Value, path: &Path, scale: f64, mesh: &TriMesh) {
    if let Some(t) = mill_json.as_object_mut() {
        for k in [
            "liner",
            "lifters",
            "lifter_count",
            "lifter_height_mm",
            "lifter_width_mm",
            "lifter_top_width_mm",
            "lifter_face_angle_deg",
        ] {
            t.remove(k);
        }
        t.insert("drum_stl".into(), json!(path.display().to_string()));
        t.insert("stl_scale_m_per_unit".into(), json!(scale));
        t.insert("drum_stl_triangles".into(), json!(mesh.len()));
    }
}

/// The DEM spec of a `[mill]` table on `threads` threads (at least one), with its STL drum read
/// when it has one, and the table as the run's summary records it ([`mill_table_json`], the
/// drum's file in place of the liner's keys).
pub fn mill_spec(m: &MillToml, threads: usize, allow_large: bool) -> Result<(MillSpec, serde_json::Value)> {
    let mut spec = m.spec();
    spec.threads = threads.max(1);
    spec.allow_large = allow_large;
    let mut mill_json = mill_table_json(m);
    if let Some(p) = &m.drum_stl {
        let mesh = read_drum_stl(p, m.stl_scale_m_per_unit)?;
        record_drum_stl(&mut mill_json, p, m.stl_scale_m_per_unit, &mesh);
        spec.drum_mesh = Some(mesh);
    }
    Ok((spec, mill_json))
}

/// `summary` with the keys of a run's collision spectrum: the frequencies above the cut-off and
/// the median energies, overall and per collision type, and the cut-off. (The keys of a JSON
/// object are sorted, so where they are added does not change the text.)
fn with_spectrum(mut summary: serde_json::Value, s: &Spectrum) -> serde_json::Value {
    let keys = json!({
        "collision_frequency_per_s": s.overall.frequency_per_s,
        "median_energy_j": s.overall.median_energy_j,
        "collision_frequency_ball_ball_per_s": s.ball_ball.frequency_per_s,
        "median_energy_ball_ball_j": s.ball_ball.median_energy_j,
        "collision_frequency_ball_wall_per_s": s.ball_wall.frequency_per_s,
        "median_energy_ball_wall_j": s.ball_wall.median_energy_j,
        "cutoff_j": s.cutoff_j,
    });
    if let (Some(o), serde_json::Value::Object(k)) = (summary.as_object_mut(), keys) {
        o.extend(k);
    }
    summary
}

/// The summary of a mill's run (`mill`: its table, [`mill_spec`]'s second value).
pub fn mill_summary(r: &MillResult, mill: &serde_json::Value) -> serde_json::Value {
    let summary = json!({
        "n_balls": r.n_balls,
        "ball_sizes": r.ball_sizes.iter().map(|b| json!({"diameter_mm": b.diameter_m * 1e3, "mass_fraction": b.mass_fraction,
            "count": b.count, "actual_mass_fraction": b.actual_mass_fraction})).collect::<Vec<_>>(),
        "resumed_at_s": r.resumed_at_s,
        "steps": r.steps,
        "dt_s": r.dt_s,
        "simulated_s": r.simulated_s,
        "measured_s": r.measured_s,
        "wall_s": r.wall_s,
        "particle_steps_per_s": r.particle_steps_per_s,
        "threads": r.threads,
        "rolling_model": r.rolling_model,
        "rpm": r.rpm,
        "power_torque_w": r.power_torque_w,
        "power_dissipation_w": r.power_dissipation_w,
        "power_dissipation_split_w": {"normal": r.dissipation_split_w[0], "tangential": r.dissipation_split_w[1], "rolling": r.dissipation_split_w[2]},
        "power_relative_difference": r.power_relative_difference,
        "mechanical_energy_rate_w": r.mechanical_energy_rate_w,
        "power_wall_work_w": r.power_wall_work_w,
        "power_torque_no_rolling_reaction_w": r.power_torque_no_rolling_reaction_w,
        "mean_contacts": {"ball_ball": r.mean_contacts[0], "ball_wall": r.mean_contacts[1]},
        "toe_deg": r.toe_shoulder_deg.map(|t| t.0),
        "shoulder_deg": r.toe_shoulder_deg.map(|t| t.1),
        "mill": mill,
    });
    with_spectrum(summary, &r.spectrum)
}

/// The summary of a scene's run.
pub fn scene_summary(r: &SceneResult, scene: &SceneSpec) -> serde_json::Value {
    let v3 = |v: &glam::DVec3| [v.x, v.y, v.z];
    let summary = json!({
        "scene": true,
        "n_balls": r.positions_m.len(),
        "steps": r.steps,
        "dt_s": r.dt_s,
        "simulated_s": r.simulated_s,
        "wall_s": r.wall_s,
        "particle_steps_per_s": r.particle_steps_per_s,
        "threads": r.threads,
        "rolling_model": format!("{:?}", scene.rolling).to_lowercase(),
        "power_torque_w": null,
        "power_dissipation_w": (r.dissipated_j.iter().sum::<f64>()) / r.simulated_s,
        "dissipated_j": {"normal": r.dissipated_j[0], "tangential": r.dissipated_j[1], "rolling": r.dissipated_j[2]},
        "kinetic_energy_j": {"initial": r.kinetic_energy_j[0], "final": r.kinetic_energy_j[1]},
        "potential_energy_j": {"initial": r.potential_energy_j[0], "final": r.potential_energy_j[1]},
        "events": r.events.len(),
        "mesh_triangles": scene.meshes.iter().map(|m| m.mesh.len()).collect::<Vec<_>>(),
        "particles": r.positions_m.iter().zip(&r.velocities_m_s).zip(&r.omega_rad_s).map(|((p, v), w)| json!({
            "position_m": v3(p), "velocity_m_s": v3(v), "omega_rad_s": v3(w)})).collect::<Vec<_>>(),
        "breakage": r.breakage.as_ref().map(|b| json!({
            "events": b.records.len(),
            "impacts": b.counts.impacts,
            "progeny": b.counts.progeny,
            "particles_final": b.product_end.particles,
            "fines_mass_kg": b.product_end.fines_mass_kg,
            "breakable_mass_kg": b.product_end.particle_mass_kg + b.product_end.fines_mass_kg,
            "specific_energies_j_kg": b.records.iter().map(|x| x.specific_energy_j_kg).collect::<Vec<_>>(),
            "sieves_mm": scene.breakage.as_ref().map(|s| s.sieves_m.iter().map(|x| x * 1e3).collect::<Vec<_>>()),
            "passing_start": b.product_start.passing,
            "passing_end": b.product_end.passing,
        })),
    });
    with_spectrum(summary, &r.spectrum)
}
