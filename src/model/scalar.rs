//! The scalar types the rigid-body algorithms are written over: `f64` for evaluation,
//! [`Interval`] for rigorous enclosures over a box of states (the `sound` bounds), and
//! [`Dual`] for exact directional derivatives (∂g/∂q, Ṁ(q, x)), also over intervals.
//!
//! The algorithms in [`super::dynamics`] are generic over [`Real`], so the same RNEA
//! evaluates a torque, encloses it over a box, or differentiates it.

use std::fmt::Debug;
use std::ops::{Add, AddAssign, Mul, MulAssign, Neg, Sub, SubAssign};

use num_traits::{One, Zero};

/// What the generic rigid-body code needs of a scalar: a ring with sin/cos and
/// constants from `f64`. nalgebra's matrix products and cross products work over it.
pub trait Real:
    nalgebra::Scalar
    + Copy
    + Zero
    + One
    + Neg<Output = Self>
    + nalgebra::ClosedAddAssign
    + nalgebra::ClosedSubAssign
    + nalgebra::ClosedMulAssign
{
    /// The constant `x`.
    fn from_f64(x: f64) -> Self;
    /// (sin x, cos x).
    fn sin_cos(self) -> (Self, Self);
    /// x², which an interval encloses more tightly than x·x (never below 0).
    #[inline]
    fn square(self) -> Self {
        self * self
    }
    /// 1/x, for x away from 0 (the bounds use it on ‖x‖² ≥ 1). An interval that
    /// contains 0 gives (−∞, +∞).
    fn recip(self) -> Self;
    /// √x, for x > 0 (the bounds use it on ‖x‖² ≥ 1); an interval's negative part is
    /// cut off (√ of a negative end is taken as 0).
    fn sqrt(self) -> Self;
}

impl Real for f64 {
    #[inline]
    fn from_f64(x: f64) -> Self {
        x
    }
    #[inline]
    fn sin_cos(self) -> (Self, Self) {
        f64::sin_cos(self)
    }
    #[inline]
    fn recip(self) -> Self {
        1.0 / self
    }
    #[inline]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
}

/// Interval ends smaller than this in magnitude are widened to it (see `outward`).
const TINY: f64 = 1e-290;

/// A closed interval [lo, hi] of reals. Every operation rounds outward (one ulp
/// each side, which covers the correctly rounded +, −, × of IEEE 754 and the
/// ≤ 1 ulp error of `sin`/`cos`), so the true result of a real computation on any
/// points of the operands lies inside the computed interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    pub lo: f64,
    pub hi: f64,
}

impl Interval {
    /// [lo, hi]; the caller keeps lo ≤ hi.
    pub fn new(lo: f64, hi: f64) -> Self {
        Self { lo, hi }
    }
    /// The degenerate interval [x, x].
    pub fn point(x: f64) -> Self {
        Self { lo: x, hi: x }
    }
    pub fn mid(&self) -> f64 {
        0.5 * (self.lo + self.hi)
    }
    /// The distance from `m` (e.g. the rounded [`Self::mid`]) to the farther end, so
    /// that the interval lies in [m − r, m + r] up to the rounding of r itself (the
    /// callers widen their sums for it).
    pub fn radius_about(&self, m: f64) -> f64 {
        (self.hi - m).max(m - self.lo)
    }
    /// Half the width.
    pub fn radius(&self) -> f64 {
        0.5 * (self.hi - self.lo)
    }
    /// max |x| over the interval.
    pub fn mag(&self) -> f64 {
        self.lo.abs().max(self.hi.abs())
    }
    /// The intersection with `o` when both enclose the same quantity; `self` if they
    /// are disjoint (only rounding can make two enclosures of one value disjoint).
    pub fn intersect(self, o: Self) -> Self {
        let lo = self.lo.max(o.lo);
        let hi = self.hi.min(o.hi);
        if lo <= hi { Self::new(lo, hi) } else { self }
    }
    /// min |x| over the interval.
    pub fn mig(&self) -> f64 {
        if self.lo <= 0.0 && self.hi >= 0.0 {
            0.0
        } else {
            self.lo.abs().min(self.hi.abs())
        }
    }
    /// Rounds outward by one ulp, and moves ends of magnitude below [`TINY`] out to
    /// ±TINY or 0: subnormal numbers are exact but very slow on x86, and an
    /// enclosure may always be widened.
    fn outward(lo: f64, hi: f64) -> Self {
        let mut lo = lo.next_down();
        let mut hi = hi.next_up();
        if lo.abs() < TINY {
            lo = if lo > 0.0 { 0.0 } else { -TINY };
        }
        if hi.abs() < TINY {
            hi = if hi < 0.0 { 0.0 } else { TINY };
        }
        Self { lo, hi }
    }
    fn is_exact_zero(&self) -> bool {
        self.lo == 0.0 && self.hi == 0.0
    }
    /// An enclosure of {x² : x in self}, tighter than self·self.
    pub fn square(self) -> Self {
        let (a, b) = (self.mig(), self.mag());
        Self::outward(a * a, b * b).clamp_below_zero()
    }
    fn clamp_below_zero(self) -> Self {
        Self {
            lo: self.lo.max(0.0),
            hi: self.hi,
        }
    }
}

impl Add for Interval {
    type Output = Self;
    #[inline]
    fn add(self, o: Self) -> Self {
        // x + 0 is exact.
        if o.is_exact_zero() {
            return self;
        }
        if self.is_exact_zero() {
            return o;
        }
        Self::outward(self.lo + o.lo, self.hi + o.hi)
    }
}
impl Sub for Interval {
    type Output = Self;
    #[inline]
    fn sub(self, o: Self) -> Self {
        if o.is_exact_zero() {
            return self;
        }
        if self.is_exact_zero() {
            return -o;
        }
        Self::outward(self.lo - o.hi, self.hi - o.lo)
    }
}
impl Mul for Interval {
    type Output = Self;
    #[inline]
    fn mul(self, o: Self) -> Self {
        // x·0 and x·1 are exact.
        if self.is_exact_zero() || o.is_exact_zero() {
            return Self::point(0.0);
        }
        if o.lo == 1.0 && o.hi == 1.0 {
            return self;
        }
        if self.lo == 1.0 && self.hi == 1.0 {
            return o;
        }
        if self.lo == self.hi && o.lo == o.hi {
            let p = self.lo * o.lo;
            return Self::outward(p, p);
        }
        let (a, b, c, d) = (
            self.lo * o.lo,
            self.lo * o.hi,
            self.hi * o.lo,
            self.hi * o.hi,
        );
        Self::outward(a.min(b).min(c.min(d)), a.max(b).max(c.max(d)))
    }
}
impl Neg for Interval {
    type Output = Self;
    #[inline]
    fn neg(self) -> Self {
        Self {
            lo: -self.hi,
            hi: -self.lo,
        }
    }
}
impl AddAssign for Interval {
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}
impl SubAssign for Interval {
    fn sub_assign(&mut self, o: Self) {
        *self = *self - o;
    }
}
impl MulAssign for Interval {
    fn mul_assign(&mut self, o: Self) {
        *self = *self * o;
    }
}
impl Zero for Interval {
    fn zero() -> Self {
        Self::point(0.0)
    }
    fn is_zero(&self) -> bool {
        self.lo == 0.0 && self.hi == 0.0
    }
}
impl One for Interval {
    fn one() -> Self {
        Self::point(1.0)
    }
}

/// Whether [lo, hi] contains a point θ₀ + 2kπ, erring towards yes near the ends.
fn contains_angle(lo: f64, hi: f64, theta0: f64) -> bool {
    let two_pi = std::f64::consts::TAU;
    let k = ((lo - theta0) / two_pi).ceil();
    let p = theta0 + k * two_pi;
    // p ≥ lo up to rounding; also test the previous period in case rounding moved p.
    let slack = 1e-9 * (1.0 + lo.abs().max(hi.abs()));
    p <= hi + slack || (p - two_pi) >= lo - slack
}

fn interval_sin_shifted(x: Interval, shift: f64) -> Interval {
    // sin(x + shift) over x.
    let (lo, hi) = (x.lo + shift, x.hi + shift);
    if !(lo.is_finite() && hi.is_finite()) || hi - lo >= std::f64::consts::TAU {
        return Interval::new(-1.0, 1.0);
    }
    let (a, b) = (lo.sin(), hi.sin());
    let mut low = a.min(b);
    let mut high = a.max(b);
    if contains_angle(lo, hi, std::f64::consts::FRAC_PI_2) {
        high = 1.0;
    }
    if contains_angle(lo, hi, -std::f64::consts::FRAC_PI_2) {
        low = -1.0;
    }
    // sin is within 1 ulp; the shift adds one rounding of the argument (≤ ulp(x),
    // and |sin′| ≤ 1), so widen by a few ulps of the argument as well.
    let arg_err = 4.0 * f64::EPSILON * (1.0 + lo.abs().max(hi.abs()));
    Interval::new(
        (low - arg_err).next_down().max(-1.0),
        (high + arg_err).next_up().min(1.0),
    )
}

impl Real for Interval {
    fn from_f64(x: f64) -> Self {
        Self::point(x)
    }
    fn sin_cos(self) -> (Self, Self) {
        (
            interval_sin_shifted(self, 0.0),
            interval_sin_shifted(self, std::f64::consts::FRAC_PI_2),
        )
    }
    fn square(self) -> Self {
        Interval::square(self)
    }
    /// Division is correctly rounded in IEEE 754, so one ulp outward encloses 1/x
    /// over the interval (1/x is monotone on each side of 0).
    fn recip(self) -> Self {
        if self.lo > 0.0 || self.hi < 0.0 {
            Self::outward(1.0 / self.hi, 1.0 / self.lo)
        } else {
            Self::new(f64::NEG_INFINITY, f64::INFINITY)
        }
    }
    /// √ is correctly rounded in IEEE 754 and monotone: one ulp outward encloses it.
    fn sqrt(self) -> Self {
        let lo = self.lo.max(0.0).sqrt();
        let hi = self.hi.max(0.0).sqrt();
        Self::outward(lo, hi).clamp_below_zero()
    }
}

/// A dual number re + du·ε with ε² = 0: carries one directional derivative exactly
/// (forward-mode automatic differentiation) over any [`Real`], intervals included.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dual<T> {
    pub re: T,
    pub du: T,
}

impl<T: Real> Dual<T> {
    pub fn new(re: T, du: T) -> Self {
        Self { re, du }
    }
    pub fn constant(re: T) -> Self {
        Self { re, du: T::zero() }
    }
}

impl<T: Real> Add for Dual<T> {
    type Output = Self;
    #[inline]
    fn add(self, o: Self) -> Self {
        Self::new(self.re + o.re, self.du + o.du)
    }
}
impl<T: Real> Sub for Dual<T> {
    type Output = Self;
    #[inline]
    fn sub(self, o: Self) -> Self {
        Self::new(self.re - o.re, self.du - o.du)
    }
}
impl<T: Real> Mul for Dual<T> {
    type Output = Self;
    #[inline]
    fn mul(self, o: Self) -> Self {
        Self::new(self.re * o.re, self.re * o.du + self.du * o.re)
    }
}
impl<T: Real> Neg for Dual<T> {
    type Output = Self;
    #[inline]
    fn neg(self) -> Self {
        Self::new(-self.re, -self.du)
    }
}
impl<T: Real> AddAssign for Dual<T> {
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}
impl<T: Real> SubAssign for Dual<T> {
    fn sub_assign(&mut self, o: Self) {
        *self = *self - o;
    }
}
impl<T: Real> MulAssign for Dual<T> {
    fn mul_assign(&mut self, o: Self) {
        *self = *self * o;
    }
}
impl<T: Real> Zero for Dual<T> {
    fn zero() -> Self {
        Self::constant(T::zero())
    }
    fn is_zero(&self) -> bool {
        self.re.is_zero() && self.du.is_zero()
    }
}
impl<T: Real> One for Dual<T> {
    fn one() -> Self {
        Self::constant(T::one())
    }
}
impl<T: Real> Real for Dual<T> {
    fn from_f64(x: f64) -> Self {
        Self::constant(T::from_f64(x))
    }
    fn sin_cos(self) -> (Self, Self) {
        let (s, c) = self.re.sin_cos();
        (Self::new(s, c * self.du), Self::new(c, -(s * self.du)))
    }
    fn square(self) -> Self {
        Self::new(self.re.square(), T::from_f64(2.0) * self.re * self.du)
    }
    fn recip(self) -> Self {
        let r = self.re.recip();
        Self::new(r, -(self.du * r.square()))
    }
    fn sqrt(self) -> Self {
        let s = self.re.sqrt();
        Self::new(s, self.du * s.recip() * T::from_f64(0.5))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interval_sin_cos_enclose_samples() {
        let boxes = [
            (-0.3, 0.2),
            (1.0, 2.0),
            (3.0, 3.3),
            (-7.0, -6.0),
            (-3.2, 3.2),
        ];
        for (lo, hi) in boxes {
            let (s, c) = Interval::new(lo, hi).sin_cos();
            for k in 0..=100 {
                let x: f64 = lo + (hi - lo) * f64::from(k) / 100.0;
                assert!(s.lo <= x.sin() && x.sin() <= s.hi, "sin {x} in {s:?}");
                assert!(c.lo <= x.cos() && x.cos() <= c.hi, "cos {x} in {c:?}");
            }
        }
    }

    #[test]
    fn interval_product_encloses_and_is_outward() {
        let a = Interval::new(-1.0, 2.0);
        let b = Interval::new(-3.0, 0.5);
        let p = a * b;
        assert!(p.lo <= -6.0 && p.hi >= 3.0);
        assert!(p.lo > -6.0 - 1e-12 && p.hi < 3.0 + 1e-12);
        let sq = a.square();
        assert!(sq.lo <= 0.0 && sq.hi >= 4.0 && sq.lo >= 0.0);
    }

    #[test]
    fn interval_recip_and_sqrt_enclose_samples() {
        for (lo, hi) in [(1.0, 6.0), (0.3, 0.31), (-4.0, -0.5), (2.0, 2.0)] {
            let iv = Interval::new(lo, hi);
            let (r, s) = (
                Real::recip(iv),
                Real::sqrt(Interval::new(
                    lo.abs().min(hi.abs()),
                    lo.abs().max(hi.abs()),
                )),
            );
            for k in 0..=50 {
                let x: f64 = lo + (hi - lo) * f64::from(k) / 50.0;
                assert!(r.lo <= 1.0 / x && 1.0 / x <= r.hi, "1/{x} in {r:?}");
                let y = x.abs();
                assert!(s.lo <= y.sqrt() && y.sqrt() <= s.hi, "sqrt {y} in {s:?}");
            }
        }
        let z = Real::recip(Interval::new(-1.0, 1.0));
        assert!(z.lo == f64::NEG_INFINITY && z.hi == f64::INFINITY);
        // d/dx 1/√(x²) = −x/|x|³ at x = 2: −1/4.
        let x = Dual::new(2.0_f64, 1.0);
        let v = Real::sqrt(Real::square(x)).recip();
        assert!((v.re - 0.5).abs() < 1e-15 && (v.du + 0.25).abs() < 1e-15);
    }

    #[test]
    fn dual_differentiates_sin_of_product() {
        // d/dx sin(x·x) = 2x cos(x²)
        let x = Dual::new(0.7_f64, 1.0);
        let (s, _) = (x * x).sin_cos();
        assert!((s.du - 2.0 * 0.7 * (0.49_f64).cos()).abs() < 1e-15);
    }
}
