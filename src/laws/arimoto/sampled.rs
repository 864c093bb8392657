//! # The sampled-data certificate (issue #31, part 1): the longest control period
//!
//! **Setting.** PD or PID with exact gravity compensation (the PID under a
//! disturbance of (21) too: "Under a disturbance" below), no Coulomb friction, DC
//! motors only without inductance ("Through DC motors" below) (the plant's viscous
//! friction F_v, exactly as stated,
//! is in the claim as damping: the held torque (S1) keeps the controller's K_D, the
//! plant adds −F_vθ̇ between updates, and the proof below runs with A the loop's
//! K_D + F_v as [`crate::laws::hold`], "Viscous friction on the plant", adapts it),
//! revolute joints, from rest at q0 with a zero integral; the
//! notation of the parent module (A = K_D, B = K_P, C = K_I diagonal and positive,
//! e = θ − θ₀ with θ₀ = q_d, M = R(θ), W of (29); for the PD C = 0 and there is no
//! ξ). A digital controller measures θ and θ̇ at update instants
//! t₀ = 0 < t₁ < t₂ < … whose intervals are all at most h, and holds between them
//! (a zero-order hold) the whole torque, its gravity term included:
//!
//! ```text
//! u_k = g(θ_k) − Aθ̇_k − Be_k − Cξ̂_k,                                            (S1)
//! ```
//!
//! where ξ̂_k is one of: (i) the continuous ∫₀^{t_k} e dt (what `simulate` with
//! `controller_rate` integrates); (ii) the rectangular sum Σ_{j<k}(t_{j+1} − t_j)e_j,
//! updated after the command; (iii) that sum with (t_{k+1} − t_k)e_k added before
//! the command (the interval that starts at the update). control_toolbox's PID (its
//! pid.cpp) adds dt·e to its i_term after forming the command, dt the interval that
//! ends at the update: with equal intervals that is (ii) (up to its first update);
//! under jitter it is neither and is not covered.
//! Between updates the plant is Mθ̈ + Cor(θ, θ̇)θ̇ + g(θ) = u_k (+ F_vθ̇ on the left
//! with friction), Cor the Christoffel matrix.
//!
//! **Why a new Lyapunov function.** The PID's Ẇ of (29) is negative only in (θ̇, e)
//! and its convergence is LaSalle's, which a hold does not inherit: the hold's error
//! has a part in ξ (through θ̈) that nothing in Ẇ dominates. The proof uses
//!
//! ```text
//! V = W + ε·U,   U = ξᵀMθ̇ + ξᵀAe + ½ξᵀBξ,   ε ≥ 0,                              (S2)
//! ```
//!
//! whose U is chosen so that its derivative has −ξᵀCξ and no cross term of ξ with θ̇
//! or e (the −ξᵀAθ̇ and −ξᵀBe of ξᵀMθ̈ cancel against d(ξᵀAe)/dt and d(½ξᵀBξ)/dt);
//! for the PD, ε = 0 and V = W with C = 0, which is strict already. Velocities are
//! measured in the A-norm |x|_A = √(xᵀAx), so the hold's main error, the damping
//! term A(θ̇_k − θ̇), is compared with Ẇ's −θ̇ᵀAθ̇ in one metric.
//!
//! **Bounds.** On a set D of configurations (the motion's box 𝔅 of [`super::region`],
//! or every θ for bounds over the full turn): λ_min·I ⪯ M ⪯ λ̄·I; ‖Σᵢxᵢ∂M/∂θᵢ‖₂ ≤
//! k_m‖x‖; ‖Cor(θ, x)x‖ ≤ k_c‖x‖²; ‖∂g/∂θ‖₂ ≤ k_g; all proved by the certificate's own
//! search over D. a_m, a_M are the least and largest aᵢ, likewise b_m, b_M, c_m, c_M;
//! μ = a_M/λ_min ≥ ‖A^½M⁻¹A^½‖ and r = √(a_M/a_m).
//!
//! **Claim.** Let α > 0 and ε ≥ 0 with dᵢ = bᵢ − cᵢ/α − α²λ̄ > 0 for every i
//! (βᵢ = bᵢ − α²λ̄), and
//!
//! ```text
//! κ = ε·max(2λ̄/b_m, 2(a_M + αλ̄)²/(b_m·minᵢdᵢ)) < 1,    W̄ = W₀/(1 − κ),  W₀ = ½e₀ᵀBe₀,
//! E = √(2W̄/minᵢdᵢ),  ρᵢ = √(2W̄/dᵢ),  v̄ = √(2W̄·maxᵢ(1/λ_min + α²/dᵢ)),
//! ξ̄ = √(2W̄·maxᵢ βᵢ/(αcᵢdᵢ))   (0 for the PD),
//! ```
//!
//! and, when D is a box, ρᵢ < gᵢ (q_d's distance to its nearer face on joint i). In
//! the coordinates ζ = (|θ̇|_A, ‖e‖, ‖ξ‖) let
//!
//! ```text
//! Q₀ = [[1 − (αλ̄ + ½αk_mE + ½εk_mξ̄)/a_m,  −½(α√a_M + ελ̄/√a_m),  0  ],
//!       [ ·,                                minᵢ(αbᵢ − cᵢ) − εa_M,   0  ],
//!       [ 0,                                0,                       εc_m]],
//! N  = [[r·k_c v̄/λ_min,  √a_M·k_g/λ_min,  0], [1/√a_m, 0, 0], [0, 1, 0]],
//! G  = [[μ + r·k_c v̄/λ_min,  √a_M(b_M + hc_M)/λ_min,  √a_M·c_M/λ_min], [1/√a_m, 0, 0], [0, 1, 0]],
//! Γ  = (∫₀ʰ e^{Ns} ds)·G,    Ψ = (I − Γ)⁻¹Γ,
//! p₁ = (1, α√a_M, ε√a_M),   p₂ = (1/√a_m, α, ε),   p₃ = (ελ̄/√a_m, c_M + εa_M, αc_M + εb_M),
//! r₁ = Ψᵀ(1, 0, 0),  r₂ = Ψᵀ(0, k_g + b_M + hc_M, c_M) + hc_M·(0, 1, 0),  r₃ = Ψᵀ(0, 1, 0),
//! Q(h) = Q₀ − ½Σⱼ(pⱼrⱼᵀ + rⱼpⱼᵀ)
//! ```
//!
//! (for the PD, the leading 2×2 blocks: its ξ rows and columns are zero). If the
//! spectral radius of Γ is below 1 and Q(h) ≻ 0, then from rest at q0 with a zero
//! integral, for every update sequence with intervals ≤ h and each integral (i)–(iii),
//! the state stays in D with V ≤ W₀, hence W ≤ W̄ ((a): V ≥ (1 − κ)W needs θ ∈ D),
//! within |θᵢ − q_d,i| ≤ ρᵢ, and converges exponentially to the target.
//!
//! **Proof.** (a) *V against W.* For θ ∈ D, with z = θ̇ + αe, minimising W over ξ
//! (at ξ = −e/α) gives W ≥ ½zᵀMz + ½Σᵢdᵢeᵢ² ≥ ½zᵀMz + ½minᵢdᵢ‖e‖² (`region`'s (a)).
//! With θ̇ = z − αe, U = ξᵀMz + ξᵀ(A − αM)e + ½ξᵀBξ; |ξᵀMz| ≤ √λ̄‖ξ‖√(zᵀMz) ≤
//! ¼b_m‖ξ‖² + (λ̄/b_m)zᵀMz, ‖A − αM‖ ≤ a_M + αλ̄ gives |ξᵀ(A − αM)e| ≤ ¼b_m‖ξ‖² +
//! ((a_M + αλ̄)²/b_m)‖e‖², and ½ξᵀBξ ≥ ½b_m‖ξ‖²; so U ≥ −(κ/ε)W and
//! V ≥ (1 − κ)W ≥ 0. Hence V ≤ W₀ gives W ≤ W̄. From W ≥ Σᵢ½yᵢᵀHᵢyᵢ, yᵢ = (zᵢ, eᵢ, ξᵢ),
//! Hᵢ = diag(λ_min, [[βᵢ, cᵢ], [cᵢ, αcᵢ]]) ≻ 0 (`region`, "The torque on the set"),
//! Cauchy–Schwarz in each Hᵢ's inner product with ℓ = (0, 1, 0), (1, −α, 0) and
//! (0, 0, 1) (ℓᵀHᵢ⁻¹ℓ = 1/dᵢ, 1/λ_min + α²/dᵢ, βᵢ/(αcᵢdᵢ)) gives |eᵢ| ≤ ρᵢ,
//! ‖e‖ ≤ E, ‖θ̇‖ ≤ v̄ and ‖ξ‖ ≤ ξ̄ on {θ ∈ D, W ≤ W̄} (summing over i for the norms:
//! Σᵢ(ℓᵀyᵢ)² ≤ maxᵢ(ℓᵀHᵢ⁻¹ℓ)·Σᵢyᵢᵀ Hᵢyᵢ ≤ maxᵢ(ℓᵀHᵢ⁻¹ℓ)·2W). At the start V = W = W₀.
//!
//! (b) *The continuous part.* Write u_k = u(x(t)) + δ(t), u(x) = g(θ) − Aθ̇ − Be − Cξ
//! the law at the current state, and ξ̇ = e + w (w = 0 in (i), e_k − e in (ii), (iii)).
//! Then Mθ̈ = −Corθ̇ − Aθ̇ − Be − Cξ + δ. With (Ṁ − Cor)θ̇ = ∂T/∂θ (Euler–Lagrange) and
//! xᵀ∂T/∂θ = ½θ̇ᵀ(Σᵢxᵢ∂M/∂θᵢ)θ̇, W of (29) and U have, exactly,
//!
//! ```text
//! Ẇ = −θ̇ᵀ(A − αM)θ̇ + αeᵀ∂T/∂θ − eᵀ(αB − C)e − αeᵀAθ̇ + (θ̇ + αe)ᵀδ + (Ce + αCξ)ᵀw,
//! U̇ = eᵀMθ̇ + eᵀAe + ξᵀ∂T/∂θ − ξᵀCξ + ξᵀδ + (Mθ̇ + Ae + Bξ)ᵀw
//! ```
//!
//! (the first is Arimoto–Miyazaki (30) re-derived with δ and w; its printed sign of
//! the ∂T/∂θ term does not matter under the norm bound). With ‖θ̇‖ ≤ |θ̇|_A/√a_m,
//! θ̇ᵀMθ̇ ≤ (λ̄/a_m)|θ̇|²_A, |xᵀAθ̇| ≤ √a_M‖x‖|θ̇|_A, |eᵀ∂T/∂θ| ≤ ½k_mE‖θ̇‖²,
//! |ξᵀ∂T/∂θ| ≤ ½k_mξ̄‖θ̇‖² and the norms of B, C and M, the terms without δ and w are
//! at most −ζᵀQ₀ζ.
//!
//! (c) *The hold's error.* Fix an interval [t_k, t_{k+1}), t in it, the state in the
//! set on [t_k, t], and let Δ(s) = (|θ̇(s) − θ̇_k|_A, ‖e(s) − e_k‖, ‖ξ(s) − ξ_k‖),
//! ζ_k = ζ(t_k). Then D⁺Δ_e ≤ ‖θ̇‖ ≤ (ζ_k,v + Δ_v)/√a_m, D⁺Δ_ξ ≤ ‖ξ̇‖ ≤ ζ_k,e + Δ_e, and
//! D⁺Δ_v ≤ |θ̈|_A = ‖A^½M⁻¹(g(θ_k) − g(θ) − Aθ̇_k − Be_k − Cξ̂_k − Corθ̇)‖ with
//! ‖A^½M⁻¹A^½‖ ≤ μ, ‖A^½M⁻¹‖ ≤ √a_M/λ_min, ‖g(θ_k) − g(θ)‖ ≤ k_gΔ_e (the segment
//! lies in D: a box is convex), ξ̂_k = ξ_k + σe_k with 0 ≤ σ ≤ h, and ‖Corθ̇‖ ≤
//! k_c v̄‖θ̇‖: so D⁺Δ ≤ NΔ + Gζ_k with Δ(t_k) = 0. N ≥ 0 entrywise, so the comparison
//! lemma gives Δ(τ) ≤ (∫₀^τ e^{Ns}ds)Gζ_k ≤ Γζ_k (τ = t − t_k ≤ h; the integral is
//! entrywise non-decreasing in τ). Componentwise ζ_k ≤ ζ(t) + Δ(t), so
//! (I − Γ)Δ ≤ Γζ(t); with ρ(Γ) < 1, (I − Γ)⁻¹ = ΣΓʲ ≥ 0 and Δ ≤ Ψζ(t). Then
//! (θ̇ + αe + εξ)ᵀδ ≤ (p₁ᵀζ)Δ_v + (p₂ᵀζ)((k_g + b_M)Δ_e + c_MΔ_ξ + hc_M‖e_k‖) (the A
//! part of δ in the A-norm, the rest in the Euclidean norm; ‖e_k‖ ≤ ζ_e + Δ_e) and
//! the w terms are at most (p₃ᵀζ)Δ_e: with Δ ≤ Ψζ, V̇ ≤ −ζᵀQ(h)ζ ≤ −q‖ζ‖²,
//! q = λ_min(Q(h)) > 0.
//!
//! (d) *Invariance and convergence.* The hypotheses are strict and continuous in W̄,
//! so they hold with some W̄₁ > W̄ for W̄; let S₁ = {θ ∈ D, W < W̄₁}. The state starts
//! in S₁. If it left S₁, first at t*, then on [0, t*) V̇ ≤ 0 by (c) (V is continuous
//! and piecewise C¹), so V(t*) ≤ W₀, W(t*) ≤ W̄ < W̄₁ and |θᵢ − q_d,i| ≤ ρᵢ < gᵢ by (a):
//! x(t*) ∈ S₁ with θ(t*) inside D, and the state stays in S₁ a while longer, a
//! contradiction. So V ≤ W₀ throughout and V̇ ≤ −q‖ζ‖²; on the set V ≤ c̄‖ζ‖² (each
//! term of V is a product of ‖θ̇‖ ≤ ζ_v/√a_m, ‖e‖, ‖ξ‖ with the bounds above), so
//! V ≤ W₀e^{−qt/c̄}, and with (a) (θ̇, e, ξ) → 0 exponentially. ∎
//!
//! **Under a disturbance** (the PID only: under one the PD does not reach q_d; a
//! bias b, a payload other than the nominal one or a payload range, the user's k₁,
//! k₂ of (21); [`super::disturbance`], whose notation this follows). The plant is
//! Mθ̈ + Corθ̇ + ĝ(θ) + f = u_k (+ F_vθ̇, in A as above) with f = d + g_r, the bias
//! d = f(0, θ₀) constant (b plus (m − m̂)γ(θ₀) for the plant's payload m) and
//! ‖g_r(θ, θ̇)‖ ≤ k₁‖e‖ + k_v‖θ̇‖, k_v = k₂λ̄ (‖p‖ = ‖Mθ̇‖ ≤ λ̄‖θ̇‖), k₁ the user's plus
//! |m − m̂|_max·L_γ. gaintune's payload term holds for every θ (mean value theorem
//! on the segment from θ₀, L_γ ≥ sup‖∂γ/∂θ‖); the user's k₁, k₂ are taken to hold on
//! the claim's closed set S = {θ ∈ D, W ≤ W̄} (W̄ is `level`, v̄ `velocity_bound`; a
//! note of the answer states α, W̄, E and v̄). Only the pointwise bound of g_r is
//! used, so it may vary in time and depend on ξ; the bias d must be constant. λ_min, λ̄, k_m,
//! k_c hold for the plant's payload (the bounds are over the payload range, their
//! extremes at its ends) and k_g for ĝ's (the nominal payload lies in the range).
//! With ξ = η + C⁻¹d (η the controller's integral, ξ̂_k = η̂_k + C⁻¹d, so (i)–(iii)
//! and w are unchanged) the held torque is u_k = ĝ(θ_k) − Aθ̇_k − Be_k − Cξ̂_k + d and
//! Mθ̈ = −Corθ̇ − Aθ̇ − Be − Cξ + δ − g_r, δ as in (b). The claim holds with these
//! changes, and its proof with them:
//!
//! - (a') The start is x(0) = (0, e₀, ξ₀), ξ₀ = C⁻¹d, and
//!   V₀ = ½e₀ᵀBe₀ + e₀ᵀd + ½α·dᵀC⁻¹d + ε(dᵀC⁻¹Ae₀ + ½dᵀC⁻¹BC⁻¹d) = V(x(0)) replaces
//!   W₀ (W̄ = V₀/(1 − κ)). V₀ is convex in d and d affine in the payload, so its
//!   largest value over the range is at an end: the claim takes the larger of the
//!   two ends' (with a rounding allowance, its terms can cancel). At θ̇ = 0 no term
//!   of W or U has M, and (a)'s bounds with a_M for a_M + αλ̄ give W(x(0)) ≥
//!   ½Σᵢdᵢe₀ᵢ² and V₀ ≥ (1 − κ)W(x(0)): |e₀ᵢ| ≤ ρᵢ < gᵢ, q0 lies in D.
//! - (b') V̇ gains −(θ̇ + αe + εξ)ᵀg_r (Ẇ's (θ̇ + αe)ᵀMθ̈ and U̇'s ξᵀMθ̈), at most
//!   (ζ_v/√a_m + αζ_e + εζ_ξ)(k₁ζ_e + k_vζ_v/√a_m): Q₀ loses k_v/a_m at (v, v),
//!   αk₁ at (e, e), ½(k₁ + αk_v)/√a_m at (v, e), ½εk₁ at (ξ, e) and ½εk_v/√a_m at
//!   (ξ, v) (each off-diagonal entry on both sides).
//! - (c') |θ̈|_A gains ‖A^½M⁻¹g_r‖ ≤ (√a_M/λ_min)(k₁(ζ_k,e + Δ_e) + k_v(ζ_k,v +
//!   Δ_v)/√a_m): N and G as [`crate::laws::hold`] extends them. δ is the law's own
//!   terms and is unchanged, so are the pⱼ and rⱼ.
//! - (d') The user's constants hold on S, not on (d)'s larger S₁, so the invariance
//!   runs on S itself: let t* be the supremum of the times up to which the state is
//!   in S. On [0, t*] (c) holds, so V(t*) ≤ V₀ − q∫₀^{t*}‖ζ‖². If t* were finite, the
//!   state would be on S's boundary at t*: |eᵢ| ≤ ρᵢ < gᵢ keeps θ inside D, so
//!   W(t*) = W̄ and, by (a), V(t*) ≥ (1 − κ)W̄ = V₀. Then ζ ≡ 0 on [0, t*]: the state
//!   sat at the equilibrium (θ = q_d, θ̇ = 0, ξ = 0, which the held loop keeps: δ =
//!   0), where W = 0 < W̄ (V₀ > 0 whenever it is not the start), a contradiction.
//!   So the state stays in S, and the rest of (d) gives ζ → 0 exponentially: θ → q_d,
//!   θ̇ → 0 and η → −C⁻¹d.
//!
//! The integral term the controller holds is Cη̂ = Cξ̂ − d: its bound on the set
//! (`sampled_data.integral_bound`) adds |dᵢ| at the range's worse end.
//!
//! **Through DC motors** (Arimoto–Miyazaki Sec. 3 without inductance, ε = 0, the
//! only case with a continuous certificate; [`super::motors`]). The controller holds
//! the voltage v_k = Γ⁻¹τ_c,k, τ_c,k the law's torque (S1) at the update, and the
//! motor delivers τ = Γv_k − Gθ̇ = τ_c,k − Gθ̇ (G = diag ζ, the back-EMF's damping) at
//! the current velocity: a viscous damping acting continuously, exactly as the
//! plant's friction above. The claim runs with A the loop's K_D + F_v + G and f_M =
//! maxᵢ(F_v,i + ζᵢ) ([`crate::laws::hold`], "Viscous friction on the plant", word for
//! word with F_v + G for F_v), and the rotors' reflected inertia D is in M (the bounds
//! are of M + D, Weyl; D is constant, so Cor, k_c and k_m are M's). It assumes, as
//! the continuous certificate does, that the voltage is delivered (no saturation)
//! and the motors are as stated (exactly: less or more back-EMF is not covered).
//!
//! **What it does not cover.** A velocity differenced from positions (a further
//! delay), a computation delay between measuring and applying, a torque the drive
//! does not deliver (the certificate's own torque assumption, checked on the
//! simulated run), control_toolbox's integral under jitter or when its first update
//! adds dt·e₀ with a dt other than the first interval. Jitter is covered for (i)–(iii):
//! any intervals ≤ h. (A cold review found the jitter gap of control_toolbox's sum;
//! it could not falsify the claim in ~600 exact linear cases and on planar 2R arms
//! from 200 states on {V = W₀} each, with jitter and every variant.)
//!
//! **How loose.** Every bound is a norm over D and the set: v̄ lets all of W̄ go into
//! the lightest direction, and μ pairs the largest gain with the least inertia. On a
//! real arm both cost orders of magnitude against the period at which the simulated
//! loop loses stability (BENCHMARKS.md, "Sampled-data periods"). [`max_period`]
//! searches α and ε for the largest h; the search is not the proof: the reported h
//! passed [`check`] at its own (α, ε), as a request's period does.

// `!(x < y)` is meant: it is true for a NaN too, which must fail every hypothesis.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use crate::gains::min_entry;
use crate::laws::Task;
use crate::laws::report::{Condition, SampledData, StabilityReport};

use super::GravityCompensatedGains;
use crate::laws::hold::{self, M3, PIVOT_FLOOR, relative_pivot};

/// What the claim covers and assumes (the report's `sampled_data.covers`).
pub const COVERS: &str = "a digital controller that measures q and q̇ at each update and holds the whole torque ĝ(q_k) − K_D q̇_k − K_P e_k − K_I ξ̂_k until the next (a zero-order hold, the gravity term included), every interval between updates at most max_period (jitter below it included), ξ̂ the continuous integral or a rectangular sum updated after the command, or before it with the interval that starts there (with equal intervals, control_toolbox's i_term, updated after the command, is the first); exact gravity compensation, or for the PID the disturbance its certificate is under (a bias, a payload error within the range, k₁ and k₂ of Arimoto–Miyazaki (21), the user's taken to hold on the claim's set: W ≤ level, ‖q̇‖ ≤ velocity_bound); exactly the plant's viscous friction stated (acting continuously; a plant with less or more is not covered); through DC motors without inductance, the voltage Γ⁻¹τ_c held and the back-EMF acting continuously as damping, exactly as stated (less or more back-EMF, a current-controlled drive or a clamped voltage, |τ_c| > u_max, is not covered); no Coulomb friction; not covered: a velocity differenced from positions, a delay between measuring and applying, an undelivered torque, control_toolbox's sum under jitter (laws::arimoto::sampled)";

/// Why the claim does not apply to `task`'s loop, if it does not.
fn not_applicable(report: &StabilityReport, task: &Task<'_>, integral: bool) -> Option<String> {
    if !report.conditions_hold {
        return Some("the continuous-time conditions do not all hold".to_string());
    }
    // Whatever withholds the continuous certificate (sampled or unproved recorded
    // bounds, a prismatic joint, bounds over the joint limits, a payload range the
    // compensation does not know, Coulomb friction, ...) withholds the sampled one,
    // which assumes all of it.
    if !report.certified {
        return Some(format!(
            "the continuous-time certificate is withheld ({})",
            report.reasons.join(", ")
        ));
    }
    if task.q_d.is_none() {
        return Some(
            "no target q_d: the claim is for the motion from rest at q0 to q_d".to_string(),
        );
    }
    // The plant's viscous friction is in the claim as damping (hold's doc); the rest
    // of a disturbance through (21), for the PID (module doc, "Under a disturbance").
    if let Some(d) = task.disturbance.filter(|d| !d.is_viscous_friction_only()) {
        if !integral {
            return Some("the PD under a disturbance (a bias, payload error or range, or the user's k₁, k₂) does not reach q_d, and the sampled-data claim is for the motion to it".to_string());
        }
        if d.biases.is_empty() || !d.biases.iter().flatten().all(|b| b.is_finite()) {
            return Some("the disturbance's bias at the target is not known".to_string());
        }
    }
    // Through DC motors the claim holds the voltage with the back-EMF acting
    // continuously (module doc, "Through DC motors"): without inductance only (with
    // it the continuous certificate is withheld already, `arimoto.motor_inductance`).
    if task
        .motors
        .is_some_and(|m| m.inductance.iter().any(|l| !(*l == 0.0)))
    {
        return Some(
            "DC motors with armature inductance: the currents are states the sampled-data claim does not have (the continuous certificate needs ε = 0 too)".to_string(),
        );
    }
    if task.friction.is_some_and(|f| f.has_coulomb()) {
        return Some(
            "the plant has Coulomb friction, which the sampled-data claim does not cover (viscous friction it does, as damping)".to_string(),
        );
    }
    if task
        .bounds
        .mass_matrix_min_eigenvalue()
        .is_none_or(|l| !(l > 0.0))
    {
        return Some("no positive lower bound λ_min{M} (bounds.lambda_min)".to_string());
    }
    if task.bounds.inertia_derivative_bound().is_none() {
        return Some("no bound k_m of ∂M/∂q (bounds.k_m)".to_string());
    }
    None
}

/// The sampled-data certificate of a gravity-compensated law at the end of its
/// certificate ([`crate::laws::Controller::complete`]): `stability.sampled_data` with
/// the longest period [`max_period`] certifies for `task`, and, when the request gives
/// its controller's rate, the condition `sampled.period_within_certified` (the claim
/// at the certified period covers every shorter interval).
pub fn push_sampled_data(
    report: &mut StabilityReport,
    gains: &GravityCompensatedGains,
    integral: bool,
    task: &Task<'_>,
) {
    use crate::model::bounds::BoundsDomain;
    // The loop's damping K_D + F_v (+ G through DC motors) and the plant's f_M
    // ([`hold`], "Viscous friction on the plant"; module doc, "Through DC motors").
    let friction = task
        .friction
        .filter(|f| f.has_viscous())
        .map_or(&[][..], |f| f.viscous.as_slice());
    let with_back_emf: Vec<f64>;
    let viscous = match task.motors {
        None => friction,
        Some(m) => {
            let zeta = m.back_emf_damping();
            with_back_emf = (0..zeta.len().max(friction.len()))
                .map(|i| {
                    friction.get(i).copied().unwrap_or(0.0).max(0.0)
                        + zeta.get(i).copied().unwrap_or(0.0)
                })
                .collect();
            &with_back_emf
        }
    };
    let loop_gains = super::region::with_viscous_damping(gains, viscous);
    let plant_damping = viscous.iter().copied().fold(0.0, f64::max);
    let gains = &loop_gains;
    let disturbance = task.disturbance.filter(|d| !d.is_viscous_friction_only());
    let point = match not_applicable(report, task, integral) {
        Some(reason) => Err(reason),
        None => {
            let q_d = task.q_d.unwrap_or_default();
            let start_error: Vec<f64> = task.q0.iter().zip(q_d).map(|(a, b)| a - b).collect();
            let near = task
                .model
                .filter(|m| m.detail.domain_kind == BoundsDomain::Motion)
                .map(|m| super::region::RegionGeometry::new(&m.detail.domain, q_d).near);
            let inputs = SampledInputs {
                gains,
                integral,
                lambda_max: task.bounds.mass_matrix_max_eigenvalue(),
                lambda_min: task.bounds.mass_matrix_min_eigenvalue().unwrap_or(0.0),
                k_m: task
                    .bounds
                    .inertia_derivative_bound()
                    .unwrap_or(f64::INFINITY),
                k_c: task.bounds.coriolis_bound(),
                k_g: task.bounds.gravity_lipschitz(),
                start_level: super::region::start_level(gains, task.q0, q_d),
                near: near.as_deref(),
                plant_damping,
                // Its viscous friction is the loop's damping above, not part of this.
                disturbance: disturbance.map(|d| SampledDisturbance {
                    k1: d.k1,
                    k2: d.k2,
                    biases: &d.biases,
                    start_error: &start_error,
                }),
            };
            max_period(&inputs).ok_or_else(|| {
                "no α, ε and period pass the claim's conditions on these bounds (laws::arimoto::sampled)".to_string()
            })
        }
    };
    let ok = point.as_ref().ok();
    // The integral term on the sampled loop's set (review of issue #31, W2): the set
    // is {θ ∈ D, W ≤ W̄} at the claim's own α, so the region's bound
    // √(2W̄·cᵢβᵢ/(α·dᵢ)) of ξ there, plus cᵢ·h·ρᵢ for an integral updated before the
    // command (ξ̂_k = ξ_k + σe_k, σ ≤ h, |eᵢ| ≤ ρᵢ = √(2W̄/dᵢ)).
    // Under a disturbance the integral term is C(ξ − C⁻¹d) = Cξ − d: + |dᵢ| at the
    // payload range's worse end, as on the continuous set.
    let integral_bound = ok.filter(|_| integral).map(|p| {
        let lambda_max = task.bounds.mass_matrix_max_eigenvalue();
        let d = super::region::curvatures(gains, lambda_max, p.alpha);
        let bias = disturbance.map_or_else(
            || vec![0.0; gains.ki.len()],
            |dist| dist.largest_bias(gains.ki.len()),
        );
        super::region::pid_integral_bound(gains, lambda_max, p.alpha, p.level)
            .iter()
            .zip(&gains.ki)
            .zip(&d)
            .zip(&bias)
            .map(|(((v, c), d), b)| {
                let reach = if *d > 0.0 {
                    (2.0 * p.level / d).sqrt()
                } else {
                    f64::INFINITY
                };
                (v + c * p.period * reach + b).next_up()
            })
            .collect()
    });
    report.sampled_data = Some(SampledData {
        max_period: ok.map(|p| p.period),
        min_rate: ok.and_then(|p| crate::laws::report::least_certified_rate(p.period)),
        controller_period: task.controller_period,
        alpha: ok.map(|p| p.alpha),
        epsilon: ok.map(|p| p.epsilon),
        level: ok.map(|p| p.level),
        velocity_bound: ok.map(|p| p.velocity_bound),
        integral_bound,
        covers: COVERS,
        reason: point.as_ref().err().cloned(),
    });
    // The user's k₁, k₂ are taken on the sampled claim's set, which is not the
    // continuous certificate's: say which (cold review, finding 2).
    if let (Some(p), Some(d)) = (ok, disturbance.filter(|d| d.user_constants)) {
        let lambda_max = task.bounds.mass_matrix_max_eigenvalue();
        report.notes.push(format!(
            "sampled_data: the user's k₁ and k₂ of (21) (k₂ = {} 1/s; k₁ = {} N m/rad with gaintune's payload term) are taken to bound g on the sampled claim's set, W (29) at α = {:.6} at most W̄ = {} J, where ‖e‖ ≤ {} rad and ‖q̇‖ ≤ {} rad/s (‖p‖ ≤ {} N m s): the period rests on them there, not only on the continuous certificate's region",
            crate::format::num(d.k2),
            crate::format::num(d.k1),
            p.alpha,
            crate::format::num(p.level),
            crate::format::num(p.error_bound),
            crate::format::num(p.velocity_bound),
            crate::format::num(lambda_max * p.velocity_bound),
        ));
    }
    if let Some(period) = task.controller_period {
        report.push_condition(Condition::greater(
            "sampled.period_within_certified",
            "gaintune's sampled-data claim (laws::arimoto::sampled, issue #31): the certificate with a zero-order hold at the request's controller_rate",
            "max_period > 1/controller_rate: lhs the longest certified interval between updates (0 when none), rhs the request's",
            ok.map_or(0.0, |p| p.period),
            period,
        ));
        if let Err(reason) = &point {
            report.notes.push(format!(
                "not certified at controller_rate {} Hz: no sampled-data period is certified ({reason})",
                crate::format::num(1.0 / period)
            ));
        }
    }
}

/// What the claim reads: the gains, the bounds over D and the start.
#[derive(Debug, Clone, Copy)]
pub struct SampledInputs<'a> {
    /// The law's gains A = K_D, B = K_P, C = K_I (C ignored for the PD).
    pub gains: &'a GravityCompensatedGains,
    /// PID (true) or PD (false: C = 0, no integral state).
    pub integral: bool,
    /// λ̄ ≥ λ_max{M} over D, kg m².
    pub lambda_max: f64,
    /// λ_min ≤ λ_min{M} over D, kg m², > 0.
    pub lambda_min: f64,
    /// k_m ≥ ‖Σᵢxᵢ∂M/∂θᵢ‖/‖x‖ over D, kg m²/rad.
    pub k_m: f64,
    /// k_c ≥ ‖Cor(θ, x)x‖/‖x‖² over D, kg m².
    pub k_c: f64,
    /// k_g ≥ ‖∂g/∂θ‖ over D, N m/rad.
    pub k_g: f64,
    /// W₀ = ½e₀ᵀBe₀, J.
    pub start_level: f64,
    /// Per joint, the distance from q_d to D's nearer face, rad (None: D is every θ).
    pub near: Option<&'a [f64]>,
    /// f_M = maxᵢ F_v,i, N m s/rad: the plant's viscous friction, acting continuously
    /// (0 without). With friction `gains.kd` must be the loop's K_D + F_v
    /// ([`crate::laws::hold`], "Viscous friction on the plant").
    pub plant_damping: f64,
    /// The disturbance of (21) the loop is under (module doc, "Under a disturbance");
    /// `None`: exact gravity compensation. The PID only: with it the PD certifies
    /// nothing.
    pub disturbance: Option<SampledDisturbance<'a>>,
}

/// A disturbance f = d + g_r of Arimoto–Miyazaki (18)–(21) for the claim (module
/// doc, "Under a disturbance"): ‖g_r(θ, θ̇)‖ ≤ k₁‖e‖ + k₂λ̄‖θ̇‖ on the claim's set, and
/// the bias d at each case the start is checked at.
#[derive(Debug, Clone, Copy)]
pub struct SampledDisturbance<'a> {
    /// k₁ of (21), N m/rad: the user's plus gaintune's payload term |m − m̂|·L_γ.
    pub k1: f64,
    /// k₂ of (21), 1/s (on ‖p‖ = ‖Mθ̇‖ ≤ λ̄‖θ̇‖: k_v = k₂λ̄ with the claim's λ̄).
    pub k2: f64,
    /// The bias d = f(0, θ₀) at each end of the payload range (one without a range),
    /// N m per joint: d is affine in the payload and V(x(0)) convex in d, so the ends
    /// bound every payload between.
    pub biases: &'a [Vec<f64>],
    /// e₀ = q0 − q_d, rad per joint.
    pub start_error: &'a [f64],
}

/// A passing point of the claim: its free parameters and what they give.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampledPoint {
    /// The longest update interval h this point certifies, s.
    pub period: f64,
    /// α of W (29).
    pub alpha: f64,
    /// ε of V (S2) (0 for the PD).
    pub epsilon: f64,
    /// W̄ = W₀/(1 − κ), J: the level of W the state stays under.
    pub level: f64,
    /// v̄, rad/s: the bound of ‖θ̇‖ on the set.
    pub velocity_bound: f64,
    /// E = √(2W̄/minᵢdᵢ), rad: the bound of ‖e‖ on the set.
    pub error_bound: f64,
    /// ξ̄, rad s: the bound of ‖ξ‖ on the set (0 for the PD).
    pub integral_bound: f64,
    /// The least pivot of Q(h)'s LDLᵀ, relative to its largest diagonal entry (> 0).
    pub margin: f64,
}

fn max_entry(v: &[f64]) -> f64 {
    v.iter().copied().fold(f64::NEG_INFINITY, f64::max)
}

/// The figures at (α, ε) that do not depend on h.
#[derive(Debug, Clone, Copy)]
struct Fixed {
    alpha: f64,
    epsilon: f64,
    level: f64,
    velocity_bound: f64,
    error_bound: f64,
    integral_bound: f64,
    q0: M3,
    p: [[f64; 3]; 3],
    a_min: f64,
    a_max: f64,
    b_max: f64,
    c_max: f64,
    /// k₁ and k_v = k₂λ̄ of the disturbance (0 without).
    k1: f64,
    k_velocity: f64,
}

/// κ/ε of the claim at α: max(2λ̄/b_m, 2(a_M + αλ̄)²/(b_m·minᵢdᵢ)); None when some
/// dᵢ ≤ 0.
fn kappa_per_epsilon(inputs: &SampledInputs<'_>, alpha: f64) -> Option<f64> {
    let g = inputs.gains;
    let d_min = curvatures(inputs, alpha)?
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min);
    let b_min = min_entry(&g.kp);
    let a_max = max_entry(&g.kd);
    let lm = inputs.lambda_max;
    let k = (2.0 * lm / b_min).max(2.0 * (a_max + alpha * lm).powi(2) / (b_min * d_min));
    (k.is_finite() && k > 0.0).then_some(k)
}

/// dᵢ = bᵢ − cᵢ/α − α²λ̄ (the PD: bᵢ − α²λ̄), when every one is positive.
fn curvatures(inputs: &SampledInputs<'_>, alpha: f64) -> Option<Vec<f64>> {
    let g = inputs.gains;
    let mut d = Vec::with_capacity(g.kp.len());
    for i in 0..g.kp.len() {
        let beta = g.kp[i] - alpha * alpha * inputs.lambda_max;
        let c = if inputs.integral { g.ki[i] } else { 0.0 };
        let di = beta - c / alpha;
        if !(di > 0.0 && di.is_finite()) {
            return None;
        }
        d.push(di);
    }
    (!d.is_empty()).then_some(d)
}

fn fixed(inputs: &SampledInputs<'_>, alpha: f64, epsilon: f64) -> Option<Fixed> {
    let g = inputs.gains;
    let n = g.kp.len();
    let (lambda_max, lambda_min) = (inputs.lambda_max, inputs.lambda_min);
    let shapes = g.kd.len() == n && (!inputs.integral || g.ki.len() == n);
    let positive = |v: &[f64]| v.iter().all(|x| *x > 0.0 && x.is_finite());
    if !(shapes
        && alpha > 0.0
        && alpha.is_finite()
        && epsilon >= 0.0
        && epsilon.is_finite()
        && lambda_min > 0.0
        && lambda_max >= lambda_min
        && lambda_max.is_finite()
        && inputs.k_m >= 0.0
        && inputs.k_c >= 0.0
        && inputs.k_g >= 0.0
        && inputs.plant_damping >= 0.0
        && inputs.plant_damping.is_finite()
        && inputs.start_level >= 0.0
        && positive(&g.kp)
        && positive(&g.kd)
        && (!inputs.integral || positive(&g.ki)))
    {
        return None;
    }
    let epsilon = if inputs.integral { epsilon } else { 0.0 };
    let d = curvatures(inputs, alpha)?;
    let kappa = epsilon * kappa_per_epsilon(inputs, alpha)?;
    if !(kappa < 1.0) {
        return None;
    }
    // The disturbance's constants of (21) (0 without): k₁ and k_v = k₂λ̄.
    let (k1, k_velocity) = match inputs.disturbance {
        None => (0.0, 0.0),
        Some(dist) => {
            let kv = dist.k2 * lambda_max;
            if !(inputs.integral
                && dist.k1 >= 0.0
                && dist.k1.is_finite()
                && kv >= 0.0
                && kv.is_finite())
            {
                return None;
            }
            (dist.k1, kv)
        }
    };
    let level = start_value(inputs, alpha, epsilon)? / (1.0 - kappa);
    let d_min = min_entry(&d);
    let error_bound = (2.0 * level / d_min).sqrt();
    if let Some(near) = inputs.near {
        if near.len() != n {
            return None;
        }
        for (di, gi) in d.iter().zip(near) {
            if !((2.0 * level / di).sqrt() < *gi) {
                return None;
            }
        }
    }
    let spread = d
        .iter()
        .map(|di| 1.0 / lambda_min + alpha * alpha / di)
        .fold(0.0, f64::max);
    let velocity_bound = (2.0 * level * spread).sqrt();
    let integral_bound = if inputs.integral {
        let spread = (0..n)
            .map(|i| (g.kp[i] - alpha * alpha * lambda_max) / (alpha * g.ki[i] * d[i]))
            .fold(0.0, f64::max);
        (2.0 * level * spread).sqrt()
    } else {
        0.0
    };
    let (a_min, a_max) = (min_entry(&g.kd), max_entry(&g.kd));
    let b_max = max_entry(&g.kp);
    let (c_min, c_max) = if inputs.integral {
        (min_entry(&g.ki), max_entry(&g.ki))
    } else {
        (0.0, 0.0)
    };
    let damping = (0..n)
        .map(|i| alpha * g.kp[i] - if inputs.integral { g.ki[i] } else { 0.0 })
        .fold(f64::INFINITY, f64::min);
    let (sa_min, sa_max) = (a_min.sqrt(), a_max.sqrt());
    let vv = 1.0
        - (alpha * lambda_max
            + 0.5 * alpha * inputs.k_m * error_bound
            + 0.5 * epsilon * inputs.k_m * integral_bound)
            / a_min;
    let ve = -0.5 * (alpha * sa_max + epsilon * lambda_max / sa_min);
    let ee = damping - epsilon * a_max;
    let mut q0 = [[vv, ve, 0.0], [ve, ee, 0.0], [0.0, 0.0, epsilon * c_min]];
    // −(θ̇ + αe + εξ)ᵀg_r with ‖g_r‖ ≤ k₁‖e‖ + k_v‖θ̇‖, ‖θ̇‖ ≤ ζ_v/√a_m (module doc,
    // "Under a disturbance", (b')).
    if inputs.disturbance.is_some() {
        q0[0][0] -= k_velocity / a_min;
        q0[1][1] -= alpha * k1;
        let cross_ve = 0.5 * (k1 + alpha * k_velocity) / sa_min;
        q0[0][1] -= cross_ve;
        q0[1][0] -= cross_ve;
        let cross_xe = 0.5 * epsilon * k1;
        q0[2][1] -= cross_xe;
        q0[1][2] -= cross_xe;
        let cross_xv = 0.5 * epsilon * k_velocity / sa_min;
        q0[2][0] -= cross_xv;
        q0[0][2] -= cross_xv;
    }
    let p = [
        [1.0, alpha * sa_max, epsilon * sa_max],
        [1.0 / sa_min, alpha, epsilon],
        [
            epsilon * lambda_max / sa_min,
            c_max + epsilon * a_max,
            alpha * c_max + epsilon * b_max,
        ],
    ];
    let finite = q0
        .iter()
        .flatten()
        .chain(p.iter().flatten())
        .all(|v| v.is_finite())
        && velocity_bound.is_finite()
        && integral_bound.is_finite();
    finite.then_some(Fixed {
        alpha,
        epsilon,
        level,
        velocity_bound,
        error_bound,
        integral_bound,
        q0,
        p,
        a_min,
        a_max,
        b_max,
        c_max,
        k1,
        k_velocity,
    })
}

/// V(x(0)) at (α, ε) from rest at q0 with a zero integral: W₀ = ½e₀ᵀBe₀ under exact
/// compensation (ξ(0) = 0, U = 0); under a disturbance, the largest over the biases d
/// of W + εU at x(0) = (0, e₀, C⁻¹d) (module doc, "Under a disturbance", (a')), with
/// a rounding allowance since its terms can cancel. None when the inputs do not fit.
fn start_value(inputs: &SampledInputs<'_>, alpha: f64, epsilon: f64) -> Option<f64> {
    let Some(dist) = inputs.disturbance else {
        return Some(inputs.start_level);
    };
    let g = inputs.gains;
    let n = g.kp.len();
    if !(inputs.integral && dist.start_error.len() == n && !dist.biases.is_empty()) {
        return None;
    }
    let mut worst = f64::NEG_INFINITY;
    for bias in dist.biases {
        if bias.len() != n {
            return None;
        }
        let (mut sum, mut size) = (inputs.start_level, inputs.start_level.abs());
        let joints = g.kd.iter().zip(&g.kp).zip(&g.ki);
        for (((a, b), c), (e, d)) in joints.zip(dist.start_error.iter().zip(bias)) {
            let (a, b, c, e, d) = (*a, *b, *c, *e, *d);
            // W: e₀ᵀCξ₀ + ½αξ₀ᵀCξ₀; U: ξ₀ᵀA'e₀ + ½ξ₀ᵀBξ₀ (θ̇ = 0), ξ₀ = C⁻¹d. (W's part
            // is `disturbance::start_value`'s, written out term by term for the
            // rounding allowance's magnitudes.)
            for t in [
                e * d,
                0.5 * alpha * d * d / c,
                epsilon * d * a * e / c,
                0.5 * epsilon * b * d * d / (c * c),
            ] {
                sum += t;
                size += t.abs();
            }
        }
        // Every end counts: a NaN or an overflow at one must fail the claim, not
        // be passed over by max (cold review of the disturbed claim, finding 4).
        let value = sum + 1e-12 * size;
        if !value.is_finite() {
            return None;
        }
        worst = worst.max(value);
    }
    // V(x(0)) ≥ (1 − κ)W(x(0)) ≥ 0 (the claim's (a)).
    worst.is_finite().then_some(worst.max(0.0))
}

/// Q(h) of the claim at `f` ([`hold::decay_matrix`]: b_h = b_M, b_δ = k_g + b_M, the
/// held ĝ(θ_k) being the only gravity term of the hold's error).
fn decay_matrix(inputs: &SampledInputs<'_>, f: &Fixed, h: f64) -> Option<M3> {
    let bounds = hold::HoldBounds {
        lambda_min: inputs.lambda_min,
        a_min: f.a_min,
        a_max: f.a_max,
        k_c: inputs.k_c,
        velocity_bound: f.velocity_bound,
        k_g: inputs.k_g,
        held_position_gain: f.b_max,
        position_lipschitz: inputs.k_g + f.b_max,
        c_max: f.c_max,
        plant_damping: inputs.plant_damping,
        disturbance_position: f.k1,
        disturbance_velocity: f.k_velocity,
    };
    hold::decay_matrix(&f.q0, &f.p, &bounds, h)
}

/// The claim at (α, ε, h): the point when every hypothesis holds.
pub fn check(inputs: &SampledInputs<'_>, alpha: f64, epsilon: f64, h: f64) -> Option<SampledPoint> {
    if !(h > 0.0 && h.is_finite()) {
        return None;
    }
    let f = fixed(inputs, alpha, epsilon)?;
    let q = decay_matrix(inputs, &f, h)?;
    let margin = relative_pivot(&q, if inputs.integral { 3 } else { 2 });
    (margin > PIVOT_FLOOR && margin.is_finite()).then_some(SampledPoint {
        period: h,
        alpha: f.alpha,
        epsilon: f.epsilon,
        level: f.level,
        velocity_bound: f.velocity_bound,
        error_bound: f.error_bound,
        integral_bound: f.integral_bound,
        margin,
    })
}

/// The α grid: geometric on (10⁻⁴, 10) (nothing in the claim needs α < 1; Q₀'s
/// first entry needs α < a_m/λ̄).
const ALPHA_POINTS: usize = 24;
/// The ε grid: geometric from 10⁻⁸ to 0.9 times the ε at which κ = 1.
const EPSILON_POINTS: usize = 12;

/// The longest h at (α, ε) ([`hold::longest`]); None when not even 10⁻¹² s passes.
fn longest_at(inputs: &SampledInputs<'_>, alpha: f64, epsilon: f64) -> Option<SampledPoint> {
    hold::longest(|h| check(inputs, alpha, epsilon, h))
}

/// The longest period the claim certifies, over a fixed grid of α and ε refined
/// twice around the best point; None when no point passes. The h found can be the
/// series' range (‖N‖_∞h ≤ 1, [`hold::decay_matrix`]) rather than Q(h)'s
/// definiteness: in a cold review's 180 random cases, 44 stopped there (the claim
/// then still held a little above h: conservative, not wrong). Deterministic: the same
/// inputs give the same point on every machine (a fixed grid, no clock).
pub fn max_period(inputs: &SampledInputs<'_>) -> Option<SampledPoint> {
    let mut best: Option<SampledPoint> = None;
    let consider = |p: Option<SampledPoint>, best: &mut Option<SampledPoint>| {
        if let Some(p) = p
            && best.is_none_or(|b| p.period > b.period)
        {
            *best = Some(p);
        }
    };
    let epsilons = |alpha: f64| -> Vec<f64> {
        if !inputs.integral {
            return vec![0.0];
        }
        let Some(k) = kappa_per_epsilon(inputs, alpha) else {
            return Vec::new();
        };
        let top = 0.9 / k;
        (0..EPSILON_POINTS)
            .map(|j| top * 1e-8f64.powf(j as f64 / (EPSILON_POINTS - 1) as f64))
            .collect()
    };
    for i in 0..ALPHA_POINTS {
        let alpha = 1e-4f64 * 1e5f64.powf((i as f64 + 0.5) / ALPHA_POINTS as f64);
        for epsilon in epsilons(alpha) {
            consider(longest_at(inputs, alpha, epsilon), &mut best);
        }
    }
    for _ in 0..2 {
        let Some(b) = best else { break };
        for da in [-0.15, -0.07, 0.07, 0.15] {
            let alpha = b.alpha * (1.0 + da);
            if inputs.integral {
                for de in [0.5, 0.8, 1.0, 1.25, 2.0] {
                    consider(longest_at(inputs, alpha, b.epsilon * de), &mut best);
                }
            } else {
                consider(longest_at(inputs, alpha, 0.0), &mut best);
            }
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::laws::hold::test_support::{
        exact_limit, held_interval, next_interval, zoh_radius, zoh_radius_perturbed,
        zoh_radius_with_friction,
    };

    fn gains(kp: &[f64], kd: &[f64], ki: &[f64]) -> GravityCompensatedGains {
        GravityCompensatedGains {
            kp: kp.to_vec(),
            kd: kd.to_vec(),
            ki: ki.to_vec(),
        }
    }

    fn one_joint<'a>(g: &'a GravityCompensatedGains, m: f64, integral: bool) -> SampledInputs<'a> {
        SampledInputs {
            gains: g,
            integral,
            lambda_max: m,
            lambda_min: m,
            k_m: 0.0,
            k_c: 0.0,
            k_g: 0.0,
            start_level: 0.5 * g.kp[0] * 0.25,
            near: None,
            plant_damping: 0.0,
            disturbance: None,
        }
    }

    /// `base` under a disturbance of (21) with k₁, k_v (k₂ = k_v/λ̄), the biases at the
    /// payload range's ends and the start error.
    fn disturbed<'a>(
        base: SampledInputs<'a>,
        k1: f64,
        k_velocity: f64,
        biases: &'a [Vec<f64>],
        start_error: &'a [f64],
    ) -> SampledInputs<'a> {
        SampledInputs {
            disturbance: Some(SampledDisturbance {
                k1,
                k2: k_velocity / base.lambda_max,
                biases,
                start_error,
            }),
            ..base
        }
    }

    #[test]
    fn the_certified_period_of_one_joint_is_inside_its_exact_stability_limit() {
        // A falsification on the case with an exact answer: one joint, constant
        // inertia, no gravity or Coriolis terms. The exact ZOH loop at the certified
        // period must be stable (spectral radius < 1), and the exact limit, where the
        // radius crosses 1, must lie above it.
        for (m, a, b, c) in [
            (0.02, 1.4, 32.8, 9.0),
            (1.0, 20.0, 250.0, 60.0),
            (0.5, 3.0, 40.0, 2.0),
        ] {
            let g = gains(&[b], &[a], &[c]);
            let p = max_period(&one_joint(&g, m, true)).expect("a period is certified");
            let radius = zoh_radius(m, a, b, c, p.period);
            assert!(
                radius < 1.0,
                "m {m}: ρ = {radius} at the certified h = {}",
                p.period
            );
            let lo = exact_limit(m, a, b, c, p.period);
            assert!(
                lo > p.period,
                "the exact limit {lo} is above the certified {}",
                p.period
            );
            eprintln!(
                "m {m} a {a}: certified {:.3e} s, exact limit {lo:.3e} s, ratio {:.3e}",
                p.period,
                p.period / lo
            );
        }
    }

    #[test]
    fn with_viscous_friction_the_certified_period_is_inside_the_exact_limit_of_the_damped_loop() {
        // One joint, m θ̈ = u_k − fθ̇: the friction acts continuously, the controller's
        // a is held. The claim runs on the loop's a + f with f_M = f; the exact ZOH
        // loop at the certified period must be stable.
        for (m, a, b, c, f) in [(0.02, 1.4, 32.8, 9.0, 0.5), (1.0, 20.0, 250.0, 60.0, 30.0)] {
            let g = gains(&[b], &[a + f], &[c]);
            let inputs = SampledInputs {
                plant_damping: f,
                ..one_joint(&g, m, true)
            };
            let p = max_period(&inputs).expect("a period is certified");
            let radius = zoh_radius_with_friction(m, a, b, c, f, p.period);
            assert!(
                radius < 1.0,
                "m {m} f {f}: ρ = {radius} at h = {}",
                p.period
            );
            // Counting the friction as held damping (f_M = 0) would claim more than
            // the friction term of N allows: the period with f_M is strictly the
            // shorter (the exact limit cannot tell them apart, the claim being far
            // inside it: `hold::tests` checks the term itself).
            let held = max_period(&one_joint(&g, m, true)).expect("certified");
            assert!(p.period < held.period, "{} vs {}", p.period, held.period);
        }
    }

    #[test]
    fn under_a_linear_disturbance_the_certified_period_keeps_the_exact_loop_stable() {
        // One joint, m θ̈ = u_k − sθ − fθ̇ with |s| ≤ k₁ and |f| ≤ k_v = k₂λ̄ (a linear
        // g_r of (21), either sign, the destabilising one included): at the certified
        // period the exact ZOH loop is stable for every sign, and the claim's period
        // shrinks as k₁ grows towards K_P (the continuous loop needs b > k₁ there).
        let (m, a, b, c) = (1.0, 20.0, 250.0, 60.0);
        let g = gains(&[b], &[a], &[c]);
        let start = [0.5];
        let biases = vec![vec![3.0], vec![-2.0]];
        let mut last = f64::INFINITY;
        for (k1, kv) in [
            (0.0, 0.0),
            (10.0, 0.0),
            (10.0, 2.0),
            (30.0, 2.0),
            (50.0, 3.0),
        ] {
            let inputs = disturbed(one_joint(&g, m, true), k1, kv, &biases, &start);
            let p = max_period(&inputs).expect("a period is certified");
            eprintln!("k₁ {k1} k_v {kv}: h {:.3e}", p.period);
            for s in [-k1, 0.0, k1] {
                for f in [-kv, 0.0, kv] {
                    let radius = zoh_radius_perturbed(m, a, b, c, f, s, p.period);
                    assert!(
                        radius < 1.0,
                        "k₁ {k1} k_v {kv} s {s} f {f}: ρ = {radius} at h = {}",
                        p.period
                    );
                }
            }
            assert!(p.period < last, "k₁ {k1} k_v {kv}: {} ≥ {last}", p.period);
            last = p.period;
        }
        // A disturbance the continuous loop cannot bear (k₁ ≥ K_P: the spring beats
        // the position gain) gets no period.
        let inputs = disturbed(one_joint(&g, m, true), 260.0, 0.0, &biases, &start);
        assert_eq!(max_period(&inputs), None);
    }

    #[test]
    fn the_disturbance_terms_of_q0_bound_the_exact_derivative_pointwise() {
        // (b') alone, on one joint of constant inertia I under the continuous law at
        // the current state (δ = 0, w = 0) and the g_r of (21) that raises V the most,
        // g_r = −(k₁|e| + k_v|θ̇|)·sign(θ̇ + αe + εξ): V̇ = ∇V·ẋ, computed here from
        // V = W + εU, must be at most −ζᵀQ₀ζ at every state of a grid. Without the
        // disturbance's terms Q₀ is violated somewhere on the same grid (the test's
        // power: a cold review found the held-loop tests blind to these terms).
        let (inertia, a, b, c) = (0.4, 6.0, 80.0, 15.0);
        let (k1, kv) = (12.0, 1.5);
        let g = gains(&[b], &[a], &[c]);
        let start = [0.6];
        let biases = vec![vec![2.0], vec![-1.0]];
        let inputs = disturbed(one_joint(&g, inertia, true), k1, kv, &biases, &start);
        let p = max_period(&inputs).expect("a period");
        let (alpha, eps) = (p.alpha, p.epsilon);
        let q0 = fixed(&inputs, alpha, eps).expect("the point's figures").q0;
        let q0_exact = fixed(
            &SampledInputs {
                disturbance: None,
                ..inputs
            },
            alpha,
            eps,
        )
        .expect("figures")
        .q0;
        let form = |q: &M3, z: [f64; 3]| -> f64 {
            (0..3)
                .map(|i| (0..3).map(|j| z[i] * q[i][j] * z[j]).sum::<f64>())
                .sum()
        };
        let (mut worst, mut worst_exact) = (f64::NEG_INFINITY, f64::NEG_INFINITY);
        let axis = |k: usize, top: f64| top * (k as f64 / 6.0 - 1.0);
        for (i, j, k) in
            (0..=12).flat_map(|i| (0..=12).flat_map(move |j| (0..=12).map(move |k| (i, j, k))))
        {
            let (v, e, xi) = (axis(i, 3.0), axis(j, 0.5), axis(k, 0.2));
            let s = v + alpha * e + eps * xi;
            let g_r = -(k1 * e.abs() + kv * v.abs()) * s.signum();
            let acc = (-a * v - b * e - c * xi - g_r) / inertia;
            let dv = inertia * v + alpha * e * inertia + eps * xi * inertia;
            let de = alpha * inertia * v + b * e + c * xi + eps * xi * a;
            let dxi = c * e + alpha * c * xi + eps * (inertia * v + a * e + b * xi);
            let v_dot = dv * acc + de * v + dxi * e;
            let z = [a.sqrt() * v.abs(), e.abs(), xi.abs()];
            let scale = form(&q0, z).abs().max(1e-12);
            worst = worst.max((v_dot + form(&q0, z)) / scale);
            worst_exact = worst_exact.max((v_dot + form(&q0_exact, z)) / scale);
        }
        assert!(worst <= 1e-9, "V̇ exceeds −ζᵀQ₀ζ by {worst} of it");
        assert!(worst_exact > 1e-3, "without the terms: {worst_exact}");
    }

    /// A pendulum with a point payload m at length l, I(m) θ̈ = u_k − (m₀l_c + ml)g·sinθ
    /// − fθ̇ − b − g_u(θ, θ̇), under the PID with the compensation of the nominal
    /// payload m̂, held at the certified period and integrated here (RK4, 16 steps an
    /// interval; not the project's simulator) for the integral variant (i)–(iii), equal
    /// or jittered intervals. g_u = s·κ₁·sin(e) − κ_v·θ̇ is a user's disturbance of
    /// (21) that feeds energy in (its velocity part is anti-damping). Returns the
    /// largest V(t)/V(0) − 1 of V = W + εU (the claim's (S2) in ξ = η + C⁻¹d), the
    /// largest W(t)/W̄ and V(0)/W̄.
    #[allow(clippy::too_many_arguments)]
    fn held_disturbed_pendulum(
        (i0, m0lc, l, f): (f64, f64, f64, f64),
        (m, m_hat, bias, kappa1, kappa_v, sign): (f64, f64, f64, f64, f64, f64),
        g: &GravityCompensatedGains,
        (q_d, q0): (f64, f64),
        p: &SampledPoint,
        variant: u8,
        jitter: bool,
    ) -> (f64, f64, f64) {
        const G0: f64 = 9.81;
        let (a, b, c) = (g.kd[0], g.kp[0], g.ki[0]);
        let loop_a = a + f;
        let inertia = i0 + m * l * l;
        let grav = |q: f64, mass: f64| (m0lc + mass * l) * G0 * q.sin();
        let d = grav(q_d, m) - grav(q_d, m_hat) + bias;
        let (alpha, eps) = (p.alpha, p.epsilon);
        let w_u = |q: f64, v: f64, eta: f64| {
            let (e, xi) = (q - q_d, eta + d / c);
            let w = 0.5 * inertia * v * v
                + alpha * e * inertia * v
                + 0.5 * b * e * e
                + e * c * xi
                + 0.5 * alpha * c * xi * xi;
            (w, xi * inertia * v + xi * loop_a * e + 0.5 * b * xi * xi)
        };
        let mut x = (q0, 0.0, 0.0);
        let (w0, u0) = w_u(x.0, x.1, x.2);
        let start = w0 + eps * u0;
        let (mut rise, mut top) = (0.0f64, w0 / p.level);
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut t = 0.0;
        while t < 3.0 {
            let tau = next_interval(&mut seed, p.period, jitter);
            let (q, eta) = (x.0, x.2);
            let e_k = q - q_d;
            let held_integral = if variant == 3 { eta + tau * e_k } else { eta };
            let u = grav(q, m_hat) - a * x.1 - b * e_k - c * held_integral;
            let rhs = |q: f64, v: f64| {
                let e = q - q_d;
                let user = sign * kappa1 * e.sin() - kappa_v * v;
                let eta_rate = if variant == 1 { e } else { e_k };
                (
                    v,
                    (u - grav(q, m) - f * v - bias - user) / inertia,
                    eta_rate,
                )
            };
            held_interval(&mut x, tau, rhs, |q, v, eta| {
                let (w, uu) = w_u(q, v, eta);
                rise = rise.max((w + eps * uu) / start - 1.0);
                top = top.max(w / p.level);
            });
            t += tau;
        }
        (rise, top, start / p.level)
    }

    #[test]
    fn a_held_pendulum_under_a_payload_error_a_bias_and_k1_k2_keeps_v_non_increasing() {
        // The claim under a disturbance (module doc, "Under a disturbance"), on a
        // plant integrated here: a payload range [m_lo, m_hi] against the nominal m̂,
        // a bias, the user's κ₁ sin e and an anti-damping κ_v: V = W + εU never rises
        // and W stays under the reported W̄, at both ends of the range and between,
        // for every integral variant, with jitter, with and without friction.
        const G0: f64 = 9.81;
        let (i0, m0lc, l) = (0.3, 1.0, 0.5);
        let (m_lo, m_hi, m_hat) = (0.0, 1.0, 0.5);
        let g = gains(&[60.0], &[8.0], &[20.0]);
        for (q_d, q0, bias, kappa1, kappa_v, f) in [
            (0.8, -0.4, 0.8, 0.0, 0.0, 0.0),
            (0.8, -0.4, -0.5, 2.0, 0.3, 0.0),
            (-1.2, 0.5, 0.3, 1.0, 0.5, 1.5),
            (0.3, 0.35, 0.0, 3.0, 0.0, 0.0),
        ] {
            let loop_g = gains(&[60.0], &[8.0 + f], &[20.0]);
            let start = [q0 - q_d];
            let gamma = l * G0 * f64::sin(q_d);
            let biases = vec![
                vec![(m_lo - m_hat) * gamma + bias],
                vec![(m_hi - m_hat) * gamma + bias],
            ];
            let lambda_max = i0 + m_hi * l * l;
            let inputs = SampledInputs {
                gains: &loop_g,
                integral: true,
                lambda_max,
                lambda_min: i0 + m_lo * l * l,
                k_m: 0.0,
                k_c: 0.0,
                k_g: (m0lc + m_hi * l) * G0,
                start_level: 0.5 * 60.0 * start[0] * start[0],
                near: None,
                plant_damping: f,
                disturbance: Some(SampledDisturbance {
                    k1: (m_hi - m_hat).abs().max((m_lo - m_hat).abs()) * l * G0 + kappa1,
                    k2: kappa_v / lambda_max,
                    biases: &biases,
                    start_error: &start,
                }),
            };
            let p = max_period(&inputs).expect("a period");
            let kappa = p.epsilon * kappa_per_epsilon(&inputs, p.alpha).expect("κ");
            let mut worst_start = 0.0f64;
            for m in [m_lo, m_hat, m_hi, 0.8] {
                for sign in [1.0, -1.0] {
                    for variant in [1, 2, 3] {
                        for jitter in [false, true] {
                            let (rise, top, first) = held_disturbed_pendulum(
                                (i0, m0lc, l, f),
                                (m, m_hat, bias, kappa1, kappa_v, sign),
                                &g,
                                (q_d, q0),
                                &p,
                                variant,
                                jitter,
                            );
                            let case = format!(
                                "q_d {q_d} q0 {q0} b {bias} κ₁ {kappa1} κ_v {kappa_v} f {f} m {m} sign {sign} ({variant}) jitter {jitter}: h {:.3e}",
                                p.period
                            );
                            assert!(first <= 1.0, "{case}: V(0) = {first}·W̄");
                            worst_start = worst_start.max(first);
                            assert!(top <= 1.0, "{case}: W reached {top}·W̄");
                            assert!(rise <= 1e-9, "{case}: V rose by {rise} of V(0)");
                        }
                    }
                }
            }
            // The claim's V₀ is the plant's V(x(0)) at the range's worse end, which
            // the test computes on its own: W̄ = V₀/(1 − κ) exactly (a wrong sign
            // of d in V₀ moves it by percents).
            assert!(
                (worst_start - (1.0 - kappa)).abs() <= 1e-9,
                "V(0) at the worse end is {worst_start}·W̄, 1 − κ = {}",
                1.0 - kappa
            );
            // Without the disturbance's terms the same loop claims a longer period:
            // the claim pays for what it covers.
            let exact = max_period(&SampledInputs {
                disturbance: None,
                ..inputs
            })
            .expect("a period");
            assert!(
                exact.period > p.period || (bias == 0.0 && kappa1 == 0.0),
                "{} vs {}",
                exact.period,
                p.period
            );
        }
    }

    #[test]
    fn the_point_reported_passes_the_check_at_its_own_period_and_shorter_ones() {
        let g = gains(&[258.2, 32.8], &[20.96, 1.40], &[67.99, 9.01]);
        let inputs = SampledInputs {
            gains: &g,
            integral: true,
            lambda_max: 0.3652,
            lambda_min: 0.01061,
            k_m: 0.0294,
            k_c: 0.0208,
            k_g: 12.5,
            start_level: 0.5 * (258.2 * 0.25 + 32.8 * 0.25),
            near: None,
            plant_damping: 0.0,
            disturbance: None,
        };
        let p = max_period(&inputs).expect("certified");
        for h in [p.period, 0.5 * p.period, 1e-3 * p.period] {
            assert!(check(&inputs, p.alpha, p.epsilon, h).is_some(), "h = {h}");
        }
        assert!(check(&inputs, p.alpha, p.epsilon, 2.0 * p.period).is_none());
        // Same inputs, same answer (a fixed grid).
        assert_eq!(max_period(&inputs), Some(p));
    }

    #[test]
    fn non_finite_or_impossible_inputs_certify_nothing() {
        let g = gains(&[100.0], &[10.0], &[5.0]);
        let base = one_joint(&g, 1.0, true);
        for bad in [
            SampledInputs {
                lambda_min: 0.0,
                ..base
            },
            SampledInputs {
                lambda_min: f64::NAN,
                ..base
            },
            SampledInputs {
                k_c: f64::INFINITY,
                ..base
            },
            SampledInputs {
                start_level: f64::NAN,
                ..base
            },
        ] {
            assert_eq!(max_period(&bad), None);
        }
        let zero_ki = gains(&[100.0], &[10.0], &[0.0]);
        assert_eq!(max_period(&one_joint(&zero_ki, 1.0, true)), None);
        assert!(max_period(&one_joint(&zero_ki, 1.0, false)).is_some());
        // A box the set does not fit in: nothing.
        let near = [1e-6];
        assert_eq!(
            max_period(&SampledInputs {
                near: Some(&near),
                plant_damping: 0.0,
                disturbance: None,
                ..base
            }),
            None
        );
    }
}
