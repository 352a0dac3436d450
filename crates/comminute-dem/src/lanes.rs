//! The contact law (M-34 .. M-36) for `L` contacts at once, in structure-of-arrays form, so
//! that the compiler turns each operation into one vector instruction. The engine evaluates the
//! touching ball pairs 4 at a time with AVX2 where the processor has it (detected at run time;
//! the particle data are then gathered with AVX2's gather instructions, [`gather3_avx2`]), 2 at
//! a time otherwise ([`Width`]).
//!
//! 8 lanes with AVX-512 were measured too, and were 15 % slower than the scalar law on the lab
//! mill: the last chunk of each block is half empty, and the wider registers spill more (see
//! `docs/benchmarks.md`, 15 December 2026).
//!
//! The law itself is not here: it is written once, generic over the number type, in
//! `contact/law.rs` and its slots; this file gives it the lane types ([`F`], [`V`], [`M`]), whose
//! every operation is the scalar IEEE operation lane by lane, in the same order. A choice
//! between two values takes both and keeps the one each lane takes. IEEE arithmetic (no fused
//! multiply-adds: Rust never contracts) then gives the scalar law's bits, whatever the width: the
//! test `lanes_equal_the_scalar_contact_law_bit_for_bit` checks it on random contacts for every
//! width this processor runs.
//!
//! The lanes of one call share the kind of contact law ([`LawKind`]: normal model, rolling
//! model, clipping); the parameter values may differ from lane to lane.

#[cfg(test)]
use crate::contact::ContactGeometry;
use crate::contact::law::{LawInput, LawKind, LawOutput, LawParams, evaluate};
use crate::contact::num::{Mask, Pick, Real, Vec3};
use crate::contact::{ContactForces, ContactHistory, PairParams};
use glam::DVec3;

/// How the engine evaluates the contacts of touching particle pairs (the results are the same
/// bit for bit; tests compare them).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub(crate) enum Width {
    /// 4 at a time with AVX2 gathers where the processor has AVX2, else as [`Width::Portable`].
    #[default]
    Auto,
    /// 2 at a time, without processor-specific instructions.
    #[cfg_attr(not(test), allow(dead_code, reason = "the tests compare the widths"))]
    Portable,
    /// One at a time (as the pairs are when their laws are of different kinds).
    #[cfg_attr(not(test), allow(dead_code, reason = "the tests compare the widths"))]
    One,
}

/// `L` numbers, one per lane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct F<const L: usize>(pub(crate) [f64; L]);

/// `L` truth values, one per lane.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct M<const L: usize>(pub(crate) [bool; L]);

/// `L` 3-vectors, one per lane, by component.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct V<const L: usize> {
    pub(crate) x: F<L>,
    pub(crate) y: F<L>,
    pub(crate) z: F<L>,
}

macro_rules! lane_op {
    ($tr:ident, $f:ident, $op:tt) => {
        impl<const L: usize> std::ops::$tr for F<L> {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: Self) -> Self {
                F(std::array::from_fn(|l| self.0[l] $op o.0[l]))
            }
        }
    };
}
lane_op!(Add, add, +);
lane_op!(Sub, sub, -);
lane_op!(Mul, mul, *);
lane_op!(Div, div, /);

impl<const L: usize> std::ops::Neg for F<L> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        F(self.0.map(|a| -a))
    }
}

impl<const L: usize> F<L> {
    #[inline(always)]
    pub(crate) fn splat(a: f64) -> Self {
        F([a; L])
    }
    #[inline(always)]
    pub(crate) fn sqrt(self) -> Self {
        F(self.0.map(f64::sqrt))
    }
    #[inline(always)]
    fn abs(self) -> Self {
        F(self.0.map(f64::abs))
    }
    /// `f64::max` per lane.
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        F(std::array::from_fn(|l| self.0[l].max(o.0[l])))
    }
    #[inline(always)]
    fn gt(self, o: Self) -> M<L> {
        M(std::array::from_fn(|l| self.0[l] > o.0[l]))
    }
    #[inline(always)]
    fn lt(self, o: Self) -> M<L> {
        M(std::array::from_fn(|l| self.0[l] < o.0[l]))
    }
    #[inline(always)]
    fn ne(self, o: Self) -> M<L> {
        M(std::array::from_fn(|l| self.0[l] != o.0[l]))
    }
    #[inline(always)]
    fn is_finite(self) -> M<L> {
        M(self.0.map(f64::is_finite))
    }
    /// The multiple of a vector: `self * v` as glam's `f64 * DVec3`.
    #[inline(always)]
    pub(crate) fn times(self, v: V<L>) -> V<L> {
        V { x: self * v.x, y: self * v.y, z: self * v.z }
    }
}

impl<const L: usize> M<L> {
    /// Per lane, `a` where true, else `b`.
    #[inline(always)]
    fn pick(self, a: F<L>, b: F<L>) -> F<L> {
        F(std::array::from_fn(|l| if self.0[l] { a.0[l] } else { b.0[l] }))
    }
    #[inline(always)]
    fn pick_v(self, a: V<L>, b: V<L>) -> V<L> {
        V { x: self.pick(a.x, b.x), y: self.pick(a.y, b.y), z: self.pick(a.z, b.z) }
    }
}

impl<const L: usize> std::ops::Add for V<L> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        V { x: self.x + o.x, y: self.y + o.y, z: self.z + o.z }
    }
}

impl<const L: usize> std::ops::Sub for V<L> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        V { x: self.x - o.x, y: self.y - o.y, z: self.z - o.z }
    }
}

impl<const L: usize> std::ops::Neg for V<L> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        V { x: -self.x, y: -self.y, z: -self.z }
    }
}

impl<const L: usize> V<L> {
    /// Lanes of zero vectors.
    pub(crate) const ZERO: Self = V { x: F([0.0; L]), y: F([0.0; L]), z: F([0.0; L]) };

    /// glam's `DVec3::dot`: `x x' + y y' + z z'`, summed left to right.
    #[inline(always)]
    pub(crate) fn dot(self, o: Self) -> F<L> {
        self.x * o.x + self.y * o.y + self.z * o.z
    }
    #[inline(always)]
    fn length_squared(self) -> F<L> {
        self.dot(self)
    }
    /// glam's `DVec3::cross`.
    #[inline(always)]
    pub(crate) fn cross(self, o: Self) -> Self {
        V { x: self.y * o.z - o.y * self.z, y: self.z * o.x - o.z * self.x, z: self.x * o.y - o.x * self.y }
    }
    /// `self * s` as glam's `DVec3 * f64`.
    #[inline(always)]
    fn scaled(self, s: F<L>) -> Self {
        V { x: self.x * s, y: self.y * s, z: self.z * s }
    }
    /// Lane `l` as a vector.
    #[inline(always)]
    pub(crate) fn get(&self, l: usize) -> DVec3 {
        DVec3::new(self.x.0[l], self.y.0[l], self.z.0[l])
    }
    /// Sets lane `l`.
    #[inline(always)]
    pub(crate) fn set(&mut self, l: usize, v: DVec3) {
        (self.x.0[l], self.y.0[l], self.z.0[l]) = (v.x, v.y, v.z);
    }
}

impl<const L: usize> Real for F<L> {
    type Mask = M<L>;
    type Vec = V<L>;
    #[inline(always)]
    fn splat(a: f64) -> Self {
        F::splat(a)
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        F::sqrt(self)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        F::abs(self)
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        F::max(self, o)
    }
    #[inline(always)]
    fn gt(self, o: Self) -> M<L> {
        F::gt(self, o)
    }
    #[inline(always)]
    fn lt(self, o: Self) -> M<L> {
        F::lt(self, o)
    }
    #[inline(always)]
    fn ne(self, o: Self) -> M<L> {
        F::ne(self, o)
    }
    #[inline(always)]
    fn is_finite(self) -> M<L> {
        F::is_finite(self)
    }
    #[inline(always)]
    fn times(self, v: V<L>) -> V<L> {
        F::times(self, v)
    }
}

impl<const L: usize> Vec3<F<L>> for V<L> {
    const ZERO: Self = V::ZERO;
    #[inline(always)]
    fn dot(self, o: Self) -> F<L> {
        V::dot(self, o)
    }
    #[inline(always)]
    fn length_squared(self) -> F<L> {
        V::length_squared(self)
    }
    #[inline(always)]
    fn cross(self, o: Self) -> Self {
        V::cross(self, o)
    }
    #[inline(always)]
    fn scaled(self, s: F<L>) -> Self {
        V::scaled(self, s)
    }
}

impl<const L: usize> Mask for M<L> {
    /// Both values, kept lane by lane.
    #[inline(always)]
    fn select<T: Pick<Self>>(self, a: impl FnOnce() -> T, b: impl FnOnce() -> T) -> T {
        T::pick(self, a(), b())
    }
}

impl<const L: usize> Pick<M<L>> for F<L> {
    #[inline(always)]
    fn pick(m: M<L>, a: Self, b: Self) -> Self {
        m.pick(a, b)
    }
}

impl<const L: usize> Pick<M<L>> for V<L> {
    #[inline(always)]
    fn pick(m: M<L>, a: Self, b: Self) -> Self {
        m.pick_v(a, b)
    }
}

/// `L` contacts: their geometry, end-of-step velocities, histories and parameters.
pub(crate) type Lanes<const L: usize> = LawInput<F<L>>;

/// The values of the lanes' [`PairParams`] that the law uses.
pub(crate) type LaneParams<const L: usize> = LawParams<F<L>>;

impl<const L: usize> LaneParams<L> {
    /// The values of `p[l]` in lane `l`.
    #[inline(always)]
    pub(crate) fn of_lanes(p: [&PairParams; L]) -> Self {
        let p = p.map(LawParams::of);
        LawParams {
            e_star: F(p.map(|p| p.e_star)),
            g_star: F(p.map(|p| p.g_star)),
            beta: F(p.map(|p| p.beta)),
            mu_s: F(p.map(|p| p.mu_s)),
            mu_r: F(p.map(|p| p.mu_r)),
            kn: F(p.map(|p| p.kn)),
            kt: F(p.map(|p| p.kt)),
        }
    }
}

#[cfg(test)]
impl<const L: usize> Lanes<L> {
    /// Lanes of zero contacts with the parameters `p`.
    fn with_params(p: &PairParams) -> Self {
        let z = F([0.0; L]);
        Lanes {
            overlap: z,
            normal: V::ZERO,
            r_eff: z,
            m_eff: z,
            radius_i: z,
            radius_j: z,
            v_rel: V::ZERO,
            omega_i: V::ZERO,
            omega_j: V::ZERO,
            v_pred: V::ZERO,
            xi: V::ZERO,
            rolling_torque: V::ZERO,
            params: LaneParams::of_lanes([p; L]),
        }
    }
}

impl<const L: usize> Lanes<L> {
    /// Puts one contact in lane `l` (its geometry and history; the parameters are the lanes').
    #[cfg(test)]
    pub(crate) fn set(&mut self, l: usize, g: &ContactGeometry, h: &ContactHistory, v_pred: DVec3) {
        self.overlap.0[l] = g.overlap;
        self.normal.set(l, g.normal);
        self.r_eff.0[l] = g.r_eff;
        self.m_eff.0[l] = g.m_eff;
        self.radius_i.0[l] = g.radius_i;
        self.radius_j.0[l] = g.radius_j;
        self.v_rel.set(l, g.v_rel);
        self.omega_i.set(l, g.omega_i);
        self.omega_j.set(l, g.omega_j);
        self.v_pred.set(l, v_pred);
        self.xi.set(l, h.xi);
        self.rolling_torque.set(l, h.rolling_torque);
    }
}

/// What [`contact_forces`] gives per lane: the fields of [`ContactForces`] and the updated
/// history.
pub(crate) type LanesOut<const L: usize> = LawOutput<F<L>>;

impl<const L: usize> LanesOut<L> {
    /// Lane `l` as the scalar law's result.
    #[inline(always)]
    pub(crate) fn forces(&self, l: usize) -> ContactForces {
        ContactForces {
            force_i: self.force_i.get(l),
            torque_i: self.torque_i.get(l),
            torque_j: self.torque_j.get(l),
            rolling_torque_i: self.rolling_torque_i.get(l),
            rolling_torque_j: self.rolling_torque_j.get(l),
            fn_elastic: self.fn_elastic.0[l],
            fn_total: self.fn_total.0[l],
            sliding: self.sliding.0[l],
            power_normal_w: self.power_normal_w.0[l],
            power_tangential_w: self.power_tangential_w.0[l],
            power_rolling_w: self.power_rolling_w.0[l],
        }
    }

    /// Lane `l`'s updated history.
    #[inline(always)]
    pub(crate) fn history(&self, l: usize) -> ContactHistory {
        ContactHistory { xi: self.xi.get(l), rolling_torque: self.rolling_torque.get(l) }
    }
}

/// [`crate::contact::contact_force_pred`] for the `L` contacts of `c`, whose parameters are of
/// the kind `kind` (M-34 or M-35, M-36), bit for bit (see the module docs). Lanes that hold no
/// contact may hold anything; their results are to be ignored.
#[inline(always)]
pub(crate) fn contact_forces<const L: usize>(c: &Lanes<L>, kind: LawKind, dt: f64) -> LanesOut<L> {
    evaluate(c, kind, dt)
}

// `gather3_avx2` reads a `DVec3` as three consecutive `f64`.
const _: () = assert!(std::mem::size_of::<DVec3>() == 24 && std::mem::align_of::<DVec3>() == 8);

/// Items `idx` of `a` as lanes, with the AVX2 gather instructions.
///
/// # Safety
/// The processor must have AVX2, and every index must be below `a.len()`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
pub(crate) unsafe fn gather3_avx2(a: &[DVec3], idx: &[usize; 4]) -> V<4> {
    use std::arch::x86_64::{_mm256_i64gather_pd, _mm256_set_epi64x};
    debug_assert!(idx.iter().all(|&i| i < a.len()));
    let base = a.as_ptr().cast::<f64>();
    let k = idx.map(|i| 3 * i as i64);
    let offsets = _mm256_set_epi64x(k[3], k[2], k[1], k[0]);
    // SAFETY: `DVec3` is three `f64` (x, y, z, no padding), so item `i`'s component `c` is the
    // `f64` at `3 i + c`, inside the slice for `i < a.len()` (the caller's promise).
    unsafe {
        let x = _mm256_i64gather_pd::<8>(base, offsets);
        let y = _mm256_i64gather_pd::<8>(base.add(1), offsets);
        let z = _mm256_i64gather_pd::<8>(base.add(2), offsets);
        V {
            x: F(std::mem::transmute::<std::arch::x86_64::__m256d, [f64; 4]>(x)),
            y: F(std::mem::transmute::<std::arch::x86_64::__m256d, [f64; 4]>(y)),
            z: F(std::mem::transmute::<std::arch::x86_64::__m256d, [f64; 4]>(z)),
        }
    }
}

/// Items `idx` of `a` as lanes, with the AVX2 gather instructions.
///
/// # Safety
/// The processor must have AVX2, and every index must be below `a.len()`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
pub(crate) unsafe fn gather_avx2(a: &[f64], idx: &[usize; 4]) -> F<4> {
    use std::arch::x86_64::{_mm256_i64gather_pd, _mm256_set_epi64x};
    debug_assert!(idx.iter().all(|&i| i < a.len()));
    let offsets = _mm256_set_epi64x(idx[3] as i64, idx[2] as i64, idx[1] as i64, idx[0] as i64);
    // SAFETY: the indices are inside the slice (the caller's promise).
    unsafe {
        F(std::mem::transmute::<std::arch::x86_64::__m256d, [f64; 4]>(_mm256_i64gather_pd::<8>(a.as_ptr(), offsets)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contact::{NormalModel, RollingModel, contact_force_pred};
    use proptest::prelude::*;

    fn unit(a: f64, b: f64) -> DVec3 {
        let (s, c) = a.sin_cos();
        let z = b.clamp(-1.0, 1.0);
        let r = (1.0 - z * z).sqrt();
        DVec3::new(r * c, r * s, z)
    }

    /// A random contact: the geometry, the end-of-step velocity and the history.
    fn contact() -> impl Strategy<Value = (ContactGeometry, DVec3, ContactHistory)> {
        let v3 = |s: f64| (-s..s, -s..s, -s..s).prop_map(|(x, y, z)| DVec3::new(x, y, z));
        (
            (0.0..2e-4f64, 0.0..6.3f64, -1.0..1.0f64, 0.005..0.03f64, 0.005..0.03f64, prop::bool::ANY),
            (v3(3.0), v3(100.0), v3(100.0), v3(3.0)),
            (v3(1e-4), prop::bool::ANY, v3(0.01), 0u8..4),
        )
            .prop_map(
                |((overlap, a, b, ri, rj, wall), (v_rel, w_i, w_j, v_pred), (xi, rotated, rt, zeros))| {
                    let normal = unit(a, b);
                    let (rj, r_eff) = if wall { (f64::INFINITY, ri) } else { (rj, ri * rj / (ri + rj)) };
                    let mi = 7800.0 * 4.19 * ri.powi(3);
                    let m_eff = if wall { mi } else { mi * 0.5 };
                    // Some contacts with no history or no spin, which take the other branches.
                    let xi = match zeros {
                        0 => DVec3::ZERO,
                        _ if rotated => xi - xi.dot(normal) * normal,
                        _ => xi,
                    };
                    let (w_i, w_j) = if zeros == 1 { (DVec3::ZERO, DVec3::ZERO) } else { (w_i, w_j) };
                    let g = ContactGeometry {
                        overlap,
                        normal,
                        r_eff,
                        m_eff,
                        radius_i: ri,
                        radius_j: rj,
                        v_rel,
                        omega_i: w_i,
                        omega_j: w_j,
                    };
                    (g, v_pred, ContactHistory { xi, rolling_torque: rt })
                },
            )
    }

    fn bits(f: &ContactForces, h: &ContactHistory) -> Vec<u64> {
        let mut v = Vec::new();
        for d in [f.force_i, f.torque_i, f.torque_j, f.rolling_torque_i, f.rolling_torque_j, h.xi, h.rolling_torque] {
            v.extend([d.x, d.y, d.z].map(f64::to_bits));
        }
        v.extend(
            [f.fn_elastic, f.fn_total, f.power_normal_w, f.power_tangential_w, f.power_rolling_w].map(f64::to_bits),
        );
        v.push(u64::from(f.sliding));
        v
    }

    fn check<const L: usize>(cases: &[(ContactGeometry, DVec3, ContactHistory)], p: &PairParams) {
        for chunk in cases.chunks(L) {
            let mut lanes = Lanes::<L>::with_params(p);
            for (l, (g, vp, h)) in chunk.iter().enumerate() {
                lanes.set(l, g, h, *vp);
            }
            let out = contact_forces(&lanes, LawKind::of(p), 7.5e-6);
            for (l, (g, vp, h)) in chunk.iter().enumerate() {
                let mut h_scalar = *h;
                let f = contact_force_pred(g, p, &mut h_scalar, 7.5e-6, *vp);
                assert_eq!(bits(&out.forces(l), &out.history(l)), bits(&f, &h_scalar), "lane {l} of {L}: {g:?}");
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        /// The lanes give the scalar law's bits for both normal models and every rolling model,
        /// clipped or not, with friction weak (sliding) or strong (sticking), for the widths 1,
        /// 4 and 8.
        #[test]
        fn lanes_equal_the_scalar_contact_law_bit_for_bit(
            cases in prop::collection::vec(contact(), 1..20),
            mu_s in prop::sample::select(vec![0.0, 0.05, 0.34, 5.0]),
            clip in prop::bool::ANY,
            e in 0.2..1.0f64,
            linear in prop::bool::ANY,
        ) {
            for rolling in [RollingModel::None, RollingModel::Edem, RollingModel::Liggghts, RollingModel::Epsd2] {
                let mut p = PairParams::ct13_steel(rolling);
                p.mu_s = mu_s;
                p.clip_normal = clip;
                p.beta = crate::contact::beta_from_restitution(e);
                if linear {
                    p.normal = NormalModel::LinearSpringDashpot { kn_n_per_m: 2e6, kt_n_per_m: 1e6 };
                }
                check::<1>(&cases, &p);
                check::<4>(&cases, &p);
                check::<8>(&cases, &p);
            }
        }
    }
}
