//! `comminute fit jk | king | alpha | tavares | beta | fracture | austin`.

use std::path::PathBuf;

use anyhow::Result;
use clap::{Args, Subcommand, ValueEnum};
use comminute_breakage::fit::common::ParamEstimate;
use comminute_breakage::fit::king::AlphaForm;
use comminute_io::labdata::{self, EnergyUnit};
use comminute_sim::fits;

use crate::Global;
use crate::common::{header, json, num, se, table};

/// Fit commands.
#[derive(Subcommand, Debug)]
pub enum FitCommand {
    /// JK A, b (M-1) from drop-weight results: CSV `ecs_kwh_t,t10_pct[,size_mm]`.
    Jk(DataArgs),
    /// King's alpha and one t10 per test (M-3) from t_n data: CSV `test,n,tn_pct`.
    King(DataArgs),
    /// King's alpha as a function of Ecs, feed size and work index (M-3): CSV
    /// `alpha,ecs_kwh_t,size_mm[,wi_kwh_t]`.
    Alpha(AlphaArgs),
    /// Tavares t10 model A, b' (M-2): CSV `e_over_e50,t10_pct`.
    Tavares(DataArgs),
    /// Incomplete-beta t-family a_n, b_n (M-4): CSV `t10_pct,n,tn_pct`.
    Beta(DataArgs),
    /// Fracture-energy distribution (M-9) by maximum likelihood: CSV `energy_j` or `energy_j_kg`.
    Fracture(FractureArgs),
    /// Klimpel-Austin breakage function (M-7): CSV `size_ratio,cumulative_pct`.
    Austin(DataArgs),
    /// Austin selection (M-18) and breakage (M-7) parameters from batch-grinding size
    /// distributions at several times: CSV `time_min,size_mm,passing_pct` (time 0 = feed).
    Selection(SelectionArgs),
    /// First-order breakage rate from a disappearance plot (M-19): CSV
    /// `time_min,remaining_pct[,size_mm]`.
    Rate(DataArgs),
}

/// Options of `fit selection`.
#[derive(Args, Debug)]
pub struct SelectionArgs {
    /// The CSV file.
    #[arg(long)]
    pub data: PathBuf,
    /// Hold parameters at values, e.g. `a=1,Lambda=2.5` (S1_per_min, a, mu_mm, Lambda, phi, gamma, beta, delta).
    #[arg(long, value_delimiter = ',')]
    pub fix: Vec<String>,
    /// Also fit delta, the size dependence of phi (weakly determined by one feed size).
    #[arg(long)]
    pub fit_delta: bool,
}

/// A data file.
#[derive(Args, Debug)]
pub struct DataArgs {
    /// The CSV file.
    #[arg(long)]
    pub data: PathBuf,
}

/// Options of `fit fracture`.
#[derive(Args, Debug)]
pub struct FractureArgs {
    /// The CSV file.
    #[arg(long)]
    pub data: PathBuf,
    /// Also fit the upper truncation E_max of M-9 (default: plain lognormal).
    #[arg(long)]
    pub e_max: bool,
}

/// Functional form of alpha.
#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum AlphaFormChoice {
    /// alpha = c0 Ecs^c1 size^c2 WI^c3 (linear least squares on ln alpha).
    Power,
    /// alpha = c0 + sum of c_k term_k over `--terms`.
    Linear,
}

/// Options of `fit alpha`.
#[derive(Args, Debug)]
pub struct AlphaArgs {
    /// The CSV file.
    #[arg(long)]
    pub data: PathBuf,
    /// Functional form.
    #[arg(long, value_enum, default_value_t = AlphaFormChoice::Power)]
    pub form: AlphaFormChoice,
    /// Terms of the linear form: ecs, size, wi, ln_ecs, ln_size, ln_wi (comma separated).
    #[arg(long, value_delimiter = ',', default_value = "size,wi")]
    pub terms: Vec<String>,
}

impl FitCommand {
    /// The data file of the fit.
    pub fn data(&self) -> &std::path::Path {
        match self {
            FitCommand::Jk(a)
            | FitCommand::King(a)
            | FitCommand::Tavares(a)
            | FitCommand::Beta(a)
            | FitCommand::Austin(a)
            | FitCommand::Rate(a) => &a.data,
            FitCommand::Alpha(a) => &a.data,
            FitCommand::Fracture(a) => &a.data,
            FitCommand::Selection(a) => &a.data,
        }
    }
}

pub fn run(global: &Global, cmd: &FitCommand) -> Result<String> {
    match cmd {
        FitCommand::Jk(a) => jk(global, a),
        FitCommand::King(a) => king(global, a),
        FitCommand::Alpha(a) => alpha(global, a),
        FitCommand::Tavares(a) => tavares(global, a),
        FitCommand::Beta(a) => beta(global, a),
        FitCommand::Fracture(a) => fracture(global, a),
        FitCommand::Austin(a) => austin(global, a),
        FitCommand::Selection(a) => selection(global, a),
        FitCommand::Rate(a) => rate(global, a),
    }
}

fn row(name: &str, p: &ParamEstimate, unit: &str) -> Vec<String> {
    vec![name.to_string(), num(p.value), se(p.std_error), unit.to_string()]
}

fn jk(global: &Global, a: &DataArgs) -> Result<String> {
    let d = labdata::read_drop_weight(&a.data)?;
    let r = fits::jk(&d)?;
    if global.json {
        return json(&r.json());
    }
    let fits::JkResult { pooled, per_size } = r;
    let mut out = format!("JK drop-weight model t10 = A (1 - exp(-b Ecs)) (M-1), {} tests pooled\n", pooled.n);
    out.push_str(&table(
        &header(&["parameter", "value", "std_error", "unit"]),
        &[
            row("A", &pooled.a_pct, "%"),
            row("b", &pooled.b_t_per_kwh, "t/kWh"),
            vec!["A*b".into(), num(pooled.axb), se(pooled.axb_std_error), "-".into()],
        ],
    ));
    out.push_str(&format!("R^2 = {}, RMSE = {} % t10\n", num(pooled.r2), num(pooled.rmse_pct)));
    if pooled.at_bound {
        out.push_str("note: A reached its bound of 100 %\n");
    }
    if let Some(ps) = per_size {
        out.push_str("\nper feed size\n");
        let rows: Vec<Vec<String>> = ps
            .iter()
            .map(|(s, f)| {
                vec![num(*s), num(f.a_pct.value), num(f.b_t_per_kwh.value), num(f.axb), num(f.r2), f.n.to_string()]
            })
            .collect();
        out.push_str(&table(&header(&["size_mm", "A_pct", "b_t_per_kwh", "Axb", "r2", "n"]), &rows));
    }
    Ok(out)
}

fn king(global: &Global, a: &DataArgs) -> Result<String> {
    let r = fits::king(&labdata::read_tn_tests(&a.data)?)?;
    if global.json {
        return json(&r.json());
    }
    let f = &r.0;
    let mut out = format!(
        "King t-family t_n = 1 - (1 - t10)^((9/(n-1))^alpha) (M-3), {} tests, {} points\ncommon alpha = {} (std error {}), R^2 = {}, RMSE = {} %\n\n",
        f.ids.len(),
        f.n_points,
        num(f.alpha.value),
        se(f.alpha.std_error),
        num(f.r2),
        num(f.rmse_pct)
    );
    let rows: Vec<Vec<String>> = f
        .ids
        .iter()
        .zip(&f.t10)
        .zip(&f.per_test)
        .map(|((id, t10), p)| {
            vec![
                id.clone(),
                num(100.0 * t10.value),
                se(t10.std_error.map(|s| 100.0 * s)),
                num(p.alpha.value),
                num(100.0 * p.t10.value),
                num(p.r2),
            ]
        })
        .collect();
    out.push_str(&table(&header(&["test", "t10_pct", "t10_se_pct", "own_alpha", "own_t10_pct", "own_r2"]), &rows));
    Ok(out)
}

fn alpha(global: &Global, a: &AlphaArgs) -> Result<String> {
    let t = labdata::read_alpha_table(&a.data)?;
    let form = match a.form {
        AlphaFormChoice::Power => AlphaForm::PowerLaw,
        AlphaFormChoice::Linear => AlphaForm::Linear {
            terms: a
                .terms
                .iter()
                .map(|s| fits::alpha_term(s).map_err(|e| anyhow::anyhow!("--terms: {e}")))
                .collect::<Result<_>>()?,
        },
    };
    let r = fits::alpha(&t, &form)?;
    if global.json {
        return json(&r.json());
    }
    let m = &r.model;
    let mut out = format!(
        "King alpha regression (M-3), {} form, {} tests\n",
        if a.form == AlphaFormChoice::Power { "power-law" } else { "linear" },
        m.n
    );
    let rows: Vec<Vec<String>> =
        m.coefficients.iter().map(|c| vec![c.name.clone(), num(c.value), se(c.std_error)]).collect();
    out.push_str(&table(&header(&["coefficient", "value", "std_error"]), &rows));
    out.push_str(&format!("R^2 = {} (on alpha), RMSE = {}\n", num(m.r2), num(m.rmse)));
    for d in &m.dropped {
        out.push_str(&format!("dropped: {d}\n"));
    }
    Ok(out)
}

fn tavares(global: &Global, a: &DataArgs) -> Result<String> {
    let (x, y) = labdata::read_tavares(&a.data)?;
    let r = fits::tavares(&x, &y)?;
    if global.json {
        return json(&r.json());
    }
    let f = &r.0;
    let mut out = format!("Tavares t10 = A (1 - exp(-b' E/E50)) (M-2), {} points\n", f.n);
    out.push_str(&table(
        &header(&["parameter", "value", "std_error", "unit"]),
        &[row("A", &f.a_pct, "%"), row("b'", &f.b_prime, "-")],
    ));
    out.push_str(&format!("R^2 = {}, RMSE = {} % t10\n", num(f.r2), num(f.rmse_pct)));
    Ok(out)
}

fn beta(global: &Global, a: &DataArgs) -> Result<String> {
    let d = labdata::read_t_family(&a.data)?;
    let r = fits::beta(&d)?;
    if global.json {
        return json(&r.json());
    }
    let f = &r.0;
    let mut out = String::from("incomplete-beta t-family t_n = 100 I(t10/100; a_n, b_n) (M-4)\n");
    let rows: Vec<Vec<String>> = f
        .per_n
        .iter()
        .map(|p| {
            vec![
                format!("{}", p.n),
                num(p.a.value),
                se(p.a.std_error),
                num(p.b.value),
                se(p.b.std_error),
                num(p.r2),
                p.points.to_string(),
            ]
        })
        .collect();
    out.push_str(&table(&header(&["n", "a_n", "a_se", "b_n", "b_se", "r2", "points"]), &rows));
    Ok(out)
}

fn fracture(global: &Global, a: &FractureArgs) -> Result<String> {
    let (e, unit) = labdata::read_fracture_energies(&a.data)?;
    let r = fits::fracture(&e, unit, a.e_max)?;
    if global.json {
        return json(&r.json());
    }
    let f = &r.fit;
    let u = if unit == EnergyUnit::JoulePerKg { "J/kg" } else { "J" };
    let mut out = format!(
        "fracture energies (M-9), maximum likelihood over {} particles\nE50 = {} {u}\nsigma = {}\n",
        f.n,
        num(f.e50),
        num(f.sigma)
    );
    if a.e_max {
        out.push_str(&match f.e_max {
            Some(m) => format!("E_max = {} {u}\n", num(m)),
            None => "E_max: not identifiable (the untruncated lognormal fits at least as well)\n".into(),
        });
    }
    out.push_str(&format!(
        "log-likelihood = {}, Kolmogorov-Smirnov D = {}\n",
        num(f.log_likelihood),
        num(f.ks_statistic)
    ));
    Ok(out)
}

fn austin(global: &Global, a: &DataArgs) -> Result<String> {
    let (r, b) = labdata::read_cumulative_breakage(&a.data)?;
    let fit = fits::austin(&r, &b)?;
    if global.json {
        return json(&fit.json());
    }
    let f = &fit.0;
    let mut out = format!("Klimpel-Austin B = phi r^gamma + (1 - phi) r^beta (M-7), {} points\n", f.n);
    out.push_str(&table(
        &header(&["parameter", "value", "std_error", "unit"]),
        &[row("phi", &f.phi, "-"), row("gamma", &f.gamma, "-"), row("beta", &f.beta, "-")],
    ));
    out.push_str(&format!("R^2 = {}, RMSE = {} (fraction)\n", num(f.r2), num(f.rmse)));
    Ok(out)
}

fn selection(global: &Global, a: &SelectionArgs) -> Result<String> {
    let d = labdata::read_batch_tests(&a.data)?;
    let data = fits::SelectionData::new(&d, &a.data.display().to_string())?;
    let mut fixed = fits::selection_fixed(a.fit_delta);
    for item in &a.fix {
        let (k, v) = item.split_once('=').ok_or_else(|| anyhow::anyhow!("--fix: '{item}' is not NAME=VALUE"))?;
        let v: f64 = v.trim().parse().map_err(|_| anyhow::anyhow!("--fix: '{v}' is not a number"))?;
        fits::fix_selection_parameter(&mut fixed, k, v).map_err(|e| anyhow::anyhow!("--fix: {e}"))?;
    }
    let r = fits::selection(data, fixed, a.fit_delta)?;
    if global.json {
        return json(&r.json());
    }
    let f = &r.0;
    let params: Vec<(&str, Option<&ParamEstimate>, f64)> = r.parameters();
    let mut out = format!(
        "Austin selection (M-18) and breakage (M-7) fitted to {} distributions ({} residuals in cumulative passing)\n",
        d.times_min.len() - 1,
        f.n_residuals
    );
    let rows: Vec<Vec<String>> = params
        .iter()
        .filter_map(|(name, p, scale)| {
            p.map(|p| vec![name.to_string(), num(p.value * scale), se(p.std_error.map(|s| s * scale))])
        })
        .collect();
    out.push_str(&table(&header(&["parameter", "value", "std_error"]), &rows));
    out.push_str(&format!(
        "R^2 = {}, RMSE = {} (fraction passing); {} starts, {} converged, {} reached the best\n",
        num(f.r2),
        num(f.rmse),
        f.starts,
        f.converged_starts,
        f.starts_at_best
    ));
    if let Some(c) = &f.correlation {
        out.push_str("correlation of the free parameters (");
        out.push_str(&f.free_parameters.join(", "));
        out.push_str(")\n");
        for row in c {
            out.push_str(&row.iter().map(|v| format!("{v:>6.2}")).collect::<Vec<_>>().join(" "));
            out.push('\n');
        }
    } else {
        out.push_str("no standard errors: the parameters are not all identifiable from these data\n");
    }
    Ok(out)
}

fn rate(global: &Global, a: &DataArgs) -> Result<String> {
    let d = labdata::read_disappearance(&a.data)?;
    let r = fits::rate(&d, &a.data.display().to_string())?;
    if global.json {
        return json(&r.json());
    }
    let fits = &r.fits;
    let mut out = String::from(
        "first-order disappearance rates (M-19): ln(w/w0) = -k t through the origin, t <= 30 min, w/w0 > 10 %\n",
    );
    let rows: Vec<Vec<String>> = fits
        .iter()
        .map(|(l, f)| {
            vec![
                l.clone(),
                num(f.rate_per_s * 60.0),
                se(f.std_error.map(|s| s * 60.0)),
                num(f.r2),
                f.points_used.to_string(),
            ]
        })
        .collect();
    out.push_str(&table(&header(&["test", "rate_per_min", "std_error", "r2", "points"]), &rows));
    Ok(out)
}
