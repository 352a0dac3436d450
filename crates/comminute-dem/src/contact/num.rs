//! The arithmetic the contact law is written in, for one contact (`f64`, glam's `DVec3`, `bool`)
//! and for several at once (the lanes of [`crate::lanes`]): the law is one generic function
//! ([`super::law::evaluate`]), so that the scalar path and the lanes take every edit of it
//! together.
//!
//! Every operation here is the IEEE operation of its scalar form, in the same order (glam's
//! `dot` sums left to right; `times` is `s * v`, `scaled` is `v * s`): the lanes give the
//! scalar law's bits (the test `lanes_equal_the_scalar_contact_law_bit_for_bit`). A choice
//! between two values ([`Mask::select`]) runs only the branch taken for one contact, and both,
//! keeping the one each lane takes, for several.

use glam::DVec3;
use std::ops::{Add, Div, Mul, Neg, Sub};

/// Numbers: `f64` for one contact, `F<L>` for `L`.
pub(crate) trait Real:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self> + Neg<Output = Self>
{
    /// The truth values of a comparison.
    type Mask: Mask;
    /// 3-vectors of these numbers.
    type Vec: Vec3<Self>;
    /// The number `a` (in every lane).
    fn splat(a: f64) -> Self;
    /// `f64::sqrt`.
    fn sqrt(self) -> Self;
    /// `f64::abs`.
    fn abs(self) -> Self;
    /// `f64::max`.
    fn max(self, o: Self) -> Self;
    /// `self > o`.
    fn gt(self, o: Self) -> Self::Mask;
    /// `self < o`.
    fn lt(self, o: Self) -> Self::Mask;
    /// `self != o`.
    fn ne(self, o: Self) -> Self::Mask;
    /// `f64::is_finite`.
    fn is_finite(self) -> Self::Mask;
    /// The multiple `self * v` (glam's `f64 * DVec3`).
    fn times(self, v: Self::Vec) -> Self::Vec;
}

/// 3-vectors of the numbers `R`.
pub(crate) trait Vec3<R>: Copy + Add<Output = Self> + Sub<Output = Self> + Neg<Output = Self> {
    /// The zero vector.
    const ZERO: Self;
    /// glam's `DVec3::dot`: `x x' + y y' + z z'`, summed left to right.
    fn dot(self, o: Self) -> R;
    /// `self.dot(self)`.
    fn length_squared(self) -> R;
    /// glam's `DVec3::cross`.
    fn cross(self, o: Self) -> Self;
    /// `self * s` (glam's `DVec3 * f64`).
    fn scaled(self, s: R) -> Self;
}

/// Truth values that choose between two values of a kind `T`.
pub(crate) trait Mask: Copy {
    /// `a()` where true, else `b()`: one contact runs only the branch taken.
    fn select<T: Pick<Self>>(self, a: impl FnOnce() -> T, b: impl FnOnce() -> T) -> T;
}

/// Values that a [`Mask`] `M` chooses from, lane by lane.
pub(crate) trait Pick<M>: Sized {
    /// `a` where `m` is true, else `b`.
    fn pick(m: M, a: Self, b: Self) -> Self;
}

impl Pick<bool> for f64 {
    #[inline(always)]
    fn pick(m: bool, a: f64, b: f64) -> f64 {
        if m { a } else { b }
    }
}

impl Pick<bool> for DVec3 {
    #[inline(always)]
    fn pick(m: bool, a: DVec3, b: DVec3) -> DVec3 {
        if m { a } else { b }
    }
}

impl<M: Mask, A: Pick<M>, B: Pick<M>> Pick<M> for (A, B) {
    #[inline(always)]
    fn pick(m: M, a: Self, b: Self) -> Self {
        (A::pick(m, a.0, b.0), B::pick(m, a.1, b.1))
    }
}

impl<M: Mask, A: Pick<M>, B: Pick<M>, C: Pick<M>> Pick<M> for (A, B, C) {
    #[inline(always)]
    fn pick(m: M, a: Self, b: Self) -> Self {
        (A::pick(m, a.0, b.0), B::pick(m, a.1, b.1), C::pick(m, a.2, b.2))
    }
}

impl Mask for bool {
    #[inline(always)]
    fn select<T: Pick<Self>>(self, a: impl FnOnce() -> T, b: impl FnOnce() -> T) -> T {
        if self { a() } else { b() }
    }
}

impl Real for f64 {
    type Mask = bool;
    type Vec = DVec3;
    #[inline(always)]
    fn splat(a: f64) -> Self {
        a
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f64::abs(self)
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        f64::max(self, o)
    }
    #[inline(always)]
    fn gt(self, o: Self) -> bool {
        self > o
    }
    #[inline(always)]
    fn lt(self, o: Self) -> bool {
        self < o
    }
    #[inline(always)]
    fn ne(self, o: Self) -> bool {
        self != o
    }
    #[inline(always)]
    fn is_finite(self) -> bool {
        f64::is_finite(self)
    }
    #[inline(always)]
    fn times(self, v: DVec3) -> DVec3 {
        self * v
    }
}

impl Vec3<f64> for DVec3 {
    const ZERO: Self = DVec3::ZERO;
    #[inline(always)]
    fn dot(self, o: Self) -> f64 {
        DVec3::dot(self, o)
    }
    #[inline(always)]
    fn length_squared(self) -> f64 {
        DVec3::length_squared(self)
    }
    #[inline(always)]
    fn cross(self, o: Self) -> Self {
        DVec3::cross(self, o)
    }
    #[inline(always)]
    fn scaled(self, s: f64) -> Self {
        self * s
    }
}
