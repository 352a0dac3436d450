//! The files of the DEM commands shared by `dem mill`, `dem run` (mills, scenes) and the ore
//! mill: VTK snapshots, checkpoints (read, checked, written, carried over), collision, breakage
//! and product tables. `commands::dem` and `commands::ore_mill` both use them; this module uses
//! neither.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow};
use comminute_dem::checkpoint;
use comminute_dem::events::CollisionKind;
use comminute_io::outdir::OutputDir;

use crate::Global;
use crate::common::{check_output_file, write_file};

/// The walls of a world as a VTK file's text, in the lab frame: the drum's analytic walls (none
/// for an STL drum) and the meshes, at the drum's angle and the world's time; `None` without a
/// drum or a mesh (planes are not drawn).
pub(crate) fn walls_vtu(w: &comminute_dem::world::World) -> Option<String> {
    if w.drum.is_none() && w.meshes.is_empty() {
        return None;
    }
    let theta = w.drum.as_ref().map_or(0.0, |d| d.theta);
    let (mut v, mut t) = w.drum.as_ref().map_or_else(Default::default, |d| d.drum.triangulate(theta, 96));
    for m in &w.meshes {
        let (mv, mt) = m.lab_triangles(theta, w.time);
        let base = v.len() as u32;
        v.extend(mv);
        t.extend(mt.iter().map(|tri| tri.map(|i| i + base)));
    }
    Some(comminute_io::vtk::triangles_vtu(&v, &t))
}

/// A further point-data scalar of a snapshot: its name and its value for particle index `i`.
pub(crate) type SnapshotScalar<'a> = (&'a str, &'a dyn Fn(usize) -> f64);

/// Writes snapshot `k` of a world into `dir`: `particles_k.vtu` (in the order the particles were
/// added, so that point k is the same particle in every snapshot: radius, velocity, material and
/// the `extra` scalars) and `{walls}_k.vtu` ([`walls_vtu`]).
pub(crate) fn write_snapshot(
    dir: &Path,
    k: usize,
    w: &comminute_dem::world::World,
    walls: &str,
    extra: &[SnapshotScalar<'_>],
) -> comminute_dem::Result<()> {
    let order = w.indices_by_id();
    let pos: Vec<[f64; 3]> = order.iter().map(|&i| w.pos[i].to_array()).collect();
    let vel: Vec<[f64; 3]> = order.iter().map(|&i| w.vel[i].to_array()).collect();
    let radius: Vec<f64> = order.iter().map(|&i| w.radius[i]).collect();
    let material: Vec<u32> = order.iter().map(|&i| w.material[i]).collect();
    let values: Vec<Vec<f64>> = extra.iter().map(|(_, f)| order.iter().map(|&i| f(i)).collect()).collect();
    let scalars: Vec<(&str, &[f64])> = extra.iter().zip(&values).map(|((name, _), v)| (*name, v.as_slice())).collect();
    let text = comminute_io::vtk::particles_vtu_with(&pos, &radius, &vel, &material, &scalars);
    let write = |name: String, text: &str| {
        comminute_io::vtk::write_vtu(&dir.join(name), text)
            .map_err(|e| comminute_dem::DemError::Observer(e.to_string()))
    };
    write(format!("particles_{k:05}.vtu"), &text)?;
    if let Some(text) = walls_vtu(w) {
        write(format!("{walls}_{k:05}.vtu"), &text)?;
    }
    Ok(())
}

/// The checkpoint files of a mill run: the state to continue from, and the file to write the
/// final state to.
#[derive(Debug, Clone, Copy, Default)]
pub struct CheckpointFiles<'a> {
    /// Continue from this checkpoint.
    pub resume: Option<&'a Path>,
    /// Write the final state here.
    pub checkpoint: Option<&'a Path>,
}

/// The number of particle snapshots `particles_NNNNN.vtu` in `dir`.
pub(crate) fn existing_snapshots(dir: &Path) -> usize {
    std::fs::read_dir(dir).map_or(0, |entries| {
        entries
            .filter_map(|e| e.ok())
            .filter(|e| {
                let name = e.file_name();
                let name = name.to_string_lossy();
                name.len() == "particles_00000.vtu".len()
                    && name.starts_with("particles_")
                    && name.ends_with(".vtu")
                    && name["particles_".len()..name.len() - 4].bytes().all(|b| b.is_ascii_digit())
            })
            .count()
    })
}

/// Carries the snapshots `0..k` of the runs that a resumed run continues (the files
/// `vtk/particles_NNNNN.vtu` and `vtk/{walls}_NNNNN.vtu` of the earlier folder) over into its
/// output folder; those of later numbers, from runs it does not continue, are not.
pub(crate) fn carry_snapshots(od: &OutputDir, walls: &str, k: usize) -> Result<()> {
    for i in 0..k {
        for stem in ["particles", walls] {
            od.carry_over(Path::new(&format!("vtk/{stem}_{i:05}.vtu")))?;
        }
    }
    Ok(())
}

/// Where a run writes `--checkpoint`: refused when it is an input of the run (other than the
/// checkpoint it continues, which is read before it is replaced); in the staging folder when it
/// lies in the output folder (it is part of the output).
pub(crate) fn checkpoint_path(
    global: &Global,
    files: CheckpointFiles<'_>,
    inputs: &[Option<&Path>],
    od: Option<&OutputDir>,
) -> Result<Option<PathBuf>> {
    let Some(p) = files.checkpoint else { return Ok(None) };
    let others: Vec<Option<&Path>> = inputs.iter().copied().filter(|i| *i != files.resume).collect();
    check_output_file(global, p, &others, "checkpoint")?;
    Ok(Some(od.map_or_else(|| p.to_path_buf(), |od| od.place(p))))
}

/// Reads a checkpoint written by `--checkpoint` ([`checkpoint::open`]: the envelope's kind,
/// format and checksum; a file of an earlier version, without checksum, with a warning) and
/// checks its world ([`checkpoint::validate_world`]); the errors name the file. `what`
/// completes "FILE: not ..." when it is not JSON of this kind.
pub(crate) fn read_checkpoint<T: serde::de::DeserializeOwned>(
    p: &Path,
    kind: checkpoint::CheckpointKind,
    what: &str,
    world: impl Fn(&T) -> &comminute_dem::world::World,
) -> Result<T> {
    let text = std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
    let opened =
        checkpoint::open::<T>(kind, &text).map_err(|e| anyhow!("checkpoint {}: {e} (expected {what})", p.display()))?;
    if !opened.verified {
        eprintln!(
            "warning: checkpoint {}: no checksum (a file of an earlier version): its content is checked, but an edit \
             cannot be detected; the checkpoint written by this run has one",
            p.display()
        );
    }
    checkpoint::validate_world(world(&opened.value)).map_err(|e| anyhow!("checkpoint {}: {e}", p.display()))?;
    Ok(opened.value)
}

/// A library error of a run continued from the checkpoint `resume`: one about the checkpoint
/// names the file.
pub(crate) fn name_checkpoint(e: comminute_dem::DemError, resume: Option<&Path>) -> anyhow::Error {
    match (resume, &e) {
        (Some(p), comminute_dem::DemError::Checkpoint(_)) => anyhow!("checkpoint {}: {e}", p.display()),
        _ => e.into(),
    }
}

/// Writes the checkpoint `payload` of `kind` to `p` ([`checkpoint::seal`]: with its checksum).
pub(crate) fn write_checkpoint<T: serde::Serialize>(
    p: &Path,
    kind: checkpoint::CheckpointKind,
    payload: &T,
) -> Result<()> {
    write_file(p, &checkpoint::seal(kind, payload)?)
}

pub(crate) fn collisions_csv(events: &[comminute_dem::events::CollisionEvent]) -> String {
    let mut csv = String::from(
        "type,i,j,t_start_s,t_end_s,e_normal_j,e_tangential_j,max_overlap_m,impact_speed_m_s,e_loading_j\n",
    );
    for e in events {
        let kind = if e.kind == CollisionKind::BallBall { "ball_ball" } else { "ball_wall" };
        csv.push_str(&format!(
            "{kind},{},{},{},{},{:e},{:e},{:e},{},{:e}\n",
            e.i,
            e.j,
            e.t_start_s,
            e.t_end_s,
            e.e_normal_j,
            e.e_tangential_j,
            e.max_overlap_m,
            e.impact_speed_m_s,
            e.e_loading_j
        ));
    }
    csv
}

/// Every breakage event, a row each.
pub(crate) fn breakage_csv(records: &[comminute_dem::breakage::BreakageRecord]) -> String {
    let mut b =
        String::from("time_s,particle_id,parent_diameter_mm,specific_energy_j_kg,t10_pct,n_progeny,fines_mass_g\n");
    for rec in records {
        b.push_str(&format!(
            "{},{},{},{},{},{},{}\n",
            rec.time_s,
            rec.particle_id,
            rec.parent_diameter_m * 1e3,
            rec.specific_energy_j_kg,
            rec.t10 * 100.0,
            rec.n_progeny,
            rec.fines_mass_kg * 1e3
        ));
    }
    b
}

/// The products over time: `time_s` and the passing fraction at each sieve.
pub(crate) fn product_csv(sieves_m: &[f64], times: &[f64], passing: &[Vec<f64>]) -> String {
    let mut s = String::from("time_s");
    for x in sieves_m {
        s.push_str(&format!(",passing_{}mm", comminute_report::fmt_sig(x * 1e3, 4)));
    }
    s.push('\n');
    for (t, p) in times.iter().zip(passing) {
        s.push_str(&format!("{t}"));
        for v in p {
            s.push_str(&format!(",{v}"));
        }
        s.push('\n');
    }
    s
}
