//! # The motion's region (issue #28): the PID's bounds proved on a box, not a full turn
//!
//! Setting: the PID with exact gravity compensation (DC motors, viscous friction and
//! a disturbance or payload range below; Coulomb friction is not covered), from rest
//! at q0 with a zero integral, target q_d; the
//! notation of the parent module (A = K_D, B = K_P, C = K_I diagonal, e = θ − θ₀ with
//! θ₀ = q_d, R(θ) = M(θ), W of (29)).
//!
//! **Claim.** Let 𝔅 = Πᵢ[lᵢ, uᵢ] ∋ q_d be a box (all joints revolute), and λ̄, k̄_m
//! sound bounds of λ_max{M} and maxₓ‖Σᵢxᵢ∂M/∂θᵢ‖₂/‖x‖ over θ ∈ 𝔅. Let
//! gᵢ = min(q_d,i − lᵢ, uᵢ − q_d,i) > 0 (from q_d to 𝔅's nearer face on joint i). If
//!
//! 1. C > 0 and λ_m{A} > λ̄ ((32), `arimoto.eq32_*`; the proof below does not use
//!    A > R₀, which in the paper serves the positive definiteness of (29), here
//!    given by dᵢ > 0 of 3.: it is kept as the paper states (32), a stricter
//!    certificate, found so by a cold review that could not falsify the rest),
//! 2. an α with bᵢ − aᵢ − 2cᵢ/α > 0 for every i ((32), `arimoto.eq32_b_on_region`) and
//!    λ_m{A} − α(λ_m{A} + 2λ̄ + E·k̄_m) > 0 ((34) on ‖e‖ ≤ E, `arimoto.eq34_on_region`),
//!    where E = √(2W₀/minᵢ dᵢ(α)),
//! 3. dᵢ(α) = bᵢ − cᵢ/α − α²λ̄ > 0 and 2W₀ < dᵢ(α)·gᵢ² for every i, where
//!    W₀ = ½Σⱼbⱼe₀ⱼ², e₀ = q0 − q_d (`arimoto.sublevel_set_in_region`),
//!
//! then from x(0) = (p, e, ξ) = (0, e₀, 0) the configuration stays in the interior of
//! 𝔅 for all t ≥ 0, within |θᵢ − q_d,i| ≤ ρᵢ = √(2W₀/dᵢ(α)), and the state converges
//! to the target.
//!
//! **Proof.** The inequalities of 2. and 3. are strict and continuous in W₀, so they
//! also hold with W₀ replaced by some W₁ > W₀ (E₁ > E the corresponding bound).
//! (a) For θ ∈ 𝔅, minimising W over ξ and p as in the parent module,
//! W ≥ ½eᵀ(B − α⁻¹C − α²R(θ))e ≥ ½Σᵢdᵢeᵢ² (B − α⁻¹C is diagonal and R ⪯ λ̄I), so
//! W ≤ w gives eᵢ² ≤ 2w/dᵢ and ‖e‖² ≤ 2w/minᵢdᵢ.
//! (b) Let S₁ = {x : θ ∈ 𝔅, W(x) < W₁}. On S₁, R(θ) ⪯ λ̄I and, by (a), ‖e‖ < E₁, so
//! the term of (34) has ‖(α/2)Σᵢeᵢ∂R/∂θᵢ‖ ≤ (α/2)k̄_m‖e‖ < (α/2)k̄_m·E₁: the parent
//! module's derivation of the sufficient form of (34), with π (the radius of the
//! paper's Ω, used there only to bound this term) replaced by E₁, gives (34) on S₁,
//! and with (32) Ẇ ≤ 0 on S₁ (Arimoto–Miyazaki (30)–(34)).
//! (c) W(x(0)) = ½e₀ᵀBe₀ = W₀ < W₁, and Σⱼdⱼe₀ⱼ² ≤ Σⱼbⱼe₀ⱼ² = 2W₀ (dⱼ < bⱼ), so
//! |e₀ᵢ| ≤ ρᵢ < gᵢ: x(0) ∈ S₁, with q0 inside 𝔅.
//! (d) Suppose the state leaves S₁, first at t*. On [0, t*) it is in S₁, so W ≤ W₀
//! there by (b) and, by continuity, W(t*) ≤ W₀ < W₁ with θ(t*) ∈ 𝔅 (closed); by (a)
//! |eᵢ(t*)| ≤ ρᵢ < gᵢ, so θ(t*) is inside 𝔅. Then x(t*) is in S₁ and, S₁ being open
//! relative to 𝔅 × R²ⁿ with θ(t*) interior, so is the trajectory for a while after
//! t*: t* is no exit time, a contradiction. So the state stays in
//! S = {x : θ ∈ 𝔅, W(x) ≤ W₀} ⊂ S₁ for all t ≥ 0, with |θᵢ − q_d,i| ≤ ρᵢ; S is
//! compact (W ≥ ½xᵀP̄x there with λ̄ for R, P̄ ≻ 0 as in the parent module) and
//! positively invariant, and LaSalle's principle on it, with the paper's own
//! argument (it uses (32)–(34) on the set and nothing else), gives convergence to the
//! target.
//!
//! Nothing needs 𝔅 inside the paper's Ω = {‖e‖ < π}. The bounds are sound on 𝔅
//! because they come from the sound search over 𝔅 itself (`ModelRobot::on_region`:
//! the search runs on the model with 𝔅 as its joint limits; the dynamics do not
//! depend on limits). Each half-width is at most π (a wider box gains nothing the
//! full-turn domain does not give).
//!
//! **Choosing 𝔅.** ρ depends on the bounds over 𝔅 (through λ̄ and α), and 𝔅 on ρ, so
//! [`choose`] iterates: 𝔅⁽⁰⁾ = q_d ± 1.25·√(4W₀/bᵢ) (a guess from the gains alone, as
//! if dᵢ were bᵢ/2), prove the bounds on 𝔅⁽ᵏ⁾, take, of the α of a geometric grid
//! on (α_lo, 1) that meet 2., the one with the largest fit, and stop when 3. holds;
//! otherwise 𝔅⁽ᵏ⁺¹⁾ = q_d ± 1.25ρ (with this round's λ̄), at most [`ROUNDS`] rounds. The iteration is a search, not part of the proof: the
//! certificate is the check of 1.–3. on the final box with the bounds proved on that
//! very box, which is sound whatever sequence of boxes led to it.
//!
//! **Through DC motors** (`motors`, Arimoto–Miyazaki Sec. 3, without inductance):
//! the loop is (45), (M(θ) + D)θ̈ + C(θ, θ̇)θ̇ = −(A + G)θ̇ − Be − Cξ with exact
//! compensation, D = diag(N²J_m) and G = diag(ζ) constant (the `motors` module). It
//! is (27) with R = M + D and A + G for A: D constant leaves Ṙ = Ṁ, the Christoffel
//! terms and their skew-symmetry, and ∂R/∂θᵢ = ∂M/∂θᵢ. So the claim and its proof
//! hold word for word with λ̄ a bound of λ_max{M + D} over 𝔅 (λ_max{M} + maxₖDₖₖ by
//! Weyl, or proved on the model that carries D), k̄_m that of M, and λ_m{A + G} for
//! λ_m{A} in 1. and 2.; W (29) has no A in it, so W₀, dᵢ(α), ρ and 3. do not change.
//! `contract::prove_on_motion_box` judges each round's fit on these (the loop's
//! gains, the bounds of M + D). The command τ_c = ĝ − Aθ̇ − Be − Cξ keeps the law's
//! own A (it is τ_c that u_max clamps, as a voltage limit), so the torque bound
//! below takes aᵢ of A in ℓᵢ and everything else (H, α, the set) from the loop; the
//! joint then receives τ_c − Gθ̇. With inductance the loop is not (45) and the
//! certificate is withheld (`arimoto.motor_inductance`), on a box as on a full turn.
//!
//! **Viscous friction** (the request's `friction.viscous` or a URDF's `<dynamics
//! damping>`, F_v diagonal ≥ 0): the plant is R θ̈ + C θ̇ + F_v θ̇ + g = τ, so with
//! τ = ĝ − Aθ̇ − Be − Cξ the loop is (27) with A + F_v for A, exactly as the
//! back-EMF's G above: the claim and its proof hold word for word with λ_m{A + F_v}
//! (A + G + F_v through motors), and W, ρ and 3. do not change. This is instead of
//! the disturbance analysis's cross term (`disturbance`, which the full turn uses
//! for friction): there friction costs no damping, here it is damping, which helps
//! (34) and tightens (32)'s B > A + 2α⁻¹C. The command keeps the law's A (friction
//! is the plant's), so the torque bound below takes aᵢ of A in ℓᵢ. Coulomb friction
//! has no such form and stays refused on the box.
//!
//! **Under a disturbance** (a bias b, the user's k₁, k₂ of (21), a payload other
//! than the nominal one or a payload range: `disturbance`, whose notation this
//! follows). The plant is (27) with f of (18) on its right, f = d + g with the bias
//! d = f(0, θ₀) (b plus (m − m̂)γ(θ₀) for a payload m) and ‖g_r(p, e)‖ ≤ k₁‖e‖ +
//! k₂‖p‖; the plant's viscous friction is in A as above, so g has no friction part
//! here (k_f = 0, [`Disturbance::on_box`]). With ξ = η + C⁻¹d the loop is (27) + g
//! in (p, e, ξ), and W (29) is the same function of them. Let
//! W_s(α) = maxₘ ½(e₀ᵀBe₀ + 2e₀ᵀdₘ + α·dₘᵀC⁻¹dₘ) over the biases dₘ at the payload
//! range's two ends (one bias without a range), k_v = k₂λ̄, and, from `disturbance`,
//! P = ½λ_m{A} − k_v, S(α) = minᵢ(αaᵢ/2 + cᵢ) − αk₁, Q(α) = k₁ + αk_v, with k₁ the
//! user's plus |m − m̂|_max·L_γ. **Claim:** if 1.–3. hold with W_s(α) for W₀ (in E,
//! ρ and 3.), and
//!
//! 4. P > 0 and 4P·S(α) > Q(α)² at the same α (`arimoto.disturbance_damping`,
//!    `arimoto.disturbance_alpha`), and
//! 5. |e₀ᵢ| < gᵢ for every i (q0 inside 𝔅; folded into 3.'s fit as
//!    minᵢ gᵢ/max(ρᵢ, |e₀ᵢ|) > 1),
//!
//! and the bounds λ̄, k̄_m hold over 𝔅 for every payload of the range, and the
//! user's k₁, k₂ bound g for θ ∈ 𝔅 and ‖p‖ ≤ β₁ = √(2W_s/λ_min(P̄)) (P̄ of
//! `disturbance` with λ̄), then from x(0) = (0, e₀, C⁻¹d) the configuration stays in
//! 𝔅 within |θᵢ − q_d,i| ≤ ρᵢ = √(2W_s/dᵢ(α)), and θ → q_d, θ̇ → 0, η → −C⁻¹d.
//!
//! **Proof.** As above, with W_s for W₀ and W₁ > W_s keeping 2.–4. strict.
//! (a) is about W alone and holds unchanged. (b) On S₁ = {θ ∈ 𝔅, W < W₁}, (32)–(34)
//! hold as in (b) above; the derivation of (35) in `disturbance` uses them on the
//! set and nothing else, then the bounds of g: gaintune's own terms hold for every θ
//! (L_γ ≥ sup over all θ of ‖∂γ/∂θ‖, the mean value theorem on the segment from θ₀;
//! the bias terms are exact), ‖p‖ = ‖Rθ̇‖ ≤ λ̄‖θ̇‖ for θ ∈ 𝔅, and the user's
//! constants hold on S₁ by assumption (there W ≥ ½x̄ᵀP̄x̄, P̄ with λ̄ valid for θ ∈ 𝔅,
//! so ‖p‖ < β₁ once W₁ is close enough to W_s). So
//! Ẇ ≤ −S‖e‖² − P‖θ̇‖² + Q‖e‖‖θ̇‖ on S₁, negative definite in (‖θ̇‖, ‖e‖) by 4.
//! (c) The plant's actual payload m gives W(x(0)) = ½(e₀ᵀBe₀ + 2e₀ᵀd + α·dᵀC⁻¹d) ≤
//! W_s(α): convex in d, and d affine in m, so its largest value over the range is at
//! an end. By 5. θ(0) = q0 ∈ 𝔅 and then (a) gives |e₀ᵢ| ≤ ρᵢ < gᵢ: x(0) ∈ S₁.
//! (d) is unchanged with W_s. Convergence: on the compact, positively invariant S,
//! Ẇ ≤ −λ(‖θ̇‖² + ‖e‖²), λ > 0, and LaSalle with `disturbance`'s argument (Ẇ = 0
//! forces θ̇ = 0, e = 0, then ṗ = −Cξ = 0 only at ξ = 0) gives the limit. ∎
//!
//! The torque on the set (below) then adds |dᵢ|: the command is
//! ĝ − Aθ̇ − Be − Cη = ĝ − Aθ̇ − Be − Cξ + d, and |dᵢ| is largest at an end of the
//! range. The bounds on 𝔅 cover the payload range: `ModelRobot::on_region` keeps
//! the range, the search runs at its two ends, and M is affine in a point payload's
//! mass, so λ_max{M} and k_m (a norm of ∂M/∂θ, affine too) are convex in it and
//! λ_min{M} concave: their extremes over the range are at its ends.
//!
//! **Tuning on the motion's box** (`tune` with `"motion"`): the tuner shapes and
//! simulates its candidates with the bounds of a first box q_d ± min(π, max(0.5,
//! 2‖q0 − q_d‖)) (`contract::validation`), each candidate certified on that box;
//! the best candidates (by index) whose only failing condition is the fit get a box
//! of their own by [`choose`] (`commands::tune_gravity_within`). Whatever box the
//! answer ends on, its certificate is the check of 1.–3. with the bounds proved on
//! that very box, as for `check`: the tuner's path to it is a search, not a proof.
//!
//! # The torque on the set (issue #28, item 2)
//!
//! **Claim.** Under 1.–3., with λ_min > 0 a sound lower bound of λ_min{M} over 𝔅, every
//! state of S = {x : θ ∈ 𝔅, W(x) ≤ W₀} (which contains the whole motion, by the
//! proof above) commands the PID part vᵢ = −aᵢθ̇ᵢ − bᵢeᵢ − cᵢξᵢ of (24) (ξ = η with
//! exact compensation) with
//!
//! ```text
//! |vᵢ| ≤ Vᵢ = √(2W₀·(aᵢ²/λ_min + (αuᵢ² + 2cᵢuᵢ + βᵢcᵢ)/(α·dᵢ))),
//!        uᵢ = αaᵢ − bᵢ,  βᵢ = bᵢ − α²λ̄,  dᵢ = βᵢ − cᵢ/α,
//! ```
//!
//! and the law's torque ĝ(θ) + v with |ĝᵢ(θ)| ≤ sup of |ĝᵢ| over Πⱼ[q_d,j ± ρⱼ] (interval
//! arithmetic, outward rounded), a box that holds S's configurations by (a).
//!
//! **Proof.** With p = R(θ)θ̇ and z = θ̇ + αe, (29) reads
//! W = ½θ̇ᵀRθ̇ + αθ̇ᵀRe + ½eᵀBe + eᵀCξ + ½αξᵀCξ
//!   = ½zᵀRz − ½α²eᵀRe + ½eᵀBe + eᵀCξ + ½αξᵀCξ.
//! For θ ∈ 𝔅, λ_min·I ⪯ R(θ) ⪯ λ̄·I, so W ≥ Σᵢ Qᵢ with
//! Qᵢ = ½λ_min zᵢ² + ½βᵢeᵢ² + cᵢeᵢξᵢ + ½αcᵢξᵢ² = ½yᵢᵀHᵢyᵢ, yᵢ = (zᵢ, eᵢ, ξᵢ),
//! Hᵢ = diag(λ_min, [[βᵢ, cᵢ], [cᵢ, αcᵢ]]). Hᵢ ≻ 0: λ_min > 0, and the 2×2 block has
//! αcᵢ > 0 and determinant cᵢ(αβᵢ − cᵢ) = αcᵢdᵢ > 0 (dᵢ > 0 by 3.). Each Qᵢ ≥ 0, so on S
//! every Qᵢ ≤ W₀. With θ̇ᵢ = zᵢ − αeᵢ, vᵢ = ℓᵢᵀyᵢ, ℓᵢ = (−aᵢ, αaᵢ − bᵢ, −cᵢ), and by
//! Cauchy–Schwarz in the Hᵢ inner product, |ℓᵀy| ≤ √(ℓᵀH⁻¹ℓ)·√(yᵀHy) ≤
//! √(ℓᵀH⁻¹ℓ·2W₀). The 2×2 block's inverse is [[αcᵢ, −cᵢ], [−cᵢ, βᵢ]]/(αcᵢdᵢ), which
//! gives ℓᵢᵀHᵢ⁻¹ℓᵢ = aᵢ²/λ_min + (αcᵢuᵢ² + 2cᵢ²uᵢ + βᵢcᵢ²)/(αcᵢdᵢ), the expression
//! above. So when maxᵢ (sup|ĝᵢ| + Vᵢ)/u_max,i < 1, the theorem's loop never asks
//! for more than u_max while in S, and it never leaves S: it is the saturated
//! plant's loop too. ∎
//!
//! **The integral on the set** (issue #31, part 4). The same Cauchy–Schwarz with
//! ℓᵢ = (0, 0, cᵢ), (Hᵢ⁻¹)₃₃ = βᵢ/(αcᵢdᵢ), bounds the integral term on S:
//! |cᵢξᵢ| ≤ Iᵢ = √(2W₀·cᵢβᵢ/(α·dᵢ)) ([`pid_integral_bound`]); under a disturbance the
//! controller's integral is η = ξ − C⁻¹d, so |cᵢηᵢ| ≤ Iᵢ + |dᵢ| (W_s for W₀). An
//! integral clamp at Iᵢ (+ |dᵢ|) or above therefore never acts on any motion the
//! certificate covers: the clamped loop is the certified loop (reported as
//! `torque_on_set.integral`; the ros2_control `i_clamp` and MuJoCo's `imax` of a
//! certified export).
//!
//! The bound is honest and loose: it lets all of W₀ go into one joint's velocity, so
//! even a single joint gets Vᵢ ≈ (1 + 2ζ)·bᵢ|e₀ᵢ| (ζ its damping ratio), and on a real
//! arm aᵢ²/λ_min dominates (the UR5's tuned gains: 58 × u_max). It is reported as
//! `stability.torque_on_set` (informational): the certificate's domain is the one
//! start, whose run `check` and `tune` simulate against u_max; when `proved`, that
//! simulation only confirms it.

use crate::bounds::RobotBounds;
use crate::gains::min_entry;

use super::GravityCompensatedGains;
use super::disturbance::{self, Disturbance};

/// The loop's damping with the plant's viscous friction: A + F_v (module doc,
/// "Viscous friction"); `viscous` per joint, missing entries 0.
pub fn with_viscous_damping(
    gains: &GravityCompensatedGains,
    viscous: &[f64],
) -> GravityCompensatedGains {
    GravityCompensatedGains {
        kp: gains.kp.clone(),
        kd: gains
            .kd
            .iter()
            .enumerate()
            .map(|(i, a)| a + viscous.get(i).copied().unwrap_or(0.0).max(0.0))
            .collect(),
        ki: gains.ki.clone(),
    }
}

/// Most boxes [`choose`] proves bounds on before it gives up.
pub const ROUNDS: usize = 4;

/// How much wider than the sublevel set the next box is.
const WIDEN: f64 = 1.25;

/// The geometry of the box 𝔅 around q_d (module doc): per joint the nearer face's
/// distance gᵢ.
#[derive(Debug, Clone, PartialEq)]
pub struct RegionGeometry {
    pub near: Vec<f64>,
}

impl RegionGeometry {
    pub fn new(region: &[[f64; 2]], q_d: &[f64]) -> Self {
        let near = region
            .iter()
            .zip(q_d)
            .map(|([lo, hi], q)| (q - lo).min(hi - q))
            .collect();
        Self { near }
    }
}

/// W₀ = ½Σbⱼe₀ⱼ², the value of W (29) at rest at q0 with a zero integral.
pub fn start_level(gains: &GravityCompensatedGains, q0: &[f64], q_d: &[f64]) -> f64 {
    0.5 * gains
        .kp
        .iter()
        .zip(q0.iter().zip(q_d))
        .map(|(b, (a, d))| b * (a - d) * (a - d))
        .sum::<f64>()
}

/// The start as the region's proof sees it: from rest at q0 with a zero integral,
/// e₀ = q0 − q_d, and the disturbance the certificate is under, if any (module doc,
/// "Under a disturbance"; its viscous friction already in A, [`Disturbance::on_box`]).
#[derive(Debug, Clone, Copy)]
pub struct Start<'a> {
    pub q0: &'a [f64],
    pub q_d: &'a [f64],
    pub disturbance: Option<&'a Disturbance>,
}

impl Start<'_> {
    /// W(x(0)) at α: W₀ = ½e₀ᵀBe₀ under exact compensation; under a disturbance,
    /// x(0) = (0, e₀, C⁻¹d) and W_s(α) = maxₘ ½(e₀ᵀBe₀ + 2e₀ᵀdₘ + α·dₘᵀC⁻¹dₘ) over its
    /// biases dₘ (the payload range's ends).
    pub fn level(&self, gains: &GravityCompensatedGains, alpha: f64) -> f64 {
        let exact = start_level(gains, self.q0, self.q_d);
        let Some(d) = self.disturbance else {
            return exact;
        };
        let e0: Vec<f64> = self.q0.iter().zip(self.q_d).map(|(a, b)| a - b).collect();
        // A NaN level (0/0 at a zero cᵢ with a zero bias) reads as +∞, never as a
        // level that `max` would drop (review of issue #28, F4).
        let w = d
            .biases
            .iter()
            .map(|bias| disturbance::start_value(gains, &e0, bias, alpha))
            .map(|w| if w.is_nan() { f64::INFINITY } else { w })
            .fold(f64::NEG_INFINITY, f64::max);
        if w.is_finite() {
            w.max(0.0)
        } else if w == f64::NEG_INFINITY {
            exact
        } else {
            f64::INFINITY
        }
    }

    /// |e₀ᵢ| = |q0,ᵢ − q_d,ᵢ|.
    fn offsets(&self) -> Vec<f64> {
        self.q0
            .iter()
            .zip(self.q_d)
            .map(|(a, b)| (a - b).abs())
            .collect()
    }
}

/// The disturbance's conditions at the region's α (module doc, condition 4): P, and
/// 4P·S(α) against Q(α)², with k_v = k₂λ̄.
#[derive(Debug, Clone, PartialEq)]
pub struct DisturbanceMargins {
    /// k_v = k₂λ̄, N m s/rad.
    pub k_velocity: f64,
    /// P = ½λ_m{A} − k_v, > 0 required.
    pub damping: f64,
    /// 4P·S(α) (≤ 0 when P ≤ 0).
    pub definiteness_lhs: f64,
    /// Q(α)².
    pub definiteness_rhs: f64,
}

impl DisturbanceMargins {
    pub fn holds(&self) -> bool {
        self.damping > 0.0 && self.definiteness_lhs > self.definiteness_rhs
    }
}

/// dᵢ(α) = bᵢ − cᵢ/α − α²λ̄.
pub(super) fn curvatures(gains: &GravityCompensatedGains, lambda_max: f64, alpha: f64) -> Vec<f64> {
    gains
        .kp
        .iter()
        .zip(&gains.ki)
        .map(|(b, c)| b - c / alpha - alpha * alpha * lambda_max)
        .collect()
}

/// The region's α and what it gives (module doc, conditions 2–3): the α chosen, the
/// margins of (32) and (34) there, the sublevel set's half-widths ρ and its bound E
/// on ‖e‖, and the fit minᵢ gᵢ/ρᵢ (> 1: the set lies inside the box).
#[derive(Debug, Clone, PartialEq)]
pub struct RegionFit {
    /// α_lo = maxᵢ 2cᵢ/(bᵢ − aᵢ) (∞ when some bᵢ ≤ aᵢ).
    pub alpha_lo: f64,
    pub alpha: f64,
    /// (32) at α: minᵢ(bᵢ − aᵢ − 2cᵢ/α), > 0 required.
    pub b_margin: f64,
    /// (34) at α on ‖e‖ ≤ E: λ_m{A} − α(λ_m{A} + 2λ̄ + E·k̄_m), > 0 required.
    pub eq34_margin: f64,
    /// E = √(2W₀/minᵢ dᵢ(α)), the sublevel set's largest ‖e‖.
    pub error_bound: f64,
    pub rho: Vec<f64>,
    /// minᵢ gᵢ/max(ρᵢ, |e₀ᵢ|) (> 1: the set and the start lie inside the box; under
    /// exact compensation ρᵢ ≥ |e₀ᵢ| always, so this is minᵢ gᵢ/ρᵢ).
    pub fit: f64,
    /// W(x(0)) at α ([`Start::level`]), J.
    pub start_level: f64,
    /// Under a disturbance, condition 4 at α.
    pub disturbance: Option<DisturbanceMargins>,
}

impl RegionFit {
    /// Conditions 2–4 hold.
    pub fn holds(&self) -> bool {
        self.b_margin > 0.0
            && self.eq34_margin > 0.0
            && self.fit > 1.0
            && self
                .disturbance
                .as_ref()
                .is_none_or(DisturbanceMargins::holds)
    }

    /// Conditions 2 and 4 (what the α must meet before its fit counts).
    fn admissible(&self) -> bool {
        self.b_margin > 0.0
            && self.eq34_margin > 0.0
            && self
                .disturbance
                .as_ref()
                .is_none_or(DisturbanceMargins::holds)
    }
}

/// The figures of [`RegionFit`] at one α.
fn at_alpha(
    gains: &GravityCompensatedGains,
    bounds: (f64, f64),
    geometry: &RegionGeometry,
    start: &Start<'_>,
    alpha_lo: f64,
    alpha: f64,
) -> RegionFit {
    let (lambda_max, k_m) = bounds;
    let w0 = start.level(gains, alpha);
    let d = curvatures(gains, lambda_max, alpha);
    let d_min = d.iter().copied().fold(f64::INFINITY, f64::min);
    let error_bound = if d_min > 0.0 {
        (2.0 * w0 / d_min).sqrt()
    } else {
        f64::INFINITY
    };
    let a_min = min_entry(&gains.kd);
    let b_margin = gains
        .kp
        .iter()
        .zip(&gains.kd)
        .zip(&gains.ki)
        .map(|((b, a), c)| b - a - 2.0 * c / alpha)
        .fold(f64::INFINITY, f64::min);
    let eq34_margin = a_min - alpha * (a_min + 2.0 * lambda_max + error_bound * k_m);
    let rho: Vec<f64> = d
        .iter()
        .map(|d| {
            if *d > 0.0 {
                (2.0 * w0 / d).sqrt()
            } else {
                f64::INFINITY
            }
        })
        .collect();
    let offsets = start.offsets();
    let fit = rho
        .iter()
        .zip(&offsets)
        .zip(&geometry.near)
        .map(|((r, e), g)| {
            let reach = r.max(*e);
            if reach > 0.0 {
                g / reach
            } else {
                f64::INFINITY
            }
        })
        .fold(f64::INFINITY, f64::min);
    let finite_or = |v: f64, low: f64| if v.is_nan() { low } else { v };
    let disturbance = start.disturbance.map(|dist| {
        let k_velocity = dist.k2 * lambda_max;
        let (p, s, q) = disturbance::pieces_with(gains, dist, k_velocity, alpha);
        // With P ≤ 0 the product of two negatives must not read as a margin.
        let lhs = if p > 0.0 {
            4.0 * p * s
        } else {
            (4.0 * p * s).min(0.0)
        };
        DisturbanceMargins {
            k_velocity,
            damping: finite_or(p, f64::NEG_INFINITY),
            definiteness_lhs: finite_or(lhs, f64::NEG_INFINITY),
            definiteness_rhs: finite_or(q * q, f64::INFINITY),
        }
    });
    RegionFit {
        alpha_lo,
        alpha,
        b_margin: finite_or(b_margin, f64::NEG_INFINITY),
        eq34_margin: finite_or(eq34_margin, f64::NEG_INFINITY),
        error_bound,
        rho,
        fit: finite_or(fit, 0.0),
        start_level: w0,
        disturbance,
    }
}

/// Points of the α search: geometric over (α_lo, 1) (over (1e-9, 1) when α_lo is 0
/// or not finite).
const ALPHA_GRID: usize = 2000;

/// [`RegionFit`] for `gains` on a box of `geometry` with bounds λ̄ = `lambda_max`,
/// k̄_m = `k_m` over it (module doc, conditions 2–3): of the α of a geometric grid on
/// (α_lo, 1) that meet (32) and (34), the one with the largest fit; when none does,
/// the one with the largest worst margin (to report what fails).
pub fn fit(
    gains: &GravityCompensatedGains,
    lambda_max: f64,
    k_m: f64,
    geometry: &RegionGeometry,
    start: &Start<'_>,
) -> RegionFit {
    let alpha_lo = super::alpha_lower(gains);
    let first = if alpha_lo.is_finite() && alpha_lo > 0.0 {
        alpha_lo.min(1.0)
    } else {
        1e-9
    };
    let a_min = min_entry(&gains.kd).max(1e-300);
    let mut best: Option<(f64, RegionFit)> = None;
    for k in 1..ALPHA_GRID {
        let alpha = first * (1.0 / first).powf(k as f64 / ALPHA_GRID as f64);
        let f = at_alpha(gains, (lambda_max, k_m), geometry, start, alpha_lo, alpha);
        // Feasible points rank by fit, above every infeasible one (which rank by
        // their worst relative margin).
        let key = if f.admissible() {
            1.0 + f.fit.min(1e12)
        } else {
            let disturbed = f.disturbance.as_ref().map_or(0.0, |m| {
                let rel = (m.definiteness_lhs - m.definiteness_rhs)
                    / m.definiteness_lhs
                        .abs()
                        .max(m.definiteness_rhs.abs())
                        .max(f64::MIN_POSITIVE);
                (m.damping / a_min).min(rel)
            });
            (f.b_margin / a_min)
                .min(f.eq34_margin / a_min)
                .min(disturbed)
                .min(0.0)
                - 1.0
        };
        if best.as_ref().is_none_or(|(b, _)| key > *b) {
            best = Some((key, f));
        }
    }
    best.map_or_else(
        || at_alpha(gains, (lambda_max, k_m), geometry, start, alpha_lo, 0.5),
        |(_, f)| f,
    )
}

/// The PID part of the commanded torque, bounded on the sublevel set (issue #28,
/// item 2; module doc "The torque on the set"): per joint
/// Vᵢ = √(2W₀·(aᵢ²/λ_min + (αuᵢ² + 2cᵢuᵢ + βᵢcᵢ)/(α·dᵢ))), uᵢ = αaᵢ − bᵢ,
/// βᵢ = bᵢ − α²λ̄, dᵢ = βᵢ − cᵢ/α, for `fit`'s α, with λ_min ≤ λ_min{M} and
/// λ̄ ≥ λ_max{M} over the box. ∞ where some dᵢ ≤ 0, α ≤ 0 or λ_min ≤ 0.
pub fn pid_torque_bound(
    gains: &GravityCompensatedGains,
    lambda_max: f64,
    lambda_min: f64,
    alpha: f64,
    w0: f64,
) -> Vec<f64> {
    let d = curvatures(gains, lambda_max, alpha);
    (0..gains.kp.len())
        .map(|i| {
            let (a, b, c) = (gains.kd[i], gains.kp[i], gains.ki[i]);
            if !(d[i] > 0.0 && alpha > 0.0 && lambda_min > 0.0 && c > 0.0) {
                return f64::INFINITY;
            }
            let beta = b - alpha * alpha * lambda_max;
            let u = alpha * a - b;
            let quadratic =
                a * a / lambda_min + (alpha * u * u + 2.0 * c * u + beta * c) / (alpha * d[i]);
            let v = (2.0 * w0 * quadratic).sqrt();
            if v.is_nan() { f64::INFINITY } else { v }
        })
        .collect()
}

/// The integral term bounded on the sublevel set (issue #31, part 4; module doc "The
/// integral on the set"): |cᵢξᵢ| ≤ Iᵢ = √(2W₀·cᵢβᵢ/(α·dᵢ)), βᵢ = bᵢ − α²λ̄,
/// dᵢ = βᵢ − cᵢ/α; ∞ where dᵢ ≤ 0 or α ≤ 0, 0 where cᵢ = 0.
pub fn pid_integral_bound(
    gains: &GravityCompensatedGains,
    lambda_max: f64,
    alpha: f64,
    w0: f64,
) -> Vec<f64> {
    let d = curvatures(gains, lambda_max, alpha);
    (0..gains.kp.len())
        .map(|i| {
            let (b, c) = (gains.kp[i], gains.ki[i]);
            if c == 0.0 {
                return 0.0;
            }
            if !(d[i] > 0.0 && alpha > 0.0 && c > 0.0) {
                return f64::INFINITY;
            }
            let beta = b - alpha * alpha * lambda_max;
            let v = (2.0 * w0 * c * beta / (alpha * d[i])).sqrt();
            if v.is_nan() { f64::INFINITY } else { v }
        })
        .collect()
}

/// The box q_d ± w, each half-width at most π (module doc).
pub fn box_around(q_d: &[f64], half_widths: &[f64]) -> Vec<[f64; 2]> {
    q_d.iter()
        .zip(half_widths)
        .map(|(q, w)| {
            let w = if w.is_finite() {
                w.clamp(1e-3, std::f64::consts::PI)
            } else {
                std::f64::consts::PI
            };
            [q - w, q + w]
        })
        .collect()
}

/// The first box of [`choose`]: q_d ± 1.25·√(4W₀/bᵢ) (at least 0.05 rad), with W₀
/// the start's level at α_lo (under a disturbance it grows with α).
pub fn first_box(gains: &GravityCompensatedGains, start: &Start<'_>) -> Vec<[f64; 2]> {
    let alpha_lo = super::alpha_lower(gains);
    let guess = if alpha_lo.is_finite() && alpha_lo > 0.0 {
        alpha_lo.min(1.0)
    } else {
        1.0
    };
    let w0 = start.level(gains, guess);
    let q_d = start.q_d;
    let widths: Vec<f64> = gains
        .kp
        .iter()
        .map(|b| {
            if *b > 0.0 {
                (WIDEN * (4.0 * w0 / b).sqrt()).max(0.05)
            } else {
                f64::INFINITY
            }
        })
        .collect();
    box_around(q_d, &widths)
}

/// One round of [`choose`]: the box, the bounds proved on it, and its fit.
#[derive(Debug, Clone)]
pub struct Round {
    pub region: Vec<[f64; 2]>,
    pub bounds: RobotBounds,
    pub fit: Option<RegionFit>,
}

/// A fitting box this much wider than its sublevel set (fit above it) gets one
/// narrower try, [`NARROW`] × ρ: tighter bounds, a smaller λ̄ and so a smaller ρ.
const NARROW_IF: f64 = 1.2;

/// The narrower try's half-widths over the sublevel set's ρ.
const NARROW: f64 = 1.05;

/// The rounds of [`choose`] and the one the answer is on.
#[derive(Debug, Clone)]
pub struct Rounds {
    /// Every box proved, in order (one per `prove` call).
    pub rounds: Vec<Round>,
    /// The answer's round: the narrowest that fits, else the last.
    pub answer: usize,
}

impl Rounds {
    /// The answer's round.
    pub fn chosen(&self) -> Option<&Round> {
        self.rounds.get(self.answer)
    }
}

/// The search for a box (module doc): `prove(box)` gives the sound bounds on a box
/// (or why not); the rounds widen until the sublevel set fits (fit > 1), at most
/// [`ROUNDS`] boxes; a box that fits with room to spare (fit > [`NARROW_IF`]) gets
/// one narrower try at [`NARROW`] × ρ, kept when it fits too. Which boxes were tried
/// is a search, not part of the proof: the certificate is the check of the answer's
/// box with the bounds proved on it.
pub fn choose<E>(
    gains: &GravityCompensatedGains,
    start: &Start<'_>,
    mut prove: impl FnMut(&[[f64; 2]]) -> Result<RobotBounds, E>,
) -> Result<Rounds, E> {
    let q_d = start.q_d;
    let mut region = first_box(gains, start);
    let mut rounds: Vec<Round> = Vec::new();
    let mut narrowed = false;
    let mut answer = 0;
    while rounds.len() < ROUNDS + 1 {
        let bounds = prove(&region)?;
        let geometry = RegionGeometry::new(&region, q_d);
        let fit = bounds.inertia_derivative_bound().map(|k_m| {
            fit(
                gains,
                bounds.mass_matrix_max_eigenvalue(),
                k_m,
                &geometry,
                start,
            )
        });
        let holds = fit.as_ref().is_some_and(RegionFit::holds);
        let hopeless = fit
            .as_ref()
            .is_none_or(|f| f.b_margin <= 0.0 || f.rho.iter().any(|r| !r.is_finite()));
        let widths = |f: &RegionFit, by: f64| -> Vec<[f64; 2]> {
            let w: Vec<f64> = f.rho.iter().map(|r| by * r).collect();
            box_around(q_d, &w)
        };
        let next = match &fit {
            // The narrower try is the last: kept if it fits, else the box before it.
            _ if narrowed => None,
            Some(f) if holds && f.fit > NARROW_IF => {
                narrowed = true;
                Some(widths(f, NARROW))
            }
            Some(f) if !holds && !hopeless && rounds.len() + 1 < ROUNDS => Some(widths(f, WIDEN)),
            _ => None,
        };
        let keep = holds
            || !rounds
                .get(answer)
                .is_some_and(|r| r.fit.as_ref().is_some_and(RegionFit::holds));
        rounds.push(Round {
            region: region.clone(),
            bounds,
            fit,
        });
        if keep {
            answer = rounds.len() - 1;
        }
        match next {
            Some(next) if next != region => region = next,
            _ => break,
        }
    }
    Ok(Rounds { rounds, answer })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gains(kp: f64, kd: f64, ki: f64) -> GravityCompensatedGains {
        GravityCompensatedGains {
            kp: vec![kp, kp],
            kd: vec![kd, kd],
            ki: vec![ki, ki],
        }
    }

    /// The sublevel set's half-widths are √(2W₀/dᵢ) at the chosen α, E is the
    /// largest of them, and the fit is minᵢ gᵢ/ρᵢ: checked by hand on a symmetric
    /// 2-joint case.
    #[test]
    fn the_fit_is_the_nearer_face_over_the_sublevel_half_width() {
        let g = gains(100.0, 10.0, 5.0);
        let q_d = [0.0, 0.0];
        let q0 = [0.2, 0.0];
        let w0 = start_level(&g, &q0, &q_d);
        assert!((w0 - 0.5 * 100.0 * 0.04).abs() < 1e-12);
        let region = [[-0.5, 0.5], [-0.4, 0.6]];
        let geometry = RegionGeometry::new(&region, &q_d);
        assert_eq!(geometry.near, vec![0.5, 0.4]);
        let start = Start {
            q0: &q0,
            q_d: &q_d,
            disturbance: None,
        };
        let f = fit(&g, 1.0, 2.0, &geometry, &start);
        assert!(f.holds(), "{f:?}");
        assert_eq!(f.start_level, w0);
        assert!(f.alpha > f.alpha_lo);
        let d = 100.0 - 5.0 / f.alpha - f.alpha * f.alpha;
        let rho = (2.0 * w0 / d).sqrt();
        assert!((f.rho[0] - rho).abs() < 1e-12 && (f.rho[1] - rho).abs() < 1e-12);
        assert!((f.error_bound - rho).abs() < 1e-12);
        assert!((f.fit - 0.4 / rho).abs() < 1e-12);
        let eq34 = 10.0 - f.alpha * (10.0 + 2.0 + rho * 2.0);
        assert!((f.eq34_margin - eq34).abs() < 1e-12);
        // The start itself lies inside the sublevel set's box.
        assert!(f.rho[0] >= 0.2);
    }

    /// Among the α that meet (32) and (34), the one chosen has the best fit (a finer
    /// grid does not beat it by more than its spacing allows).
    #[test]
    fn the_chosen_alpha_has_the_best_fit_among_admissible_ones() {
        let g = GravityCompensatedGains {
            kp: vec![300.0, 40.0, 90.0],
            kd: vec![30.0, 6.0, 12.0],
            ki: vec![40.0, 3.0, 9.0],
        };
        let q_d = [0.1, -0.2, 0.3];
        // W₀ = ½·300·e₀₁² = 4.
        let q0 = [0.1 + (8.0f64 / 300.0).sqrt(), -0.2, 0.3];
        let start = Start {
            q0: &q0,
            q_d: &q_d,
            disturbance: None,
        };
        let region = box_around(&q_d, &[0.6, 1.2, 0.8]);
        let geometry = RegionGeometry::new(&region, &q_d);
        let f = fit(&g, 2.0, 3.0, &geometry, &start);
        assert!((f.start_level - 4.0).abs() < 1e-12);
        assert!(f.b_margin > 0.0 && f.eq34_margin > 0.0, "{f:?}");
        for k in 1..5000 {
            let a = f.alpha_lo + (1.0 - f.alpha_lo) * k as f64 / 5000.0;
            let other = at_alpha(&g, (2.0, 3.0), &geometry, &start, f.alpha_lo, a);
            if other.b_margin > 0.0 && other.eq34_margin > 0.0 {
                assert!(
                    other.fit <= f.fit * (1.0 + 1e-2),
                    "α = {a}: {other:?} vs {f:?}"
                );
            }
        }
    }

    /// Under a bias the start's level is W(x(0)) with ξ(0) = C⁻¹d, the largest over
    /// the biases (module doc, "Under a disturbance"), computed here by hand; a k₂
    /// whose k_v = k₂λ̄ reaches ½λ_m{A} leaves no admissible α (condition 4).
    #[test]
    fn a_biased_start_is_at_its_worst_level_and_a_large_k2_fails_condition_4() {
        let g = gains(100.0, 10.0, 5.0);
        let (q0, q_d) = ([0.2, -0.1], [0.0, 0.0]);
        let d = crate::laws::arimoto::disturbance::resolve(
            &crate::laws::arimoto::disturbance::DisturbanceSpec {
                bias: vec![3.0, -1.0],
                ..Default::default()
            },
            None,
            Some(&q_d),
            1.0,
        )
        .expect("a bias");
        let start = Start {
            q0: &q0,
            q_d: &q_d,
            disturbance: Some(&d),
        };
        let alpha = 0.3;
        let by_hand = 0.5 * (100.0 * 0.04 + 2.0 * 0.2 * 3.0 + alpha * 9.0 / 5.0)
            + 0.5 * (100.0 * 0.01 + 2.0 * 0.1 * 1.0 + alpha * 1.0 / 5.0);
        assert!((start.level(&g, alpha) - by_hand).abs() < 1e-12);
        let geometry = RegionGeometry::new(&box_around(&q_d, &[1.5, 1.5]), &q_d);
        let f = fit(&g, 1.0, 2.0, &geometry, &start);
        assert!(f.holds(), "{f:?}");
        assert_eq!(f.start_level, start.level(&g, f.alpha));
        let k2 = crate::laws::arimoto::disturbance::Disturbance {
            k2: 6.0,
            ..d.clone()
        };
        let heavy = Start {
            disturbance: Some(&k2),
            ..start
        };
        let f = fit(&g, 1.0, 2.0, &geometry, &heavy);
        let m = f.disturbance.as_ref().expect("margins");
        assert!(m.damping < 0.0 && !f.holds(), "{f:?}");
    }

    /// Review of issue #28, F4: a NaN start value (0/0 from a zero cᵢ under a zero
    /// bias on that joint) was dropped by `max`, and the level fell back to the
    /// exact compensation's W₀; it reads as +∞ now.
    #[test]
    fn a_nan_start_value_is_an_infinite_level_not_the_exact_one() {
        let g = GravityCompensatedGains {
            kp: vec![100.0, 100.0],
            kd: vec![10.0, 10.0],
            ki: vec![0.0, 5.0],
        };
        let (q0, q_d) = ([0.2, 0.1], [0.0, 0.0]);
        let d = crate::laws::arimoto::disturbance::resolve(
            &crate::laws::arimoto::disturbance::DisturbanceSpec {
                bias: vec![0.0, 1.0],
                ..Default::default()
            },
            None,
            Some(&q_d),
            1.0,
        )
        .expect("a bias");
        let start = Start {
            q0: &q0,
            q_d: &q_d,
            disturbance: Some(&d),
        };
        assert_eq!(start.level(&g, 0.3), f64::INFINITY);
    }

    /// Gains whose (32) fails have no admissible α: the fit reports the failure.
    #[test]
    fn no_alpha_when_b_does_not_exceed_a() {
        let g = gains(10.0, 12.0, 1.0);
        let q_d = [0.0, 0.0];
        let geometry = RegionGeometry::new(&box_around(&q_d, &[1.0, 1.0]), &q_d);
        let q0 = [(0.02f64).sqrt(), 0.0];
        let start = Start {
            q0: &q0,
            q_d: &q_d,
            disturbance: None,
        };
        let f = fit(&g, 1.0, 1.0, &geometry, &start);
        assert!(!f.holds());
        assert!(f.b_margin <= 0.0);
    }

    /// The rounds stop at the first box the set fits in, and widen otherwise.
    #[test]
    fn the_search_widens_until_the_set_fits() {
        let g = gains(100.0, 10.0, 5.0);
        let (q0, q_d) = ([0.3, 0.0], [0.0, 0.0]);
        let mut proved = Vec::new();
        let start = Start {
            q0: &q0,
            q_d: &q_d,
            disturbance: None,
        };
        let chosen = choose(&g, &start, |region| {
            proved.push(region.to_vec());
            // λ̄ grows with the box, as a real arm's may.
            let w = region[0][1] - region[0][0];
            RobotBounds::new(
                crate::bounds::BoundsInput {
                    dof: 2,
                    lambda_max: 1.0 + w,
                    lambda_min: Some(0.1),
                    k_c: 1.0,
                    k_g: 0.0,
                    k_m: Some(2.0),
                },
                crate::bounds::BoundsMethod::Sound,
            )
            .map_err(|e| e.to_string())
        })
        .expect("rounds");
        let last = chosen.chosen().expect("a round");
        let fit = last.fit.as_ref().expect("fit");
        assert!(fit.holds(), "{chosen:?}");
        assert_eq!(proved.len(), chosen.rounds.len());
        assert_eq!(proved.get(chosen.answer), Some(&last.region));
    }

    /// A box that fits with room to spare gets one narrower try at 1.05 ρ, kept when
    /// the set fits it too (its bounds are smaller, so its ρ is too); the answer is
    /// the narrowest box that fits.
    #[test]
    fn a_box_with_room_to_spare_is_narrowed_once() {
        let g = gains(100.0, 10.0, 5.0);
        let (q0, q_d) = ([0.3, 0.0], [0.0, 0.0]);
        let start = Start {
            q0: &q0,
            q_d: &q_d,
            disturbance: None,
        };
        let chosen = choose(&g, &start, |region| {
            let w = region[0][1] - region[0][0];
            RobotBounds::new(
                crate::bounds::BoundsInput {
                    dof: 2,
                    lambda_max: 0.5 + 0.1 * w,
                    lambda_min: Some(0.1),
                    k_c: 1.0,
                    k_g: 0.0,
                    k_m: Some(1.0),
                },
                crate::bounds::BoundsMethod::Sound,
            )
            .map_err(|e| e.to_string())
        })
        .expect("rounds");
        assert_eq!(chosen.rounds.len(), 2, "{chosen:?}");
        assert_eq!(chosen.answer, 1);
        let [wide, narrow] = [&chosen.rounds[0], &chosen.rounds[1]];
        let (wf, nf) = (
            wide.fit.as_ref().expect("fit"),
            narrow.fit.as_ref().expect("fit"),
        );
        assert!(wf.holds() && wf.fit > NARROW_IF, "{wf:?}");
        assert!(nf.holds(), "{nf:?}");
        assert!(narrow.region[0][1] < wide.region[0][1]);
        assert!((narrow.region[0][1] - NARROW * wf.rho[0]).abs() < 1e-12);
    }
}
