//! `comminute characterise`: the breakage characterisation of a material (built-in or from
//! `--materials`): its parameters, its t-family at standard t10 values, the strength of each
//! size class and its breakage at one impact energy, and the breakage matrix at one t10 on a
//! standard sqrt(2) series. `comminute run` is a hidden, deprecated alias of it.

use anyhow::Result;
use clap::Args;
use comminute_breakage::energy::{beta_family, impact_outcome};
use comminute_breakage::fracture::{FractureEnergyDistribution, mean_particle_mass_kg};
use comminute_breakage::matrix::BreakageMatrix;
use comminute_breakage::tfamily::{STANDARD_N, TFamily};
use serde_json::json;

use crate::Global;
use crate::commands::breakage::{MatrixForm, matrix_text, matrix_values};
use crate::common::{SieveArgs, find_material, header, json, num, table};

/// Options of `characterise`.
#[derive(Args, Debug)]
pub struct CharacteriseArgs {
    /// Material to characterise.
    #[arg(long, default_value = "copper_ore")]
    pub material: String,
    /// t10 (%) of the breakage matrix shown.
    #[arg(long, default_value_t = 20.0)]
    pub t10: f64,
    /// Mass-specific impact energy (J/kg) for the per-class breakage table.
    #[arg(long, default_value_t = 1000.0)]
    pub energy_j_kg: f64,
    #[command(flatten)]
    pub sieves: SieveArgs,
}

const T10_LEVELS: [f64; 6] = [5.0, 10.0, 20.0, 30.0, 40.0, 50.0];

/// The notice `comminute run` prints on stderr before it runs `characterise`.
pub const RUN_DEPRECATED: &str = "note: `comminute run` is now `comminute characterise`; `run` will be removed";

/// Runs the characterisation.
pub fn run(global: &Global, a: &CharacteriseArgs) -> Result<String> {
    let m = find_material(global, &a.material)?;
    let sieves = a.sieves.series()?;
    let fam = beta_family(&m)?;
    let tfam: Vec<Vec<f64>> = T10_LEVELS.iter().map(|&t| fam.tn_many(t, &STANDARD_N)).collect();
    let n = sieves.n_classes();
    let matrix = BreakageMatrix::from_t_family(sieves.clone(), &fam, &vec![a.t10; n])?;
    let values = matrix_values(&matrix, MatrixForm::Density);
    let mut strength = Vec::new();
    for j in 0..n - 1 {
        let d = sieves.representative_size(j);
        let dist = FractureEnergyDistribution::for_class(&m, d)?;
        let o = impact_outcome(&m, d, a.energy_j_kg)?;
        strength.push((d, dist, mean_particle_mass_kg(m.density_kg_m3, m.beta_shape, d), o));
    }
    if global.json {
        let tf: Vec<_> = T10_LEVELS
            .iter()
            .zip(&tfam)
            .map(|(t, row)| {
                let map: serde_json::Map<_, _> =
                    STANDARD_N.iter().zip(row).map(|(n, v)| (format!("{n}"), json!(v))).collect();
                json!({"t10_pct": t, "tn_pct": map})
            })
            .collect();
        let cls: Vec<_> = strength
            .iter()
            .map(|(d, dist, mp, o)| {
                json!({"size_mm": d * 1e3, "E50_j_kg": dist.e50, "sigma": dist.sigma, "particle_mass_kg": mp,
                       "broken_fraction": o.broken_fraction, "E50_broken_j_kg": o.e50_broken_j_kg, "t10_pct": o.t10_pct})
            })
            .collect();
        return json(&json!({
            "material": crate::commands::materials::material_json(&m),
            "t_family": tf,
            "impact_energy_j_kg": a.energy_j_kg,
            "classes": cls,
            "matrix": {"t10_pct": a.t10, "form": "density", "sieves_mm": sieves.sizes().iter().map(|x| x * 1e3).collect::<Vec<_>>(), "b": values},
        }));
    }
    let mut out = format!("== Breakage characterisation of {} ==\nsource: {}\n\n", m.name, m.source);
    out.push_str("t-family (incomplete beta, M-4, repaired): t_n in % passing parent size / n\n");
    let mut head = vec!["t10_pct".to_string()];
    head.extend(STANDARD_N.iter().map(|n| format!("t{n}")));
    let rows: Vec<Vec<String>> = T10_LEVELS
        .iter()
        .zip(&tfam)
        .map(|(t, row)| std::iter::once(num(*t)).chain(row.iter().map(|v| num(*v))).collect())
        .collect();
    out.push_str(&table(&head, &rows));
    out.push_str(&format!(
        "\nstrength per size class (M-9..M-13) and breakage at E = {} J/kg (M-2)\n",
        num(a.energy_j_kg)
    ));
    let rows: Vec<Vec<String>> = strength
        .iter()
        .enumerate()
        .map(|(j, (d, dist, mp, o))| {
            vec![
                format!("{}", j + 1),
                num(d * 1e3),
                num(dist.e50),
                num(dist.sigma),
                num(*mp),
                num(100.0 * o.broken_fraction),
                num(o.e50_broken_j_kg),
                num(o.t10_pct),
            ]
        })
        .collect();
    out.push_str(&table(
        &header(&["class", "size_mm", "E50_j_kg", "sigma", "mass_kg", "broken_pct", "E50b_j_kg", "t10_pct"]),
        &rows,
    ));
    out.push_str(&format!(
        "\nbreakage matrix b_ij (%) at t10 = {} %, rows = progeny class, columns = parent class (class {} = sink)\n",
        a.t10, n
    ));
    out.push_str(&matrix_text(&matrix, &values));
    Ok(out)
}
