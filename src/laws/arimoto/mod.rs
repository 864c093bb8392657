//! Arimoto & Miyazaki, "Stability and robustness of PID feedback control for robot
//! manipulators of sensory capability": PD and PID with gravity compensation,
//! A = K_D (velocity gains), B = K_P, C = K_I, all diagonal.
//!
//! # PD + gravity compensation (Sec. 1)
//! With u = g(θ) − Aθ̇ − B(θ − θ₀), the energy W (11) has Ẇ = −θ̇ᵀAθ̇ (14), so the
//! target is asymptotically stable for any A > 0, B > 0 (LaSalle). Conditions
//! `arimoto.pd_a_positive`, `arimoto.pd_b_positive`.
//!
//! # PID + gravity compensation (Sec. 2)
//! The paper's conditions are (32): C > 0, A > R₀ with R₀ > R(θ) for all θ, and
//! B > A + 2α⁻¹C, plus (34): α small enough that, on Ω = {‖θ − θ₀‖ < π},
//!
//! ```text
//! A − (α/2)A − αR(θ) + (α/2)Σᵢ(θᵢ − θ₀ᵢ)∂R/∂θᵢ > ½A.                      (34)
//! ```
//!
//! gaintune takes R₀ = λ_max{M}·I and evaluates this sufficient form of (34). Since A
//! is diagonal and positive, for 0 < α < 1 the smallest eigenvalue of ((1 − α)/2)A is
//! ((1 − α)/2)λ_m{A}; λ_max(R) ≤ λ_max{M}; and with k_m such that
//! ‖Σᵢxᵢ∂R/∂θᵢ‖₂ ≤ k_m‖x‖, the sum is bounded by k_m‖θ − θ₀‖ < πk_m on Ω. So (34) holds
//! on Ω whenever
//!
//! ```text
//! ((1 − α)/2)·λ_m{A} − α·λ_max{M} − (α/2)·π·k_m ≥ 0
//!   ⇔  α ≤ α_hi = λ_m{A} / (λ_m{A} + 2λ_max{M} + π·k_m)   (< 1).
//! ```
//!
//! B > A + 2α⁻¹C holds joint by joint iff α > 2cᵢ/(bᵢ − aᵢ) with bᵢ > aᵢ, so an α exists
//! in (α_lo, α_hi] with α_lo = maxᵢ 2cᵢ/(bᵢ − aᵢ) exactly when
//!
//! ```text
//! minᵢ (bᵢ − aᵢ − 2cᵢ/α_hi) > 0,                         (`arimoto.alpha_exists`)
//! ```
//!
//! which is finite for every input (it does not divide by bᵢ − aᵢ). The Lyapunov
//! matrix (29) is then positive definite, as the paper states: by Schur complements it
//! needs αC > 0, and B − α⁻¹C > α²R, which follows from B − α⁻¹C > A + α⁻¹C > A > R₀ ≥ R
//! and α < 1. Without a stated disturbance the certificate assumes exact gravity
//! compensation and no friction or payload error (f of (18)–(21) is zero). With one
//! (a bias, k₁ and k₂ of (21), a payload range, friction), [`disturbance`] adds the
//! conditions that follow from (35) and the bound (21), with their proof: the
//! paper's own robustness argument (36)–(37) needs constants k₃…k₆ that bounds alone
//! do not give, so gaintune uses its own, stated there. DC motors between the
//! controller and the joints (Sec. 3) are [`motors`]: without inductance they add
//! their back-EMF to A, with it the loop is not certified.
//!
//! # The region of attraction (`arimoto.initial_state_in_domain`)
//!
//! The theorem is local: Ẇ ≤ 0 is shown only on Ω = {‖θ − θ₀‖ < π}, and convergence
//! holds from some Ω₀ ⊂ Ω. gaintune proves the start is in such an Ω₀. With exact
//! compensation (d = 0, ξ = η) a run from rest at q0 with a zero integral starts at
//! x(0) = (p, θ − θ₀, ξ) = (0, e₀, 0), e₀ = q0 − q_d, where (29) gives
//! W(x(0)) = ½e₀ᵀBe₀ ≤ ½λ_M{B}‖e₀‖². For any x, minimising W over ξ (ξ = −e/α) and
//! over p (p = −αRe) leaves
//!
//! ```text
//! W(x) ≥ ½ eᵀ(B − α⁻¹C − α²R(θ))e ≥ ½ c(α)‖e‖²,   c(α) = minᵢ(bᵢ − cᵢ/α) − α²λ_max{M}.
//! ```
//!
//! For α in the certified interval c(α) > λ_max{M}(1 − α²) > 0 (B − α⁻¹C > A > R₀).
//! The sublevel sets of W are compact: W ≥ ½xᵀP̄x with R⁻¹(θ) replaced by
//! λ_max{M}⁻¹I in (29), and P̄ ≻ 0 exactly when c(α) > 0 (Schur complements: αC > 0,
//! then B − α⁻¹C − α²λ_max{M} > 0, then λ_max{M}⁻¹ > 0). If ½λ_M{B}‖e₀‖² < ½c(α)π², the sublevel set {W ≤ W(x(0))} ∩ Ω stays away
//! from the boundary ‖e‖ = π (where W ≥ ½c(α)π²), so the trajectory, along which W
//! cannot increase inside Ω, never leaves it, and LaSalle applies there. The start
//! is therefore certified when
//!
//! ```text
//! ‖q0 − q_d‖ < r = π·√(c(α)/λ_M{B}),
//! ```
//!
//! with α chosen in the interval to maximise c (a concave function of α; golden
//! section). The report gives r and that α.

pub mod disturbance;
mod gains;
pub mod motors;
pub mod region;
mod request;
pub mod sampled;
pub mod tune;

pub use gains::{GravityCompensatedGains, Pd, Pid};
pub use request::{PdGravityCompensation, PidGravityCompensation};

use crate::bounds::RobotBounds;
use crate::gains::min_entry;
use crate::laws::LawName;
use crate::laws::report::{AlphaLimit, Condition, StabilityReport};

/// The region the PID certificate covers (Arimoto–Miyazaki (28)).
pub const PID_DOMAIN: &str =
    "local: ‖θ − θ₀‖ < π (Arimoto–Miyazaki (28)), with exact gravity compensation";
/// The region the PD certificate covers.
pub const PD_DOMAIN: &str = "global, with exact gravity compensation (Arimoto–Miyazaki Sec. 1)";

/// The region's fit as a condition writes it when the start is the target (W(0) = 0,
/// every ρᵢ = 0, the fit unbounded).
const FIT_AT_TARGET: f64 = 1e12;

/// Radius of Ω in (28): ‖θ − θ₀‖ < π.
const DOMAIN_RADIUS: f64 = std::f64::consts::PI;

/// With a torque limit and a target: the torque the law commands at t = 0, from rest
/// at q0 with a zero integral, is ĝ(q0) − B(q0 − q_d) ((7), (24); ĝ the controller
/// model's gravity), and it must be within u_max for the run to start as the
/// theorem's loop (issue #26). On bounds without a model |ĝᵢ(q0)| ≤ g_max,i
/// (`robot.bounds.gravity_max`) bounds it; without either nothing is pushed here,
/// and `commands` withholds the certificate (`torque.gravity_unknown`). The motion
/// after t = 0 is not covered: the theorem's assumption, which a check on a model
/// simulates.
pub fn push_start_torque(
    report: &mut StabilityReport,
    gains: &GravityCompensatedGains,
    task: &crate::laws::Task<'_>,
) {
    let (Some(u_max), Some(q_d)) = (task.u_max, task.q_d) else {
        return;
    };
    let step = |i: usize| {
        gains.kp.get(i).copied().unwrap_or(0.0)
            * (task.q0.get(i).copied().unwrap_or(0.0) - q_d.get(i).copied().unwrap_or(0.0))
    };
    let start: Vec<f64> = match (task.model, task.bounds.gravity_torque_max()) {
        (Some(m), _) => {
            let g = crate::model::dynamics::gravity_torque(&m.robot.nominal(), task.q0);
            (0..u_max.len())
                .map(|i| (g.get(i).copied().unwrap_or(0.0) - step(i)).abs())
                .collect()
        }
        (None, Some(g_max)) => (0..u_max.len())
            .map(|i| g_max.get(i).copied().unwrap_or(0.0) + step(i).abs())
            .collect(),
        (None, None) => return,
    };
    let used = crate::gains::limit_fraction(&start, u_max);
    report.push_condition(Condition::greater(
        "arimoto.start_torque_within_limit",
        "Arimoto–Miyazaki (7), (24) at t = 0: from rest at q0 with a zero integral the law commands ĝ(q0) − B(q0 − q_d) (the theorem assumes it is delivered)",
        "maxᵢ |ĝᵢ(q0) − bᵢ(q0,ᵢ − q_d,ᵢ)| / u_max,i < 1 (on bounds without a model, (g_max,i + bᵢ|q0,ᵢ − q_d,ᵢ|)/u_max,i): lhs 1, rhs the fraction of u_max the start uses",
        1.0,
        used,
    ));
}

/// Whether a PID certificate on the motion's box counts the plant's viscous friction
/// as damping, A + F_v (`region`, "Viscous friction"): bounds proved on the box, a
/// plant with viscous friction, and no other disturbance.
pub fn friction_is_damping(task: &crate::laws::Task<'_>) -> bool {
    let on_box = task
        .model
        .is_some_and(|m| m.detail.domain_kind == crate::model::bounds::BoundsDomain::Motion);
    on_box
        && task
            .friction
            .is_some_and(crate::sim::friction::Friction::has_viscous)
}

/// The torque on the motion's sublevel set (issue #28, item 2; `region`'s module
/// doc, "The torque on the set"): with bounds proved on the box `region`, a torque
/// limit and a model, every state of {W ≤ W(0)} commands
/// |uᵢ| ≤ sup |ĝᵢ| over q_d ± ρ + Vᵢ ([`region::pid_torque_bound`]), which must be
/// reported as [`crate::laws::report::TorqueOnSet`]: when within u_max no state of the set
/// saturates, and the simulation confirms rather than decides. Set only when the
/// region's conditions hold (ρ and α exist); without λ_min{M} over the box the
/// bound is infinite. `gains` are the loop's (A + G through DC motors, `motors`),
/// which keep the state in the set; `command` the law's own, whose command
/// ĝ − Aθ̇ − Be − Cξ is what u_max clamps (`region`, "Through DC motors").
pub fn push_torque_on_region(
    report: &mut StabilityReport,
    (gains, command): (&GravityCompensatedGains, &GravityCompensatedGains),
    task: &crate::laws::Task<'_>,
    region: &[[f64; 2]],
) {
    use crate::model::scalar::Interval;
    let (Some(u_max), Some(q_d), Some(model)) = (task.u_max, task.q_d, task.model) else {
        return;
    };
    let Some(k_m) = task.bounds.inertia_derivative_bound() else {
        return;
    };
    let lambda_max = task.bounds.mass_matrix_max_eigenvalue();
    let geometry = region::RegionGeometry::new(region, q_d);
    let boxed = task.disturbance.and_then(disturbance::Disturbance::on_box);
    let start = region::Start {
        q0: task.q0,
        q_d,
        disturbance: boxed.as_ref(),
    };
    let f = region::fit(gains, lambda_max, k_m, &geometry, &start);
    if !f.holds() {
        return;
    }
    let w0 = f.start_level;
    let lambda_min = task.bounds.mass_matrix_min_eigenvalue().unwrap_or(0.0);
    // Under a disturbance the integral holds −C⁻¹d at the target (ξ = η + C⁻¹d), so
    // the command is the set's PID part plus d: |dᵢ| at the payload range's worse end.
    let bias = boxed
        .as_ref()
        .map_or_else(|| vec![0.0; q_d.len()], |d| d.largest_bias(q_d.len()));
    let pid: Vec<f64> = region::pid_torque_bound(command, lambda_max, lambda_min, f.alpha, w0)
        .iter()
        .zip(&bias)
        .map(|(v, d)| v + d)
        .collect();
    let integral: Vec<f64> = region::pid_integral_bound(command, lambda_max, f.alpha, w0)
        .iter()
        .zip(&bias)
        .map(|(v, d)| (v + d).next_up())
        .collect();
    let reach: Vec<Interval> = q_d
        .iter()
        .zip(&f.rho)
        .map(|(q, r)| Interval::new(q - r, q + r))
        .collect();
    let gravity = crate::model::dynamics::gravity_generic(&model.robot.nominal(), &reach);
    let bound: Vec<f64> = gravity
        .iter()
        .zip(&pid)
        .map(|(g, v)| (g.mag() + v).next_up())
        .collect();
    let fraction = crate::gains::limit_fraction(&bound, u_max);
    // A proof needs λ_min{M} proved from below: sampled bounds estimate it from above
    // (review of issue #28, F1).
    let sound = task.bounds.method() == crate::bounds::BoundsMethod::Sound;
    // Through motors whose loop is not (45) (inductance) or whose rotors the bounds
    // do not cover (low gear ratios), neither the set's invariance nor this bound is
    // proved: it is the reduced loop's (review of issue #28, motors, F2).
    let reduced_only = ["arimoto.motor_inductance", "arimoto.rotor_coupling"]
        .iter()
        .find(|id| report.is_blocked_by(id));
    let proved = fraction < 1.0 && sound && reduced_only.is_none();
    report.notes.push(if let Some(id) = reduced_only.filter(|_| fraction < 1.0 && sound) {
        format!(
            "the torque on the whole sublevel set is at most {} × u_max for the reduced loop (ε = 0, rotors on M's diagonal) only, not proved for this one ({id}): the limit holds on this start's simulated run only",
            crate::format::num(fraction)
        )
    } else if proved {
        format!(
            "the torque is proved within u_max on the whole sublevel set (at most {:.1} % of it): the simulation confirms it",
            100.0 * fraction
        )
    } else if !sound {
        format!(
            "the torque on the whole sublevel set is estimated at most {} × u_max on {} bounds, not proved (stability.torque_on_set): the limit holds on this start's simulated run only",
            crate::format::num(fraction),
            task.bounds.method().name()
        )
    } else {
        format!(
            "the torque limit holds on this start's simulated run only: on the whole sublevel set the torque is bounded only by {} × u_max (stability.torque_on_set), since the set lets W(0) = {} J go into any joint's velocity",
            crate::format::num(fraction),
            crate::format::num(w0)
        )
    });
    report.torque_on_set = Some(crate::laws::report::TorqueOnSet {
        proved,
        fraction,
        bound,
        gravity: gravity.iter().map(Interval::mag).collect(),
        integral,
        set: "{W ≤ W(0)} of (29) inside the motion's box: |uᵢ| ≤ sup over q_d ± ρ of |ĝᵢ| + √(2W(0)(aᵢ²/λ_min{M} + (αuᵢ² + 2cᵢuᵢ + βᵢcᵢ)/(αdᵢ))) (+ |dᵢ| under a disturbance's bias d, W(0) then at ξ(0) = C⁻¹d and the worst payload), uᵢ = αaᵢ − bᵢ, βᵢ = bᵢ − α²λ_max{M}, dᵢ = βᵢ − cᵢ/α (aᵢ of the law's own A, α of the loop's: A + G through DC motors, with M + D for M, + F_v with viscous friction)",
    });
}

/// PD with exact gravity compensation under Coulomb friction (issue #27): with
/// φ_c(θ̇) ∈ F_c·Sign(θ̇) (set-valued at rest) and viscous friction F_v, the energy
/// V = ½θ̇ᵀMθ̇ + ½eᵀBe has V̇ = −θ̇ᵀ(A + F_v)θ̇ − θ̇ᵀφ_c ≤ −θ̇ᵀAθ̇ (friction
/// dissipates), so by LaSalle's principle for the Filippov solutions the arm comes
/// to rest in the largest invariant set of {θ̇ = 0}: at rest Mθ̈ = −Be − φ_c with
/// φ_c,ᵢ ∈ [−F_c,ᵢ, F_c,ᵢ], which stays at rest exactly when |bᵢeᵢ| ≤ F_c,ᵢ. So the
/// PD converges to within |eᵢ| ≤ F_c,ᵢ/bᵢ of the target, not to it: the domain
/// says so (static friction holds the arm wherever the spring force is below it).
/// The simulated plant's smoothed F_c·tanh(q̇/v_s) is viscous near rest and creeps
/// on towards e = 0, more slowly than the real arm stops.
///
/// With a torque limit, the arm may come to rest anywhere in that box, where the
/// law commands ĝ(q) − Be with |bᵢeᵢ| ≤ F_c,ᵢ: so |τᵢ| ≤ sup_box |ĝᵢ| + F_c,ᵢ, with
/// the supremum from the interval gravity over the box (`gravity_generic` over
/// [`crate::model::scalar::Interval`], outward rounded), which must be within u_max
/// (`arimoto.pd_rest_torque_within_limit`; on bounds alone g_max,ᵢ + F_c,ᵢ).
pub fn pd_coulomb_offset(
    report: &mut StabilityReport,
    gains: &GravityCompensatedGains,
    friction: &crate::sim::friction::Friction,
    task: &crate::laws::Task<'_>,
) {
    let offset: Vec<f64> = friction
        .coulomb
        .iter()
        .zip(&gains.kp)
        .map(|(fc, b)| fc / b)
        .collect();
    if let (Some(u_max), Some(q_d)) = (task.u_max, task.q_d) {
        use crate::model::scalar::Interval;
        let rest: Option<Vec<f64>> = match (task.model, task.bounds.gravity_torque_max()) {
            (Some(m), _) => {
                let model = m.robot.nominal();
                let boxed: Vec<Interval> = q_d
                    .iter()
                    .zip(&offset)
                    .map(|(q, o)| Interval::new(q - o, q + o))
                    .collect();
                let g = crate::model::dynamics::gravity_generic(&model, &boxed);
                Some(g.iter().map(Interval::mag).collect())
            }
            (None, Some(g_max)) => Some(g_max.to_vec()),
            (None, None) => None,
        };
        if let Some(rest) = rest {
            let used = rest
                .iter()
                .zip(&friction.coulomb)
                .zip(u_max)
                .map(|((g, fc), u)| (g + fc) / u)
                .fold(0.0, f64::max);
            report.push_condition(Condition::greater(
                "arimoto.pd_rest_torque_within_limit",
                "Arimoto–Miyazaki Sec. 1 under Coulomb friction: at rest within |eᵢ| ≤ F_c,ᵢ/bᵢ the PD commands ĝ(q) − Be, |bᵢeᵢ| ≤ F_c,ᵢ (the theorem assumes it is delivered)",
                "maxᵢ (sup over the rest box of |ĝᵢ(q)| + F_c,ᵢ)/u_max,i < 1, the supremum by interval arithmetic (on bounds alone g_max,i): lhs 1, rhs the fraction used",
                1.0,
                used,
            ));
        }
    }
    report.domain = format!(
        "{}; under the plant's Coulomb friction the arm comes to rest within |q_i − q_d,i| ≤ F_c,i/b_i = [{}] rad of the target (not at it): static friction holds it wherever the spring force is below F_c",
        report.domain,
        offset
            .iter()
            .map(|o| crate::format::num(*o))
            .collect::<Vec<_>>()
            .join(", ")
    );
}

/// α_lo = maxᵢ 2cᵢ/(bᵢ − aᵢ), the least α of (32)'s B > A + 2α⁻¹C (∞ when some
/// bᵢ ≤ aᵢ: no α serves).
pub fn alpha_lower(gains: &GravityCompensatedGains) -> f64 {
    gains
        .kp
        .iter()
        .zip(&gains.kd)
        .zip(&gains.ki)
        .map(|((b, a), c)| {
            if b > a {
                2.0 * c / (b - a)
            } else {
                f64::INFINITY
            }
        })
        .fold(0.0, f64::max)
}

/// (32)'s C > 0, the same on every domain.
fn eq32_c_condition(gains: &GravityCompensatedGains) -> Condition {
    Condition::greater(
        "arimoto.eq32_c_positive",
        "Arimoto–Miyazaki, eq. (32): C > 0",
        "λ_m{C} = λ_m{K_I} > 0",
        min_entry(&gains.ki),
        0.0,
    )
}

/// The largest α for which the sufficient form of (34) holds on Ω (module docs).
pub fn alpha_upper(kd: &[f64], lambda_max: f64, k_m: f64) -> f64 {
    let a_min = min_entry(kd);
    a_min / (a_min + 2.0 * lambda_max + DOMAIN_RADIUS * k_m)
}

/// PID with gravity compensation. `k_m` is the bound on ∂M/∂q (module docs). With
/// `region` (bounds proved on that box, `bounds_options.domain: "motion"`), q_d and
/// no disturbance, the certificate is [`region`]'s: the sublevel set keeps the state
/// in the box.
pub fn pid_certificate(
    bounds: &RobotBounds,
    k_m: f64,
    gains: &GravityCompensatedGains,
    q_d: Option<&[f64]>,
    q0: &[f64],
    disturbance: Option<&disturbance::Disturbance>,
    region: Option<&[[f64; 2]]>,
) -> StabilityReport {
    if let (Some(region), Some(q_d)) = (region, q_d) {
        let start = region::Start {
            q0,
            q_d,
            disturbance,
        };
        return pid_certificate_on_region(bounds, k_m, gains, &start, region);
    }
    let lambda_max = bounds.mass_matrix_max_eigenvalue();
    let alpha_hi = alpha_upper(&gains.kd, lambda_max, k_m);
    let slack = gains
        .kp
        .iter()
        .zip(&gains.kd)
        .zip(&gains.ki)
        .map(|((b, a), c)| b - a - 2.0 * c / alpha_hi)
        .fold(f64::INFINITY, f64::min);
    let conditions = vec![
        eq32_c_condition(gains),
        Condition::greater(
            "arimoto.eq32_a_exceeds_r0",
            "Arimoto–Miyazaki, eq. (32): A > R₀, R₀ = λ_max{M}·I",
            "λ_m{A} = λ_m{K_D} > λ_max{M}",
            min_entry(&gains.kd),
            lambda_max,
        ),
        Condition::greater(
            "arimoto.alpha_exists",
            "Arimoto–Miyazaki, eqs. (32) B > A + 2α⁻¹C and (34) on ‖θ − θ₀‖ < π",
            "minᵢ(bᵢ − aᵢ − 2cᵢ/α_hi) > 0, α_hi = λ_m{A}/(λ_m{A} + 2λ_max{M} + π·k_m)",
            slack,
            0.0,
        ),
    ];
    let mut report = StabilityReport::from_conditions(
        LawName::PidGravityCompensation,
        bounds.method(),
        PID_DOMAIN,
        conditions,
    );
    report.alpha_limits.push(AlphaLimit {
        kind: "upper",
        value: alpha_hi,
        source: "Arimoto–Miyazaki, eq. (34), sufficient form: α ≤ λ_m{A}/(λ_m{A} + 2λ_max{M} + π·k_m)",
    });
    if slack > 0.0 {
        // Every bᵢ > aᵢ here (slack > 0), so α_lo is finite.
        let alpha_lo = alpha_lower(gains);
        report.alpha_limits.push(AlphaLimit {
            kind: "lower",
            value: alpha_lo,
            source: "Arimoto–Miyazaki, eq. (32): α > maxᵢ 2cᵢ/(bᵢ − aᵢ)",
        });
        report.alpha_interval = Some([alpha_lo, alpha_hi]);
        let (alpha, radius) = attraction_radius(gains, lambda_max, alpha_lo, alpha_hi);
        report.domain = format!(
            "local: from rest with ‖q0 − q_d‖ < r = {radius:.6} rad (a sublevel set of W (29) inside ‖θ − θ₀‖ < π, α = {alpha:.6}), with exact gravity compensation"
        );
        match q_d {
            None => report.block(
                "arimoto.initial_state_unknown",
                format!("not certified: the PID theorem is local; give q_d (and q0, default 0) to have the start checked against the region ‖q0 − q_d‖ < {radius:.6} rad"),
            ),
            Some(q_d) => {
                let step = crate::gains::distance(q0, q_d);
                report.push_condition(Condition::greater(
                    "arimoto.initial_state_in_domain",
                    "Arimoto–Miyazaki, Ω₀ ⊂ Ω of (28): the start lies in a sublevel set of W (29) inside ‖θ − θ₀‖ < π",
                    "r = π·√(c(α)/λ_M{B}) > ‖q0 − q_d‖, c(α) = minᵢ(bᵢ − cᵢ/α) − α²λ_max{M}",
                    radius,
                    step,
                ));
            }
        }
    } else {
        report.notes.push(format!(
            "no α in (0, {alpha_hi:.6}] makes B > A + 2α⁻¹C: raise K_P or lower K_I on the joint with the smallest slack"
        ));
    }
    match disturbance {
        None => report.notes.push(
            "assumes exact gravity compensation, no friction and no payload error (Arimoto–Miyazaki (19)–(21) with g = 0)"
                .to_string(),
        ),
        Some(d) => {
            let interval = report.alpha_interval;
            disturbance::certify(&mut report, gains, d, lambda_max, interval, q_d, q0);
        }
    }
    report
}

/// [`pid_certificate`] on bounds proved over the box `region` ([`region`]'s claim,
/// conditions 1–3).
fn pid_certificate_on_region(
    bounds: &RobotBounds,
    k_m: f64,
    gains: &GravityCompensatedGains,
    start: &region::Start<'_>,
    region: &[[f64; 2]],
) -> StabilityReport {
    let lambda_max = bounds.mass_matrix_max_eigenvalue();
    let geometry = region::RegionGeometry::new(region, start.q_d);
    let f = region::fit(gains, lambda_max, k_m, &geometry, start);
    let w0 = f.start_level;
    let box_text = region
        .iter()
        .map(|[lo, hi]| format!("[{}, {}]", crate::format::num(*lo), crate::format::num(*hi)))
        .collect::<Vec<_>>()
        .join(" × ");
    let conditions = vec![
        eq32_c_condition(gains),
        Condition::greater(
            "arimoto.eq32_a_exceeds_r0",
            "Arimoto–Miyazaki, eq. (32): A > R₀, R₀ = λ_max{M}·I with λ_max{M} over the motion's box",
            "λ_m{A} > λ_max{M} over the box (A the loop's damping: K_D, + G through motors, + F_v with viscous friction)",
            min_entry(&gains.kd),
            lambda_max,
        ),
        Condition::greater(
            "arimoto.eq32_b_on_region",
            "Arimoto–Miyazaki, eq. (32): B > A + 2α⁻¹C at the region's α (laws::arimoto::region, condition 2)",
            "minᵢ(bᵢ − aᵢ − 2cᵢ/α) > 0",
            f.b_margin,
            0.0,
        ),
        Condition::greater(
            "arimoto.eq34_on_region",
            "Arimoto–Miyazaki, eq. (34), sufficient form on the sublevel set inside the motion's box (laws::arimoto::region, condition 2)",
            "λ_m{A} − α(λ_m{A} + 2λ_max{M} + E·k_m) > 0, E = √(2W(0)/minᵢ dᵢ(α)) the set's largest ‖q − q_d‖, bounds over the box",
            f.eq34_margin,
            0.0,
        ),
        Condition::greater(
            "arimoto.sublevel_set_in_region",
            "laws::arimoto::region, condition 3: from rest at q0 with a zero integral, the sublevel set W ≤ W(0) of (29) keeps every |θᵢ − q_d,i| ≤ ρᵢ = √(2W(0)/dᵢ(α)), inside the box the bounds are proved on",
            "minᵢ gᵢ/max(ρᵢ, |q0,i − q_d,i|) > 1, gᵢ the distance from q_d to the box's nearer face, dᵢ(α) = bᵢ − cᵢ/α − α²λ_max{M} (written 1e12 when the start is the target: W(0) = 0 and the set is the target itself)",
            // At q0 = q_d the fit is ∞ (every ρᵢ is 0), which a condition would read
            // as not finite, so not holding (review of issue #31, a nit of its
            // wiring review).
            f.fit.min(FIT_AT_TARGET),
            1.0,
        ),
    ];
    let mut conditions = conditions;
    if let Some(m) = &f.disturbance {
        conditions.push(Condition::greater(
            "arimoto.disturbance_damping",
            "Arimoto–Miyazaki (35) with the disturbance bound (21), on the motion's box (laws::arimoto::region, condition 4): the damping beats the velocity part of g",
            "½λ_m{A} > k_v = k₂λ_max{M}, λ_max{M} over the box (of M + D through DC motors; A the loop's damping: K_D, + G through motors, + F_v with viscous friction, which is in A, not in g)",
            0.5 * min_entry(&gains.kd),
            m.k_velocity,
        ));
        conditions.push(Condition::greater(
            "arimoto.disturbance_alpha",
            "Arimoto–Miyazaki (35)–(37), sufficient form, on the motion's box (laws::arimoto::region, condition 4): Ẇ < 0 on the sublevel set despite the disturbance g of (21)",
            "4(½λ_m{A} − k_v)(minᵢ(αaᵢ/2 + cᵢ) − αk₁) > (k₁ + αk_v)², at the region's α (with ½λ_m{A} > k_v)",
            m.definiteness_lhs,
            m.definiteness_rhs,
        ));
    }
    let mut report = StabilityReport::from_conditions(
        LawName::PidGravityCompensation,
        bounds.method(),
        PID_DOMAIN,
        conditions,
    );
    report.alpha_limits.push(AlphaLimit {
        kind: "lower",
        value: f.alpha_lo,
        source: "Arimoto–Miyazaki, eq. (32): α > maxᵢ 2cᵢ/(bᵢ − aᵢ)",
    });
    let beta = start.disturbance.map(|_| {
        let floor = disturbance::sublevel_floor(gains, lambda_max, f.alpha);
        if floor > 0.0 && w0 >= 0.0 {
            (2.0 * w0 / floor).sqrt()
        } else {
            f64::INFINITY
        }
    });
    if f.holds() {
        report.alpha_interval = Some([f.alpha, f.alpha]);
        let rho = f
            .rho
            .iter()
            .map(|r| crate::format::num(*r))
            .collect::<Vec<_>>()
            .join(", ");
        report.domain = match beta {
            None => format!(
                "local: from rest at q0 with a zero integral, the state stays in {{W ≤ W(0) = {}}} of (29) (α = {:.6}), whose configurations lie within |θᵢ − q_d,i| ≤ ρ = [{rho}] rad, inside the box B = {box_text} on which the bounds are proved; with exact gravity compensation",
                crate::format::num(w0),
                f.alpha,
            ),
            Some(beta) => format!(
                "local, under the disturbance: from rest at q0 with a zero integral (ξ(0) = C⁻¹d), the state stays in {{W ≤ {}}} of (29) (α = {:.6}; W(x(0)) at the worst payload), whose configurations lie within |θᵢ − q_d,i| ≤ ρ = [{rho}] rad, inside the box B = {box_text} on which the bounds are proved, with ‖p‖ < β₁ = {}; the arm converges to q_d and the integral to −C⁻¹d",
                crate::format::num(w0),
                f.alpha,
                crate::format::num(beta),
            ),
        };
    } else {
        if start.disturbance.is_some() {
            report.domain =
                "local: the motion's box (laws::arimoto::region), under the disturbance as stated"
                    .to_string();
        }
        report.notes.push(format!(
            "the region's conditions fail at the best α found ({:.6}): widen the motion's box by lowering K_I or raising K_D, or use bounds_options.domain \"full_turn\"",
            f.alpha
        ));
    }
    match start.disturbance {
        None => report.notes.push(
            "assumes exact gravity compensation, no friction and no payload error (Arimoto–Miyazaki (19)–(21) with g = 0); the bounds are over the motion's box only (bounds_options.domain \"motion\", given or the default for this law from a given q0; laws::arimoto::region)"
                .to_string(),
        ),
        Some(d) => {
            report.notes.push(
                "assumes the disturbance as stated (Arimoto–Miyazaki (18)–(21) with the constants below; laws::arimoto::region, \"Under a disturbance\"); the bounds are over the motion's box only (bounds_options.domain \"motion\", given or the default for this law from a given q0), and over the payload range"
                    .to_string(),
            );
            if let Some(m) = &f.disturbance {
                report.notes.push(format!(
                    "the disturbance on the box (k₁ = {} N m/rad in all, k_v = k₂λ_max{{M}} = {} N m s/rad; friction is damping here) needs λ_m{{A}} > 2k_v = {} (have {}), and 4PS(α) > Q(α)² at the region's α: a larger A, or a larger C with B large enough for a small α, helps",
                    crate::format::num(d.k1),
                    crate::format::num(m.k_velocity),
                    crate::format::num(2.0 * m.k_velocity),
                    crate::format::num(min_entry(&gains.kd)),
                ));
            }
            for part in &d.parts {
                report.notes.push(format!("disturbance: {part}"));
            }
            if d.user_constants {
                report.notes.push(format!(
                    "the given k₁, k₂ must bound g for θ in the box B and ‖p‖ ≤ {}: the certificate takes them as stated",
                    beta.map_or_else(|| "∞".to_string(), crate::format::num)
                ));
            }
        }
    }
    report
}

/// Blocks the certificate when the robot's payload range is wider than a point: the
/// controller compensates the gravity of its nominal payload, so at the other
/// payloads the compensation is not exact, and both theorems assume it is (PD then
/// settles with an offset; the PID's robustness argument (36)–(37) needs constants
/// that bounds alone do not give).
pub fn block_inexact_compensation(report: &mut StabilityReport, payload_range: Option<[f64; 2]>) {
    if let Some([lo, hi]) = payload_range
        && hi > lo
    {
        report.block(
            "arimoto.payload_range_inexact_compensation",
            format!(
                "not certified: the gravity compensation uses the nominal payload, so for payloads in [{lo}, {hi}] kg other than it the compensation is not exact, which Arimoto–Miyazaki's theorems assume (PD leaves a steady offset; give a single payload, or use saturated_pid)"
            ),
        );
    }
}

/// PD under a disturbance (Sec. 2): with no integral action, a bias or an error of
/// the gravity model moves the equilibrium away from θ₀ (B q̃ = −d at rest, an
/// offset), and a general g of (21) is not dissipative, so only friction keeps the
/// certificate: viscous and (smoothed) Coulomb friction oppose q̇, and the energy
/// W (11) then has Ẇ = −θ̇ᵀAθ̇ − θ̇ᵀF(θ̇) ≤ 0, the same LaSalle argument.
pub fn block_pd_disturbance(report: &mut StabilityReport, d: &disturbance::Disturbance) {
    let biased = d.biases.iter().any(|b| b.iter().any(|v| *v != 0.0));
    if biased || d.k1 > 0.0 || d.user_constants {
        report.block(
            "arimoto.pd_disturbance",
            "not certified: PD has no integral action, so a bias or a gravity error leaves a steady offset (B q̃ = −d) and the target is not its equilibrium; use pid_gravity_compensation (friction alone keeps the PD certificate)",
        );
    } else {
        report.notes.push(
            "friction only opposes q̇: the PD energy W (11) still has Ẇ ≤ −θ̇ᵀAθ̇, so the certificate stands".into(),
        );
    }
}

/// c(α) = minᵢ(bᵢ − cᵢ/α) − α²λ_max (module docs).
fn sublevel_curvature(gains: &GravityCompensatedGains, lambda_max: f64, alpha: f64) -> f64 {
    gains
        .kp
        .iter()
        .zip(&gains.ki)
        .map(|(b, c)| b - c / alpha)
        .fold(f64::INFINITY, f64::min)
        - alpha * alpha * lambda_max
}

/// The α in [lo, hi] that maximises c(α) (concave: golden section), and the radius
/// r = π·√(c(α)/λ_M{B}) of the certified starts from rest (module docs).
fn attraction_radius(
    gains: &GravityCompensatedGains,
    lambda_max: f64,
    lo: f64,
    hi: f64,
) -> (f64, f64) {
    let c = |a: f64| sublevel_curvature(gains, lambda_max, a);
    let ratio = 0.5 * (5f64.sqrt() - 1.0);
    let (mut a, mut b) = (lo, hi);
    for _ in 0..100 {
        let x1 = b - ratio * (b - a);
        let x2 = a + ratio * (b - a);
        if c(x1) < c(x2) {
            a = x1;
        } else {
            b = x2;
        }
    }
    let alpha = [lo, hi, 0.5 * (a + b)]
        .into_iter()
        .fold(
            (lo, c(lo)),
            |best, x| if c(x) > best.1 { (x, c(x)) } else { best },
        )
        .0;
    let b_max = gains.kp.iter().copied().fold(0.0, f64::max);
    let radius = DOMAIN_RADIUS * (c(alpha).max(0.0) / b_max).sqrt();
    (alpha, if radius.is_finite() { radius } else { 0.0 })
}

/// PD with gravity compensation (Sec. 1): asymptotically stable for any A > 0, B > 0.
pub fn pd_certificate(bounds: &RobotBounds, gains: &GravityCompensatedGains) -> StabilityReport {
    let conditions = vec![
        Condition::greater(
            "arimoto.pd_a_positive",
            "Arimoto–Miyazaki, Sec. 1, eq. (15): A > 0",
            "λ_m{A} = λ_m{K_D} > 0",
            min_entry(&gains.kd),
            0.0,
        ),
        Condition::greater(
            "arimoto.pd_b_positive",
            "Arimoto–Miyazaki, Sec. 1, eq. (16): B > 0",
            "λ_m{B} = λ_m{K_P} > 0",
            min_entry(&gains.kp),
            0.0,
        ),
    ];
    let mut report = StabilityReport::from_conditions(
        LawName::PdGravityCompensation,
        bounds.method(),
        PD_DOMAIN,
        conditions,
    );
    report.notes.push(
        "assumes exact gravity compensation; any gravity or payload error leaves a steady-state offset that only the PID law removes"
            .to_string(),
    );
    report
}
