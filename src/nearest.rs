//! Nearest certified gains: for a saturated-PID gain set that fails Kasac's (34), the
//! K_D, K_I closest in a relative least-squares sense (K_P fixed) that satisfy (34)
//! with a required relative margin ρ:
//!
//! minimise   Σᵢ((K_D,i − K⁰_D,i)/K⁰_D,i)² + Σⱼ((K_I,j − K⁰_I,j)/K⁰_I,j)²
//! subject to k₁·K_D,i ≥ (1 + ρ)·m̄·K_I,j   for every pair i, j
//!            K_I,j ≥ 10⁻⁶·K⁰_I,j          (K_I stays positive definite)
//!
//! The pairwise constraints are exactly k₁λ_m{K_D} ≥ (1 + ρ)λ_M{K_I}m̄ for diagonal
//! gains, so the problem is a convex QP; it is solved with Clarabel in the scaled
//! variables y = K_D/K⁰_D, z = K_I/K⁰_I (a zero initial gain is scaled by 1).
//!
//! This is the only module that uses clarabel.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

/// The least-squares-nearest gains that satisfy a failed (34) with a margin.
#[derive(Debug, Clone, PartialEq, serde::Serialize, utoipa::ToSchema)]
pub struct NearestCertified {
    pub kd: Vec<f64>,
    pub ki: Vec<f64>,
    /// √(Σ((K_D,i − K⁰_D,i)/K⁰_D,i)² + Σ((K_I,i − K⁰_I,i)/K⁰_I,i)²).
    pub relative_distance: f64,
    /// The relative margin asked for: k₁λ_m{K_D} ≥ (1 + margin)·λ_M{K_I}·m̄.
    pub required_margin: f64,
    /// k₁λ_m{K_D}/(λ_M{K_I}·m̄) − 1 at the returned gains.
    pub achieved_margin: f64,
    /// Solver used and its status.
    pub solver: String,
    pub solver_status: String,
    pub solver_iterations: u32,
}

/// Lower limit of z = K_I/K⁰_I.
const MIN_INTEGRAL_RATIO: f64 = 1e-6;

/// Why no nearest gains were produced.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum NearestError {
    #[error("k₁ = λ_m{{K_P}} − k_g = {k1} ≤ 0: no K_D, K_I satisfy (34) with this K_P")]
    Infeasible { k1: f64 },
    #[error("the QP solver (Clarabel) ended with status {status}")]
    Solver { status: String },
}

/// Solves the QP above. `k1` = λ_m{K_P} − k_g, `m_bar` = λ_M{M} + k_c s_M,
/// `required_margin` = ρ (e.g. 0.1 for 10 %).
pub fn nearest_certified(
    kd0: &[f64],
    ki0: &[f64],
    k1: f64,
    m_bar: f64,
    required_margin: f64,
) -> Result<NearestCertified, NearestError> {
    if k1 <= 0.0 {
        return Err(NearestError::Infeasible { k1 });
    }
    let n = kd0.len();
    let scale = |g: f64| if g > 0.0 { g } else { 1.0 };
    let d: Vec<f64> = kd0.iter().map(|&g| scale(g)).collect();
    let c: Vec<f64> = ki0.iter().map(|&g| scale(g)).collect();
    let factor = (1.0 + required_margin) * m_bar;

    // Variables x = [y_1..y_n, z_1..z_n]; objective Σ(y − 1)² + Σ(z − 1)² (constant dropped).
    let p = CscMatrix::new(
        2 * n,
        2 * n,
        (0..=2 * n).collect(),
        (0..2 * n).collect(),
        vec![2.0; 2 * n],
    );
    let q = vec![-2.0; 2 * n];

    // Rows: (i, j) pair constraints at i·n + j, then the K_I floors at n² + j.
    let rows = n * n + n;
    let norm = |i: usize, j: usize| (k1 * d[i]).max(factor * c[j]);
    let mut colptr = Vec::with_capacity(2 * n + 1);
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    colptr.push(0);
    for (i, di) in d.iter().enumerate() {
        for j in 0..n {
            rowval.push(i * n + j);
            nzval.push(-k1 * di / norm(i, j));
        }
        colptr.push(rowval.len());
    }
    for (j, cj) in c.iter().enumerate() {
        for i in 0..n {
            rowval.push(i * n + j);
            nzval.push(factor * cj / norm(i, j));
        }
        rowval.push(n * n + j);
        nzval.push(-1.0);
        colptr.push(rowval.len());
    }
    let a = CscMatrix::new(rows, 2 * n, colptr, rowval, nzval);
    let mut b = vec![0.0; rows];
    for bj in b.iter_mut().skip(n * n) {
        *bj = -MIN_INTEGRAL_RATIO;
    }
    let cones = [SupportedConeT::NonnegativeConeT(rows)];
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .max_iter(200)
        .build()
        .map_err(|e| NearestError::Solver {
            status: format!("settings rejected: {e}"),
        })?;
    let mut solver =
        DefaultSolver::new(&p, &q, &a, &b, &cones, settings).map_err(|e| NearestError::Solver {
            status: format!("setup failed: {e}"),
        })?;
    solver.solve();
    let solution = &solver.solution;
    if !matches!(
        solution.status,
        SolverStatus::Solved | SolverStatus::AlmostSolved
    ) {
        return Err(NearestError::Solver {
            status: format!("{:?}", solution.status),
        });
    }
    let mut kd: Vec<f64> = (0..n).map(|i| d[i] * solution.x[i]).collect();
    let ki: Vec<f64> = (0..n)
        .map(|j| c[j] * solution.x[n + j].max(MIN_INTEGRAL_RATIO))
        .collect();
    let margin_of = |kd: &[f64]| {
        let kd_min = kd.iter().copied().fold(f64::INFINITY, f64::min);
        let ki_max = ki.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        k1 * kd_min / (ki_max * m_bar) - 1.0
    };
    // The interior-point solution meets the constraints to the solver's tolerance
    // (~1e-8); lift K_D by that sliver so the required margin holds exactly.
    let achieved = margin_of(&kd);
    if achieved.is_nan() || achieved < required_margin {
        let lift = (1.0 + required_margin) / (1.0 + achieved);
        if lift.is_finite() && lift > 0.0 {
            kd.iter_mut().for_each(|g| *g *= lift);
        }
    }
    let achieved_margin = margin_of(&kd);
    let relative_distance = kd
        .iter()
        .zip(&d)
        .zip(kd0)
        .map(|((g, s), g0)| ((g - g0) / s).powi(2))
        .chain(
            ki.iter()
                .zip(&c)
                .zip(ki0)
                .map(|((g, s), g0)| ((g - g0) / s).powi(2)),
        )
        .sum::<f64>()
        .sqrt();
    Ok(NearestCertified {
        kd,
        ki,
        relative_distance,
        required_margin,
        achieved_margin,
        solver: "clarabel".to_string(),
        solver_status: format!("{:?}", solution.status),
        solver_iterations: solution.iterations,
    })
}
