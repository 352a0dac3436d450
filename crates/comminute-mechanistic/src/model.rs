//! The mechanistic ball mill model, M-40 .. M-43 with the damage bookkeeping of M-41.
//!
//! # State and equations
//!
//! For every size class `i` that can break (all but the sink) the state is the *mass-weighted
//! fracture-energy distribution* `Phi_i(E) = w_i F_i(E)` (mass fraction of the hold-up in class
//! `i` whose mass-specific fracture energy is at most `E`, J/kg) on a grid of energies; its value
//! at the top node is the class's mass fraction `w_i`. The sink holds only its mass fraction.
//!
//! Each impact bin `b` (collision type `k`, collision energy `E_b`, probability `p_b`, M-39)
//! captures `m_i(E_b) = m_p,i N_cap,i(E_b)` of class `i` (M-42) and gives each captured particle
//! the mass-specific energy `eps_ib = E_b / (N_cap m_p,i)` (M-43). With the capture rate
//! `c_ib = omega_k p_b m_i(E_b) / M` (1/s) and `C_i = sum_b c_ib`, M-40 and M-41 in continuous
//! time read
//!
//! ```text
//! dPhi_i(E)/dt = (1 - kappa) sum_b c_ib [Phi_i(E''_ib(E)) - Phi_i(eps_ib)]      captured, survived, damaged
//!              + h_i F_i(E, 0)                                                 arrivals, virgin strength
//!              - C_i Phi_i(E)                                                  captured (left the old population)
//! h_i = sum_{j <= i} sum_b c_jb Phi_j(eps_jb) b_ij(eps_jb)                       body breakage (M-40 A_b)
//!     + sum_{j < i}  sum_b c_jb kappa [w_j - Phi_j(eps_jb)] a_ij                 surface breakage (M-40 A_s)
//! ```
//!
//! which is M-41's `F_i(t + dt) = [G F* + H F(0) + I F(t)] / (G + H + I)` in the limit `dt -> 0`,
//! multiplied by the mass: `G F*_i` is the first line (the weights `[1 - F_i(eps)]` of M-41's
//! average over impacts cancel against the normalisation of `F*_i(E | E_k)`), `H` the second
//! and `I` the third. `E''_ib(E)` is the original fracture energy of a survivor that the impact
//! leaves at `E`, `E'' (1 - D(eps / E'')) = E` with `D` from M-14; the map is precomputed, so
//! the survivors' term is one matrix per class (`Q_i`, on the energy grid) and the right-hand
//! side costs one matrix-vector product per class plus the breakage terms.
//!
//! Mass is conserved exactly (to rounding): the columns of `b` (including `b_jj`, which keeps
//! the progeny that stays in the parent class, with virgin strength) and of `a` sum to 1, the
//! sink's entry being the complement, and Runge-Kutta steps preserve linear invariants.
//!
//! # Breakage function
//!
//! `b_ij(eps)` follows M-2 -> M-4 -> M-6: `t10 = A (1 - exp(-b' eps / E50b))` with `E50b` the
//! median fracture energy of the particles that broke (M-13) **in the current, damaged
//! population**: `Phi_j(E50b) = Phi_j(eps) / 2`. The t-family of the material (incomplete beta,
//! repaired) gives `b_ij` at `t10`; columns are tabulated on a grid of t10 values and
//! interpolated linearly in t10.
//!
//! # Discretisation (see [`Discretisation`])
//!
//! * Energy grid of each class: uniform in `ln E` from `E50_i exp(-below sigma_i)` to
//!   `E50_i exp(above sigma_i)` (or `E_max` when lower), `nodes_per_sigma` nodes per `sigma_i`.
//!   `Phi` is interpolated linearly in `ln E` between nodes, linearly to zero below the first
//!   node, and equals `w_i` at and above the top node (the virgin CDF is set to 1 there; the
//!   mass it leaves out, `1 - F(top)`, is below 1e-9 with the defaults).
//! * Spectrum: the bins of [`crate::spectrum`].
//! * Time: TR-BDF2 (L-stable, second order) with step sizes `T / 2^m` of each output interval
//!   `T`, controlled by an embedded error estimate with relative tolerance `rtol` and absolute
//!   tolerance `atol` (mass fractions), at most `max_step_s` (see the `integrator` module).

use comminute_breakage::energy::beta_family;
use comminute_breakage::fracture::{FractureEnergyDistribution, damage, mean_particle_mass_kg};
use comminute_breakage::matrix::BreakageMatrix;
use comminute_breakage::t10::TavaresT10;
use comminute_breakage::tfamily::{KingFamily, TFamilyModel};
use comminute_core::error::positive;
use comminute_core::{CoreError, Material, SieveSeries};
use serde::{Deserialize, Serialize};

use crate::capture::{BedCompression, capture};
use crate::error::Result;
pub use crate::integrator::{BatchResult, SolverStats};
use crate::integrator::{LevelCache, StageSystem, StepControl, mat_vec};
use crate::spectrum::CollisionEnvironment;

/// Numerical parameters of the model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Discretisation {
    /// Energy-grid nodes per `sigma_i` of the fracture-energy distribution (spacing
    /// `sigma_i / nodes_per_sigma` in `ln E`).
    pub nodes_per_sigma: f64,
    /// Grid span below the median, in `sigma_i`.
    pub sigmas_below: f64,
    /// Grid span above the median, in `sigma_i`.
    pub sigmas_above: f64,
    /// Number of t10 nodes of the breakage-function table.
    pub t10_nodes: usize,
    /// Relative tolerance of the time integration.
    pub rtol: f64,
    /// Absolute tolerance of the time integration (mass fractions).
    pub atol: f64,
    /// Largest time step (s).
    pub max_step_s: f64,
}

impl Default for Discretisation {
    fn default() -> Self {
        Self {
            nodes_per_sigma: 6.0,
            sigmas_below: 7.0,
            sigmas_above: 6.0,
            t10_nodes: 48,
            rtol: 1e-4,
            atol: 1e-8,
            max_step_s: 60.0,
        }
    }
}

impl Discretisation {
    /// Every step size halved: twice the energy nodes per sigma, twice the t10 nodes, and the
    /// integration tolerances divided by 8 (the local error of the second-order TR-BDF2 step
    /// scales as `h^3`) with half the largest step.
    pub fn refined(&self) -> Self {
        Self {
            nodes_per_sigma: 2.0 * self.nodes_per_sigma,
            t10_nodes: 2 * self.t10_nodes,
            rtol: self.rtol / 8.0,
            atol: self.atol / 8.0,
            max_step_s: 0.5 * self.max_step_s,
            ..*self
        }
    }

    fn validate(&self) -> Result<()> {
        positive("nodes_per_sigma", self.nodes_per_sigma)?;
        positive("sigmas_below", self.sigmas_below)?;
        positive("sigmas_above", self.sigmas_above)?;
        positive("rtol", self.rtol)?;
        positive("atol", self.atol)?;
        positive("max_step_s", self.max_step_s)?;
        if self.t10_nodes < 4 {
            return Err(CoreError::OutOfRange {
                what: "t10_nodes".into(),
                value: self.t10_nodes as f64,
                min: 4.0,
                max: f64::MAX,
            }
            .into());
        }
        Ok(())
    }
}

/// Options of the model beyond the discretisation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModelOptions {
    /// Numerical parameters.
    pub discretisation: Discretisation,
    /// Bed compression of the capture model (M-42).
    pub bed: BedCompression,
    /// Weakening of survivors by damage (M-14, M-41); `false` keeps survivors' strength
    /// (they are only re-sorted as the survivors of a truncation).
    pub damage: bool,
    /// Surface breakage (abrasion, M-8).
    pub surface_breakage: bool,
    /// The surface-breakage fraction of a captured, unbroken particle's mass removed per
    /// stressing event (M-40, M-40a); `None` takes the material's [`Material::kappa`] (an error
    /// when the material has none and surface breakage is on).
    pub kappa: Option<f64>,
    /// The t-family of the progeny: `None` = the material's incomplete-beta family (M-4);
    /// `Some(alpha)` = King's family (M-3) with that alpha, as the DEM with breakage uses.
    pub king_alpha: Option<f64>,
}

impl Default for ModelOptions {
    fn default() -> Self {
        Self {
            discretisation: Discretisation::default(),
            bed: BedCompression::default(),
            damage: true,
            surface_breakage: true,
            kappa: None,
            king_alpha: None,
        }
    }
}

/// Linear interpolation stencil on a class's energy grid: `w0 Phi[i0] + w1 Phi[i1]`.
#[derive(Debug, Clone, Copy)]
struct Stencil {
    i0: usize,
    w0: f64,
    i1: usize,
    w1: f64,
}

impl Stencil {
    fn eval(&self, phi: &[f64]) -> f64 {
        self.w0 * phi[self.i0] + self.w1 * phi[self.i1]
    }
}

/// One class's energy grid.
#[derive(Debug, Clone)]
struct Grid {
    e: Vec<f64>,
    ln_e: Vec<f64>,
    ln_step: f64,
}

impl Grid {
    fn new(lo: f64, hi: f64, k: usize) -> Self {
        let (a, b) = (lo.ln(), hi.ln());
        let ln_step = (b - a) / (k - 1) as f64;
        let ln_e: Vec<f64> = (0..k).map(|i| if i + 1 == k { b } else { a + i as f64 * ln_step }).collect();
        let e = ln_e.iter().map(|v| v.exp()).collect();
        Self { e, ln_e, ln_step }
    }

    fn len(&self) -> usize {
        self.e.len()
    }

    fn stencil(&self, x: f64) -> Stencil {
        let k = self.len();
        if x >= self.e[k - 1] {
            return Stencil { i0: k - 1, w0: 1.0, i1: k - 1, w1: 0.0 };
        }
        if x <= self.e[0] {
            let w = if x > 0.0 { x / self.e[0] } else { 0.0 };
            return Stencil { i0: 0, w0: w, i1: 0, w1: 0.0 };
        }
        let u = (x.ln() - self.ln_e[0]) / self.ln_step;
        let i = (u.floor() as usize).min(k - 2);
        let t = ((x.ln() - self.ln_e[i]) / (self.ln_e[i + 1] - self.ln_e[i])).clamp(0.0, 1.0);
        Stencil { i0: i, w0: 1.0 - t, i1: i + 1, w1: t }
    }

    /// The energy where the piecewise-linear `phi` reaches `v` (`phi` non-decreasing).
    fn inverse(&self, phi: &[f64], v: f64) -> f64 {
        let k = self.len();
        if v <= phi[0] {
            return if phi[0] > 0.0 { self.e[0] * (v / phi[0]).max(0.0) } else { self.e[0] };
        }
        if v >= phi[k - 1] {
            return self.e[k - 1];
        }
        // First node with phi >= v.
        let (mut lo, mut hi) = (0usize, k - 1);
        while hi - lo > 1 {
            let mid = (lo + hi) / 2;
            if phi[mid] >= v { hi = mid } else { lo = mid }
        }
        let (p0, p1) = (phi[lo], phi[hi]);
        let t = if p1 > p0 { ((v - p0) / (p1 - p0)).clamp(0.0, 1.0) } else { 0.0 };
        (self.ln_e[lo] + t * (self.ln_e[hi] - self.ln_e[lo])).exp()
    }
}

/// Inverse of the survivors' map of M-14: tabulates `u(x) = (1 - D(x)) / x` for `x = eps / E'`
/// (log-spaced in `x` over `[1e-8, 1/2]` and in `1 - x` over `[1e-12, 1/2]`) and returns `x`
/// for a given `u = E / eps` by interpolating `ln x` linearly in `ln u`.
#[derive(Debug, Clone)]
struct SurvivorMap {
    ln_x: Vec<f64>,
    ln_u: Vec<f64>,
}

impl SurvivorMap {
    const HALF: usize = 1500;

    fn new(gamma: f64) -> Self {
        let mut xs = Vec::with_capacity(2 * Self::HALF);
        for k in 0..Self::HALF {
            // x from 1e-8 to 1/2.
            let t = k as f64 / Self::HALF as f64;
            xs.push((1e-8f64.ln() * (1.0 - t) + 0.5f64.ln() * t).exp());
        }
        for k in 0..Self::HALF {
            // 1 - x from 1/2 down to 1e-12.
            let t = k as f64 / (Self::HALF - 1) as f64;
            xs.push(1.0 - (0.5f64.ln() * (1.0 - t) + 1e-12f64.ln() * t).exp());
        }
        let mut ln_x = Vec::with_capacity(xs.len());
        let mut ln_u = Vec::with_capacity(xs.len());
        for x in xs {
            let u = (1.0 - damage(x, gamma)) / x;
            if u > 0.0 && ln_u.last().is_none_or(|&l: &f64| u.ln() < l) {
                ln_x.push(x.ln());
                ln_u.push(u.ln());
            }
        }
        Self { ln_x, ln_u }
    }

    /// Original energy `E''` (same unit as `e` and `eps`) that an impact of specific energy
    /// `eps` maps onto `e` (`E'' (1 - D(eps / E'')) = e`, `E'' >= max(e, eps)`).
    fn original(&self, e: f64, eps: f64) -> f64 {
        if e <= 0.0 {
            return eps;
        }
        let lu = (e / eps).ln();
        let n = self.ln_u.len();
        if lu >= self.ln_u[0] {
            // x below 1e-8: D(x) < 1e-13, no measurable damage.
            return e.max(eps);
        }
        if lu <= self.ln_u[n - 1] {
            // 1 - x below 1e-12: E'' = eps to rounding.
            return eps;
        }
        // ln_u decreases with k: find k with ln_u[k] >= lu > ln_u[k+1].
        let (mut lo, mut hi) = (0usize, n - 1);
        while hi - lo > 1 {
            let mid = (lo + hi) / 2;
            if self.ln_u[mid] >= lu { lo = mid } else { hi = mid }
        }
        let t = (self.ln_u[lo] - lu) / (self.ln_u[lo] - self.ln_u[hi]);
        let lx = self.ln_x[lo] + t * (self.ln_x[hi] - self.ln_x[lo]);
        (eps / lx.exp()).max(e).max(eps)
    }
}

/// One impact bin as seen by one class.
#[derive(Debug, Clone)]
struct ClassBin {
    /// Capture rate `omega_k p_b m_i(E_b) / M` (1/s).
    rate_per_s: f64,
    /// Specific energy per captured particle (J/kg).
    eps_j_kg: f64,
    /// Stencil of `Phi_i(eps)`.
    at_eps: Stencil,
}

/// Everything precomputed for one breakable class.
#[derive(Debug, Clone)]
struct ClassModel {
    grid: Grid,
    f0: Vec<f64>,
    bins: Vec<ClassBin>,
    /// `(1 - kappa) Q_i - C_i I`, row-major `K x K`.
    q: Vec<f64>,
    /// Breakage-function columns `b_ij, i = j .. n-1`, at each t10 node.
    b_columns: Vec<Vec<f64>>,
}

/// Per-class facts reported by [`MechanisticModel::classes`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClassInfo {
    /// Representative size (m).
    pub size_m: f64,
    /// Mean particle mass (kg), M-11.
    pub particle_mass_kg: f64,
    /// Median mass-specific fracture energy of the virgin class (J/kg), M-10.
    pub e50_j_kg: f64,
    /// Spread of the fracture-energy distribution, M-12.
    pub sigma: f64,
    /// Fraction of the class captured per second, `sum_b c_ib` (1/s).
    pub capture_rate_per_s: f64,
    /// Capture-weighted mean specific energy per captured particle (J/kg).
    pub mean_specific_energy_j_kg: f64,
    /// Capture-weighted mean number of particles captured per collision.
    pub mean_n_cap: f64,
    /// Energy-grid nodes.
    pub nodes: usize,
}

/// The mechanistic model of one material in one mill environment, ready to simulate.
#[derive(Debug, Clone)]
pub struct MechanisticModel {
    sieves: SieveSeries,
    n: usize,
    classes: Vec<ClassModel>,
    info: Vec<ClassInfo>,
    offsets: Vec<usize>,
    state_len: usize,
    /// Abrasion density `a[i][j]`.
    abrasion: Vec<Vec<f64>>,
    kappa: f64,
    t10: TavaresT10,
    t10_grid: Vec<f64>,
    holdup_kg: f64,
    options: ModelOptions,
    material_name: String,
    levels: std::sync::Arc<LevelCache>,
}

impl MechanisticModel {
    /// Builds the model of `material` ground in the collision environment `env` with a powder
    /// hold-up of `holdup_kg` (kg), on the size classes of `sieves`.
    pub fn new(
        material: &Material,
        sieves: SieveSeries,
        env: &CollisionEnvironment,
        holdup_kg: f64,
        options: &ModelOptions,
    ) -> Result<Self> {
        positive("powder hold-up (kg)", holdup_kg)?;
        let disc = options.discretisation;
        disc.validate()?;
        let n = sieves.n_classes();
        if n < 2 {
            return Err(
                CoreError::InsufficientData("the mechanistic model needs at least two size classes".into()).into()
            );
        }
        let kappa = if options.surface_breakage {
            options.kappa.or(material.kappa).ok_or_else(|| {
                CoreError::InsufficientData(format!(
                    "material '{}' has no surface-breakage fraction kappa (M-40a): give the material a kappa \
                     (from `comminute abrasion simulate` and its JK t_a), set the model's kappa, or turn surface breakage off",
                    material.name
                ))
            })?
        } else {
            0.0
        };
        comminute_core::error::in_range("surface breakage fraction per stressing event kappa", kappa, 0.0, 1.0)?;
        let t10 = TavaresT10::new(material.t10_a_pct, material.t10_b_prime)?;
        let family = match options.king_alpha {
            Some(alpha) => TFamilyModel::King(KingFamily::new(alpha)?),
            None => TFamilyModel::IncompleteBeta(beta_family(material)?),
        };
        let survivors = SurvivorMap::new(positive("damage parameter gamma", material.gamma_damage)?);

        // t10 nodes: quadratic spacing from 0 to A, fine where the model lives (t10 of a few %).
        let t10_grid: Vec<f64> = (0..disc.t10_nodes)
            .map(|l| {
                let u = l as f64 / (disc.t10_nodes - 1) as f64;
                material.t10_a_pct * u * u
            })
            .collect();
        let mut tables: Vec<Vec<Vec<f64>>> = vec![Vec::with_capacity(t10_grid.len()); n - 1];
        for &t in &t10_grid {
            // t10 = 0 means no progeny leaves the parent class.
            let t_eff = t.max(1e-9);
            let m = BreakageMatrix::from_t_family(sieves.clone(), &family, &vec![t_eff; n])?;
            for (j, table) in tables.iter_mut().enumerate() {
                let mut col: Vec<f64> = (j..n).map(|i| m.density(i, j).max(0.0)).collect();
                // The sink takes the exact complement so that the column sums to 1.
                let last = col.len() - 1;
                let partial: f64 = col[..last].iter().sum();
                col[last] = (1.0 - partial).max(0.0);
                let s: f64 = col.iter().sum();
                for v in &mut col {
                    *v /= s;
                }
                table.push(col);
            }
        }
        let abrasion =
            BreakageMatrix::abrasion(sieves.clone(), material.abrasion_d_a_m, material.abrasion_k)?.density_matrix();

        let mut classes = Vec::with_capacity(n - 1);
        let mut info = Vec::with_capacity(n - 1);
        for (j, b_columns) in tables.into_iter().enumerate() {
            let d = sieves.representative_size(j);
            let dist = FractureEnergyDistribution::for_class(material, d)?;
            let m_p = mean_particle_mass_kg(material.density_kg_m3, material.beta_shape, d);
            let lo = dist.e50 * (-disc.sigmas_below * dist.sigma).exp();
            let mut hi = dist.e50 * (disc.sigmas_above * dist.sigma).exp();
            if let Some(em) = dist.e_max {
                hi = hi.min(em);
            }
            let k = ((disc.sigmas_below + disc.sigmas_above) * disc.nodes_per_sigma).ceil() as usize + 1;
            let grid = Grid::new(lo, hi, k.max(8));
            let kk = grid.len();
            let mut f0: Vec<f64> = grid.e.iter().map(|&e| dist.cdf(e)).collect();
            f0[kk - 1] = 1.0;

            let e50_particle = dist.e50 * m_p;
            let mut bins = Vec::new();
            let mut q = vec![0.0; kk * kk];
            let (mut sum_rate, mut sum_eps, mut sum_ncap) = (0.0, 0.0, 0.0);
            for ty in &env.types {
                for b in &ty.bins {
                    let c = capture(b.energy_j, &ty.geometry, d, m_p, e50_particle, &options.bed);
                    let rate = ty.frequency_per_s * b.probability * c.mass_kg / holdup_kg;
                    if rate.is_nan() || rate <= 0.0 {
                        continue;
                    }
                    let eps = c.energy_per_particle_j / m_p;
                    let at_eps = grid.stencil(eps);
                    // Survivors' map, one row per node (the top node maps onto itself).
                    for g in 0..kk {
                        let target = if g + 1 == kk {
                            Stencil { i0: kk - 1, w0: 1.0, i1: kk - 1, w1: 0.0 }
                        } else {
                            let e_orig =
                                if options.damage { survivors.original(grid.e[g], eps) } else { grid.e[g].max(eps) };
                            grid.stencil(e_orig)
                        };
                        let row = &mut q[g * kk..(g + 1) * kk];
                        let s = (1.0 - kappa) * rate;
                        row[target.i0] += s * target.w0;
                        row[target.i1] += s * target.w1;
                        row[at_eps.i0] -= s * at_eps.w0;
                        row[at_eps.i1] -= s * at_eps.w1;
                    }
                    sum_rate += rate;
                    sum_eps += rate * eps;
                    sum_ncap += rate * c.n_cap;
                    bins.push(ClassBin { rate_per_s: rate, eps_j_kg: eps, at_eps });
                }
            }
            for g in 0..kk {
                q[g * kk + g] -= sum_rate;
            }
            info.push(ClassInfo {
                size_m: d,
                particle_mass_kg: m_p,
                e50_j_kg: dist.e50,
                sigma: dist.sigma,
                capture_rate_per_s: sum_rate,
                mean_specific_energy_j_kg: if sum_rate > 0.0 { sum_eps / sum_rate } else { 0.0 },
                mean_n_cap: if sum_rate > 0.0 { sum_ncap / sum_rate } else { 0.0 },
                nodes: kk,
            });
            classes.push(ClassModel { grid, f0, bins, q, b_columns });
        }
        let mut offsets = Vec::with_capacity(n);
        let mut off = 0;
        for c in &classes {
            offsets.push(off);
            off += c.grid.len();
        }
        offsets.push(off);
        Ok(Self {
            sieves,
            n,
            classes,
            info,
            offsets,
            state_len: off + 1,
            abrasion,
            kappa,
            t10,
            t10_grid,
            holdup_kg,
            options: *options,
            material_name: material.name.clone(),
            levels: Default::default(),
        })
    }

    /// The size classes.
    pub fn sieves(&self) -> &SieveSeries {
        &self.sieves
    }

    /// Facts about each breakable class (all but the sink).
    pub fn classes(&self) -> &[ClassInfo] {
        &self.info
    }

    /// Powder hold-up (kg).
    pub fn holdup_kg(&self) -> f64 {
        self.holdup_kg
    }

    /// Options the model was built with.
    pub fn options(&self) -> &ModelOptions {
        &self.options
    }

    /// Name of the material.
    pub fn material_name(&self) -> &str {
        &self.material_name
    }

    /// Surface breakage fraction per capture `kappa` used.
    pub fn kappa(&self) -> f64 {
        self.kappa
    }

    /// Length of the state vector.
    pub fn state_len(&self) -> usize {
        self.state_len
    }

    fn check_feed(&self, feed: &[f64]) -> Result<()> {
        if feed.len() != self.n {
            return Err(CoreError::LengthMismatch {
                what: "feed mass fractions (one per class, sink last)".into(),
                expected: self.n,
                got: feed.len(),
            }
            .into());
        }
        for (i, &w) in feed.iter().enumerate() {
            if !(w.is_finite() && w >= 0.0) {
                return Err(CoreError::OutOfRange {
                    what: format!("feed mass fraction of class {}", i + 1),
                    value: w,
                    min: 0.0,
                    max: 1.0,
                }
                .into());
            }
        }
        let s: f64 = feed.iter().sum();
        if (s - 1.0).abs() > 1e-6 {
            return Err(CoreError::BadSum { what: "feed mass fractions".into(), sum: s, tolerance: 1e-6 }.into());
        }
        Ok(())
    }

    /// Initial state (virgin strength) of a feed given as retained mass fractions.
    fn initial_state(&self, feed: &[f64]) -> Vec<f64> {
        let mut y = vec![0.0; self.state_len];
        for (i, c) in self.classes.iter().enumerate() {
            for (g, &f) in c.f0.iter().enumerate() {
                y[self.offsets[i] + g] = feed[i] * f;
            }
        }
        y[self.state_len - 1] = feed[self.n - 1];
        y
    }

    fn retained_of(&self, y: &[f64]) -> Vec<f64> {
        let mut w: Vec<f64> =
            self.classes.iter().enumerate().map(|(i, c)| y[self.offsets[i] + c.grid.len() - 1]).collect();
        w.push(y[self.state_len - 1]);
        w
    }

    fn t10_weights(&self, t10: f64) -> (usize, f64) {
        let g = &self.t10_grid;
        let l = g.len();
        if t10 <= 0.0 {
            return (0, 0.0);
        }
        if t10 >= g[l - 1] {
            return (l - 2, 1.0);
        }
        // Quadratic grid: u = sqrt(t10 / A).
        let u = (t10 / g[l - 1]).sqrt() * (l - 1) as f64;
        let k = (u.floor() as usize).min(l - 2);
        let t = ((t10 - g[k]) / (g[k + 1] - g[k])).clamp(0.0, 1.0);
        (k, t)
    }

    /// Right-hand side at `y`, the t10 of the breakage functions from `y` itself. `first` is
    /// the first class that can hold mass.
    fn rhs(&self, y: &[f64], dy: &mut [f64], h: &mut [f64], first: usize) {
        let mut cols = vec![Vec::new(); self.n - 1];
        self.t10_columns(y, first, &mut cols);
        self.rhs_with(y, &cols, dy, h, first);
    }

    /// Rate of change of the retained mass fractions (1/s) at `t = 0` for a feed of virgin
    /// particles (`feed` retained mass fractions, sink last).
    pub fn initial_rates(&self, feed: &[f64]) -> Result<Vec<f64>> {
        self.check_feed(feed)?;
        let y = self.initial_state(feed);
        let mut dy = vec![0.0; self.state_len];
        let mut h = vec![0.0; self.n];
        let first = feed.iter().position(|&w| w > 0.0).unwrap_or(self.n - 1);
        self.rhs(&y, &mut dy, &mut h, first);
        Ok(self.retained_of(&dy))
    }

    /// Batch grinding of `feed` (retained mass fractions, sink last, summing to 1; virgin
    /// particles) for the output times `times_s` (s, non-negative, non-decreasing). Returns
    /// the retained fractions at each output time.
    pub fn simulate(&self, feed: &[f64], times_s: &[f64]) -> Result<BatchResult> {
        self.check_feed(feed)?;
        for (k, &t) in times_s.iter().enumerate() {
            if !(t.is_finite() && t >= 0.0) || (k > 0 && t < times_s[k - 1]) {
                return Err(CoreError::InsufficientData(format!(
                    "output times must be finite, non-negative and non-decreasing: time [{}] = {t} s",
                    k + 1
                ))
                .into());
            }
        }
        let first = feed.iter().position(|&w| w > 0.0).unwrap_or(self.n - 1);
        let y0 = self.initial_state(feed);
        crate::integrator::integrate(self, y0, first, times_s)
    }
}

/// The model as the integrator sees it (the integrator module knows the model only by this).
impl StageSystem for MechanisticModel {
    /// Right-hand side at `y` with given breakage-function columns.
    fn rhs_with(&self, y: &[f64], cols: &[Vec<(usize, f64)>], dy: &mut [f64], h: &mut [f64], first: usize) {
        dy.fill(0.0);
        h.fill(0.0);
        let n = self.n;
        for i in first..n - 1 {
            let c = &self.classes[i];
            let kk = c.grid.len();
            let off = self.offsets[i];
            let phi = &y[off..off + kk];
            let out = &mut dy[off..off + kk];
            mat_vec(&c.q, phi, out);
            let own = self.breakage_of(i, phi, &cols[i], h);
            h[i] += own;
            for (g, &f) in c.f0.iter().enumerate() {
                out[g] += h[i] * f;
            }
        }
        dy[self.state_len - 1] = h[n - 1];
    }

    fn level_cache(&self) -> &LevelCache {
        &self.levels
    }

    fn step_control(&self) -> StepControl {
        let d = &self.options.discretisation;
        StepControl { atol: d.atol, rtol: d.rtol, max_step_s: d.max_step_s }
    }

    fn n(&self) -> usize {
        self.n
    }

    fn offsets(&self) -> &[usize] {
        &self.offsets
    }

    fn class_len(&self, i: usize) -> usize {
        self.classes[i].grid.len()
    }

    /// `L_i = (1 - kappa) Q_i - C_i I` of class `i`, row-major.
    fn linear_operator(&self, i: usize) -> &[f64] {
        &self.classes[i].q
    }

    /// Virgin CDF of class `i` on its grid.
    fn virgin_cdf(&self, i: usize) -> &[f64] {
        &self.classes[i].f0
    }

    fn retained(&self, y: &[f64]) -> Vec<f64> {
        self.retained_of(y)
    }

    /// The t10 interpolation weights of every bin of every class from state `y` (M-13 with the
    /// current distributions).
    #[allow(clippy::needless_range_loop)]
    fn t10_columns(&self, y: &[f64], first: usize, cols: &mut [Vec<(usize, f64)>]) {
        for i in first..self.n - 1 {
            let c = &self.classes[i];
            let kk = c.grid.len();
            let off = self.offsets[i];
            let phi = &y[off..off + kk];
            let w = phi[kk - 1];
            let out = &mut cols[i];
            out.clear();
            for b in &c.bins {
                let broken = b.at_eps.eval(phi);
                out.push(if broken > 0.0 && w > 0.0 {
                    let e50b = c.grid.inverse(phi, 0.5 * broken.min(w));
                    let ratio = if e50b > 0.0 { b.eps_j_kg / e50b } else { 1.0 };
                    self.t10_weights(self.t10.t10_pct(ratio.max(1.0)))
                } else {
                    (0, 0.0)
                });
            }
        }
    }

    /// Breakage of class `i` with distribution `phi` (body with the columns `cols`, surface)
    /// added to the appearance rates `h` of the classes finer than `i` (1/s); returns the
    /// self-appearance rate (body progeny that stays in class `i`).
    fn breakage_of(&self, i: usize, phi: &[f64], cols: &[(usize, f64)], h: &mut [f64]) -> f64 {
        let c = &self.classes[i];
        let w = phi[c.grid.len() - 1];
        let mut own = 0.0;
        for (b, &(k, t)) in c.bins.iter().zip(cols) {
            let broken = b.at_eps.eval(phi);
            let r = b.rate_per_s * broken;
            if r != 0.0 {
                let (c0, c1) = (&c.b_columns[k], &c.b_columns[k + 1]);
                own += r * ((1.0 - t) * c0[0] + t * c1[0]);
                for (m, (v0, v1)) in c0.iter().zip(c1).enumerate().skip(1) {
                    h[i + m] += r * ((1.0 - t) * v0 + t * v1);
                }
            }
            if self.kappa > 0.0 {
                let s = self.kappa * b.rate_per_s * (w - broken);
                for (m, hm) in h.iter_mut().enumerate().skip(i + 1) {
                    *hm += s * self.abrasion[m][i];
                }
            }
        }
        own
    }

    /// The vector `s` with `s . phi` = the self-appearance rate of class `i` for the columns
    /// `cols` (linear in `phi`).
    fn self_appearance_vector(&self, i: usize, cols: &[(usize, f64)], s: &mut [f64]) {
        let c = &self.classes[i];
        s.fill(0.0);
        for (b, &(k, t)) in c.bins.iter().zip(cols) {
            let bii = (1.0 - t) * c.b_columns[k][0] + t * c.b_columns[k + 1][0];
            let coef = b.rate_per_s * bii;
            s[b.at_eps.i0] += coef * b.at_eps.w0;
            s[b.at_eps.i1] += coef * b.at_eps.w1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn survivor_map_inverts_damage() {
        let m = SurvivorMap::new(5.0);
        for &eps in &[1.0, 10.0, 123.0] {
            for &e in &[1e-3, 0.1, 0.5, 1.0, 3.0, 10.0, 1e4] {
                let e2 = m.original(e * eps, eps);
                assert!(e2 >= eps * (1.0 - 1e-12) && e2 >= e * eps * (1.0 - 1e-12));
                // Forward map back: E'' (1 - D(eps / E'')) = E.
                let back = e2 * (1.0 - damage(eps / e2, 5.0));
                assert!(
                    (back - e * eps).abs() <= 1e-4 * e * eps + 1e-9 * eps,
                    "e={e} eps={eps}: {back} vs {}",
                    e * eps
                );
            }
        }
    }

    #[test]
    fn grid_stencil_and_inverse() {
        let g = Grid::new(1.0, 100.0, 21);
        let phi: Vec<f64> = g.ln_e.iter().map(|l| l / 100f64.ln()).collect();
        for &x in &[1.0, 2.0, 17.0, 99.0] {
            let v = g.stencil(x).eval(&phi);
            assert!((v - x.ln() / 100f64.ln()).abs() < 1e-12);
            assert!((g.inverse(&phi, v) - x).abs() < 1e-9 * x);
        }
        assert_eq!(g.stencil(1e3).eval(&phi), 1.0);
        assert!((g.stencil(0.5).eval(&[0.2; 21]) - 0.1).abs() < 1e-15);
    }
}
