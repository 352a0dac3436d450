//! A material as JSON, in the field's units: the entry of a materials file and the object of
//! `comminute materials show --json`.

use comminute_core::Material;
use serde_json::{Value, json};

/// A material in the schema of a materials file's `[[material]]` entry (the field's units),
/// the inverse of the reader's conversion to SI.
pub fn material_entry(m: &Material) -> Value {
    json!({
        "name": m.name,
        "source": m.source,
        "e_inf_j_kg": m.e_inf_j_kg,
        "d0_mm": m.d0_m * 1e3,
        "phi": m.phi,
        "sigma_inf": m.sigma_inf,
        "d0_sigma_mm": m.d0_sigma_m * 1e3,
        "theta": m.theta,
        "e_max_j_kg": m.e_max_j_kg,
        "gamma": m.gamma_damage,
        "density_g_cm3": m.density_kg_m3 / 1000.0,
        "beta_shape": m.beta_shape,
        "A_pct": m.t10_a_pct,
        "b_prime": m.t10_b_prime,
        "ta_pct": m.ta_pct,
        "jk_ta": m.jk_ta,
        "kappa": m.kappa,
        "kappa_source": m.kappa_source,
        "dA_mm": m.abrasion_d_a_m * 1e3,
        "k": m.abrasion_k,
        "bond_wi_kwh_t": m.bond_wi_kwh_t,
        "king_alpha": m.king_alpha,
        "jk": m.jk_a_b.map(|(a, b)| json!({"A_pct": a, "b_t_per_kwh": b})),
        "notes": m.notes,
        "t_family": { "n": m.t_family.n, "a": m.t_family.a, "b": m.t_family.b },
    })
}

/// The material as `materials show --json` reports it: its [`material_entry`] with the
/// energies named `E_inf_j_kg` (M-10) and `E_max_j_kg` (M-9).
pub fn material_json(m: &Material) -> Value {
    let mut v = material_entry(m);
    if let Value::Object(o) = &mut v {
        for (file_key, key) in [("e_inf_j_kg", "E_inf_j_kg"), ("e_max_j_kg", "E_max_j_kg")] {
            if let Some(x) = o.remove(file_key) {
                o.insert(key.to_string(), x);
            }
        }
    }
    v
}
