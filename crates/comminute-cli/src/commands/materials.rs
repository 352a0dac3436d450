//! `comminute materials list | show NAME`.

use anyhow::Result;
use clap::Subcommand;
use comminute_core::Material;
use serde_json::json;

use crate::Global;
use crate::common::{find_material, header, json, num, table};

/// Material library commands.
#[derive(Subcommand, Debug)]
pub enum MaterialsCommand {
    /// List the built-in materials (and those of `--materials FILE.toml`).
    List,
    /// Show every parameter of one material.
    Show {
        /// Material name, e.g. `copper_ore`.
        name: String,
    },
}

pub fn run(global: &Global, cmd: &MaterialsCommand) -> Result<String> {
    match cmd {
        MaterialsCommand::List => {
            let all = global.library()?.all();
            if global.json {
                let v: Vec<_> =
                    all.iter().map(|m| json!({"name": m.name, "source": m.source, "kappa": m.kappa})).collect();
                return json(&json!({ "materials": v }));
            }
            let rows: Vec<Vec<String>> = all
                .iter()
                .map(|m| {
                    vec![
                        m.name.clone(),
                        num(m.e_inf_j_kg),
                        num(m.density_kg_m3 / 1000.0),
                        num(m.t10_a_pct),
                        num(m.t10_b_prime),
                        m.kappa.map_or("-".into(), num),
                        m.source.clone(),
                    ]
                })
                .collect();
            Ok(table(&header(&["name", "E_inf_j_kg", "rho_g_cm3", "A_pct", "b_prime", "kappa", "source"]), &rows))
        }
        MaterialsCommand::Show { name } => {
            let m = find_material(global, name)?;
            if global.json {
                return json(&material_json(&m));
            }
            Ok(show_text(&m))
        }
    }
}

/// The material as JSON in the field's units (`materials show --json`).
pub use comminute_sim::materials::material_json;

/// The material as text.
pub fn show_text(m: &Material) -> String {
    let mut s = format!("material {}\nsource   {}\n", m.name, m.source);
    if !m.notes.is_empty() {
        s.push_str(&format!("notes    {}\n", m.notes));
    }
    if !m.kappa_source.is_empty() {
        s.push_str(&format!("kappa    {}\n", m.kappa_source));
    }
    let opt = |x: Option<f64>| x.map_or_else(|| "-".to_string(), num);
    let rows = vec![
        vec!["fracture energy E_inf (M-10)".into(), num(m.e_inf_j_kg), "J/kg".into()],
        vec!["size effect d0 (M-10)".into(), num(m.d0_m * 1e3), "mm".into()],
        vec!["size effect phi (M-10)".into(), num(m.phi), "-".into()],
        vec!["spread sigma_inf (M-12)".into(), num(m.sigma_inf), "-".into()],
        vec!["spread d0' (M-12)".into(), num(m.d0_sigma_m * 1e3), "mm".into()],
        vec!["spread theta (M-12)".into(), num(m.theta), "-".into()],
        vec!["truncation E_max (M-9)".into(), opt(m.e_max_j_kg), "J/kg".into()],
        vec!["damage gamma (M-14)".into(), num(m.gamma_damage), "-".into()],
        vec!["density".into(), num(m.density_kg_m3 / 1000.0), "g/cm3".into()],
        vec!["shape factor beta (M-11)".into(), num(m.beta_shape), "-".into()],
        vec!["t10 model A (M-2)".into(), num(m.t10_a_pct), "%".into()],
        vec!["t10 model b' (M-2)".into(), num(m.t10_b_prime), "-".into()],
        vec![
            "table's t_a column (not kappa)".into(),
            if m.ta_pct > 0.0 { num(m.ta_pct) } else { "-".into() },
            "%".into(),
        ],
        vec!["JK tumbling test t_a".into(), opt(m.jk_ta), "%".into()],
        vec!["surface breakage kappa (M-40a)".into(), m.kappa.map_or("-".into(), num), "per event".into()],
        vec!["abrasion d_A (M-8)".into(), num(m.abrasion_d_a_m * 1e3), "mm".into()],
        vec!["abrasion k (M-8)".into(), num(m.abrasion_k), "-".into()],
        vec!["JK A (M-1)".into(), opt(m.jk_a_b.map(|x| x.0)), "%".into()],
        vec!["JK b (M-1)".into(), opt(m.jk_a_b.map(|x| x.1)), "t/kWh".into()],
        vec!["King alpha (M-3)".into(), opt(m.king_alpha), "-".into()],
        vec!["Bond work index".into(), opt(m.bond_wi_kwh_t), "kWh/t".into()],
    ];
    s.push_str(&table(&header(&["parameter", "value", "unit"]), &rows));
    s.push_str("\nincomplete-beta t-family (M-4)\n");
    let tf = &m.t_family;
    let rows: Vec<Vec<String>> = (0..tf.n.len()).map(|k| vec![num(tf.n[k]), num(tf.a[k]), num(tf.b[k])]).collect();
    s.push_str(&table(&header(&["n", "a_n", "b_n"]), &rows));
    s
}
