//! The five quantities at a point (f64) and as functions of a box's coordinates
//! (`BoxFunction`, written once over any `Real`: f64, intervals, duals). The module
//! doc of `model::bounds` states what each one is and how it is enclosed.

#[allow(unused_imports)]
use super::*;

// ---------------------------------------------------------------------------------
// Point (f64) evaluations.

pub(super) fn gravity_jacobian(model: &Model, q: &[f64]) -> DMatrix<f64> {
    let n = model.dof();
    DMatrix::from_row_slice(n, n, &GravityJacobianFn.eval(model, q))
}

/// Ṁ(q, x) = Σᵢ xᵢ ∂M/∂qᵢ.
pub(super) fn mass_matrix_derivative(model: &Model, q: &[f64], x: &[f64]) -> DMatrix<f64> {
    let n = model.dof();
    let p: Vec<f64> = q.iter().chain(x).copied().collect();
    DMatrix::from_row_slice(n, n, &MassMatrixDerivativeFn.eval(model, &p))
}

/// Most sweeps the SVD may take before [`spectral_norm`] gives up (it converges in
/// a few per singular value; the cap only stops a pathological input).
pub(super) const MAX_SVD_ITERATIONS: usize = 10_000;

/// ‖A‖₂, the largest singular value; 0 for an empty matrix.
///
/// Never panics: nalgebra's ordered SVD panics on a NaN singular value ("Singular
/// value was NaN") and may iterate forever on non-finite input, so a matrix with a
/// NaN or ∞ entry gives +∞ without calling it, and so does an SVD that does not
/// converge or yields a NaN. +∞ is a sound (useless) upper bound of the norm, and
/// the searches skip non-finite point values. Validated models are finite and
/// capped (see [`crate::model::urdf::MAX_LENGTH`]), so this is a safety net.
pub(super) fn spectral_norm(a: &DMatrix<f64>) -> f64 {
    if a.is_empty() {
        return 0.0;
    }
    if !a.iter().all(|x| x.is_finite()) {
        return f64::INFINITY;
    }
    let svd = nalgebra::SVD::try_new_unordered(
        a.clone(),
        false,
        false,
        5.0 * f64::EPSILON,
        MAX_SVD_ITERATIONS,
    );
    match svd {
        Some(svd) => {
            svd.singular_values.iter().fold(
                0.0,
                |m, &s| {
                    if s.is_nan() { f64::INFINITY } else { m.max(s) }
                },
            )
        }
        None => f64::INFINITY,
    }
}

/// (λ_min, λ_max) of the symmetric part of `a`.
///
/// Never panics: a matrix with a NaN or ∞ entry (on which nalgebra's symmetric
/// eigen-solver may loop or return NaN) gives (−∞, +∞) without calling the solver,
/// a sound enclosure of both (a lower bound of λ_min, an upper bound of λ_max), and
/// so do a NaN eigenvalue and a non-square matrix; an empty matrix gives (0, 0). On finite input the
/// implicit QR iteration converges (the solver scales by the largest entry first).
pub(super) fn symmetric_extremes(a: &DMatrix<f64>) -> (f64, f64) {
    if a.is_empty() {
        return (0.0, 0.0);
    }
    if !a.is_square() || !a.iter().all(|x| x.is_finite()) {
        return (f64::NEG_INFINITY, f64::INFINITY);
    }
    let sym = (a + a.transpose()) * 0.5;
    if !sym.iter().all(|x| x.is_finite()) {
        // (a + aᵀ) overflowed: entries near f64::MAX.
        return (f64::NEG_INFINITY, f64::INFINITY);
    }
    let e = sym.symmetric_eigenvalues();
    if e.iter().any(|x| x.is_nan()) {
        return (f64::NEG_INFINITY, f64::INFINITY);
    }
    (e.min(), e.max())
}

/// Which of the five quantities.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Quantity {
    LambdaMax,
    LambdaMin,
    Kc,
    Kg,
    Km,
}

impl Quantity {
    /// The contract's name ([`QUANTITY_NAMES`]).
    pub(super) fn name(self) -> &'static str {
        match self {
            Self::LambdaMax => "lambda_max",
            Self::LambdaMin => "lambda_min",
            Self::Kc => "k_c",
            Self::Kg => "k_g",
            Self::Km => "k_m",
        }
    }

    pub(super) fn has_direction(self) -> bool {
        matches!(self, Self::Kc | Self::Km)
    }
    /// Quantities of M, C, Ṁ ignore the base joints.
    pub(super) fn ignores_base_joints(self) -> bool {
        !matches!(self, Self::Kg)
    }
}

/// The quantity at a point (x is normalised here), signed so that larger is worse:
/// λ_min is returned negated.
pub(super) fn point_value(model: &Model, q: Quantity, qv: &[f64], x: &[f64]) -> f64 {
    match q {
        Quantity::LambdaMax => symmetric_extremes(&mass_matrix(model, qv)).1,
        Quantity::LambdaMin => -symmetric_extremes(&mass_matrix(model, qv)).0,
        Quantity::Kg => spectral_norm(&gravity_jacobian(model, qv)),
        Quantity::Kc => {
            let norm2: f64 = x.iter().map(|v| v * v).sum();
            if norm2 <= 0.0 {
                return 0.0;
            }
            coriolis_times_velocity(model, qv, x).norm() / norm2
        }
        Quantity::Km => {
            let norm = x.iter().map(|v| v * v).sum::<f64>().sqrt();
            if norm <= 0.0 {
                return 0.0;
            }
            spectral_norm(&mass_matrix_derivative(model, qv, x)) / norm
        }
    }
}

// ---------------------------------------------------------------------------------
// Box (interval) evaluations.

/// A function of the box coordinates p = (q, x), written once over any [`Real`]: it
/// is evaluated in f64, enclosed over a box in intervals, and differentiated with
/// duals (for the mean-value form).
pub(super) trait BoxFunction {
    fn eval<T: Real>(&self, model: &Model, p: &[T]) -> Vec<T>;
}

/// M(q), row-major; p = (q, ·). One CRBA pass.
pub(super) struct MassMatrixFn;
impl BoxFunction for MassMatrixFn {
    fn eval<T: Real>(&self, model: &Model, p: &[T]) -> Vec<T> {
        mass_matrix_generic(model, &p[..model.dof()])
    }
}

/// ∂g/∂q, row-major (row i = ∂gᵢ); p = (q, ·). Dual parts of the composite-body
/// gravity (`gravity_generic`), one seeded pass per column.
pub(super) struct GravityJacobianFn;
impl BoxFunction for GravityJacobianFn {
    fn eval<T: Real>(&self, model: &Model, p: &[T]) -> Vec<T> {
        let n = model.dof();
        let mut out = vec![T::zero(); n * n];
        for k in 0..n {
            let qk: Vec<Dual<T>> = p[..n]
                .iter()
                .enumerate()
                .map(|(i, &v)| Dual::new(v, if i == k { T::one() } else { T::zero() }))
                .collect();
            for (i, ti) in gravity_generic(model, &qk).into_iter().enumerate() {
                out[i * n + k] = ti.du;
            }
        }
        out
    }
}

/// Ṁ(q, x) = Σᵢ xᵢ ∂M/∂qᵢ, row-major; p = (q, x): the dual part of CRBA at q + εx.
pub(super) struct MassMatrixDerivativeFn;
impl BoxFunction for MassMatrixDerivativeFn {
    fn eval<T: Real>(&self, model: &Model, p: &[T]) -> Vec<T> {
        let n = model.dof();
        let qd: Vec<Dual<T>> = p[..n]
            .iter()
            .zip(&p[n..])
            .map(|(&a, &b)| Dual::new(a, b))
            .collect();
        mass_matrix_generic(model, &qd)
            .into_iter()
            .map(|v| v.du)
            .collect()
    }
}

/// C(q, x)x/‖x‖²; p = (q, x). On a face box ‖x‖² ≥ 1, so the reciprocal is finite.
pub(super) struct NormalisedCoriolisFn;
impl BoxFunction for NormalisedCoriolisFn {
    fn eval<T: Real>(&self, model: &Model, p: &[T]) -> Vec<T> {
        let n = model.dof();
        let zero = vec![T::zero(); n];
        let s = p[n..]
            .iter()
            .fold(T::zero(), |a, &x| a + x.square())
            .recip();
        rnea_generic(model, &p[..n], &p[n..], &zero, false)
            .into_iter()
            .map(|h| h * s)
            .collect()
    }
}

/// Ṁ(q, x)/‖x‖, row-major; p = (q, x).
pub(super) struct NormalisedMassMatrixDerivativeFn;
impl BoxFunction for NormalisedMassMatrixDerivativeFn {
    fn eval<T: Real>(&self, model: &Model, p: &[T]) -> Vec<T> {
        let n = model.dof();
        let s = p[n..]
            .iter()
            .fold(T::zero(), |a, &x| a + x.square())
            .sqrt()
            .recip();
        MassMatrixDerivativeFn
            .eval(model, p)
            .into_iter()
            .map(|v| v * s)
            .collect()
    }
}

/// Dᵢ = ∂M/∂qᵢ (row-major) for every joint i, one dual CRBA pass each; 0 exactly for
/// a joint on the base, on which M does not depend (module doc).
pub(super) fn mass_matrix_partials<T: Real>(model: &Model, q: &[T]) -> Vec<Vec<T>> {
    let n = model.dof();
    (0..n)
        .map(|i| {
            if model.joints[i].parent.is_none() {
                return vec![T::zero(); n * n];
            }
            let seeded: Vec<Dual<T>> = q
                .iter()
                .enumerate()
                .map(|(k, &v)| Dual::new(v, if k == i { T::one() } else { T::zero() }))
                .collect();
            mass_matrix_generic(model, &seeded)
                .into_iter()
                .map(|v| v.du)
                .collect()
        })
        .collect()
}

/// The mode-1 unfolding of the Christoffel tensor, n × n² row-major: row k, column
/// (i, j) holds Γₖᵢⱼ = ½(∂M_kj/∂qᵢ + ∂M_ki/∂qⱼ − ∂M_ij/∂qₖ); p = (q, ·).
pub(super) struct ChristoffelUnfoldingFn;
impl BoxFunction for ChristoffelUnfoldingFn {
    fn eval<T: Real>(&self, model: &Model, p: &[T]) -> Vec<T> {
        let n = model.dof();
        let d = mass_matrix_partials(model, &p[..n]);
        let half = T::from_f64(0.5);
        let mut out = Vec::with_capacity(n * n * n);
        for k in 0..n {
            for i in 0..n {
                for j in 0..n {
                    out.push((d[i][k * n + j] + d[j][k * n + i] - d[k][i * n + j]) * half);
                }
            }
        }
        out
    }
}

/// The mode-1 unfolding of ∂M/∂q, n × n² row-major: row r, column (c, i) holds
/// ∂M_rc/∂qᵢ; p = (q, ·).
pub(super) struct MassDerivativeUnfoldingFn;
impl BoxFunction for MassDerivativeUnfoldingFn {
    fn eval<T: Real>(&self, model: &Model, p: &[T]) -> Vec<T> {
        let n = model.dof();
        let d = mass_matrix_partials(model, &p[..n]);
        let mut out = Vec::with_capacity(n * n * n);
        for r in 0..n {
            for c in 0..n {
                for di in &d {
                    out.push(di[r * n + c]);
                }
            }
        }
        out
    }
}
