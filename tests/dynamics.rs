//! Rigid-body algorithms: closed-form 2R against the generic algorithms, and physical
//! identities on random chains (M symmetric positive definite, Ṁ − 2C skew-symmetric,
//! RNEA(ABA(τ)) = τ).

use gaintune::model::dynamics::{
    aba, coriolis_matrix, coriolis_times_velocity, gravity_torque, mass_matrix,
    mass_matrix_generic, rnea,
};
use gaintune::model::presets::{AngleZero, Planar2r};
use gaintune::model::{Inertial, Joint, JointKind, Model, Placement};
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};
use proptest::prelude::*;

/// Spong & Vidyasagar's closed forms, as printed in Kasac Sec. 5 (horizontal zero);
/// the downward zero replaces cos by sin in g (reference notes, "Conventions").
fn closed_form(
    p: &Planar2r,
    q: [f64; 2],
    qd: [f64; 2],
) -> (DMatrix<f64>, DMatrix<f64>, DVector<f64>) {
    let (c2, s2) = (q[1].cos(), q[1].sin());
    let m11 = p.m1 * p.lc1 * p.lc1
        + p.m2 * (p.l1 * p.l1 + p.lc2 * p.lc2 + 2.0 * p.l1 * p.lc2 * c2)
        + p.i1
        + p.i2;
    let m12 = p.m2 * (p.lc2 * p.lc2 + p.l1 * p.lc2 * c2) + p.i2;
    let m22 = p.m2 * p.lc2 * p.lc2 + p.i2;
    let h = p.m2 * p.l1 * p.lc2 * s2;
    let c = DMatrix::from_row_slice(2, 2, &[-h * qd[1], -h * (qd[0] + qd[1]), h * qd[0], 0.0]);
    let (t1, t12) = match p.angle_zero {
        AngleZero::Horizontal => (q[0].cos(), (q[0] + q[1]).cos()),
        AngleZero::Down => (q[0].sin(), (q[0] + q[1]).sin()),
    };
    let g2 = p.m2 * p.lc2 * p.g * t12;
    let g1 = (p.m1 * p.lc1 + p.m2 * p.l1) * p.g * t1 + g2;
    (
        DMatrix::from_row_slice(2, 2, &[m11, m12, m12, m22]),
        c,
        DVector::from_vec(vec![g1, g2]),
    )
}

#[test]
fn closed_form_2r_matches_the_generic_algorithms_to_1e_12() {
    for p in [Planar2r::PELICAN, Planar2r::KASAC_2R] {
        let model = p.model("2r").unwrap();
        for k in 0..50 {
            let t = k as f64 * 0.37;
            let q = [1.3 * t.sin() + 0.2, 2.1 * (0.7 * t).cos()];
            let qd = [0.9 * (1.1 * t).cos(), -1.7 * (0.3 * t).sin()];
            let (m, c, g) = closed_form(&p, q, qd);
            let scale = 1.0 + m.abs().max();
            assert!(
                (mass_matrix(&model, &q) - &m).abs().max() < 1e-12 * scale,
                "M at {q:?}"
            );
            assert!(
                (gravity_torque(&model, &q) - &g).abs().max() < 1e-12 * (1.0 + g.abs().max()),
                "g at {q:?}"
            );
            // The printed C is also a Christoffel form (C₂₂ = 0, Ṁ − 2C skew), so the
            // matrices agree, not only C q̇.
            let cm = coriolis_matrix(&model, &q, &qd);
            assert!(
                (&cm - &c).abs().max() < 1e-12 * scale,
                "C at {q:?}: {cm} vs {c}"
            );
            let cv = coriolis_times_velocity(&model, &q, &qd);
            assert!((cv - &c * DVector::from_row_slice(&qd)).abs().max() < 1e-12 * scale);
        }
    }
}

#[test]
fn pelican_inertia_extremes_match_the_reference_notes() {
    // Reference notes: λ_max{M} = 0.36143, λ_min{M} = 0.01090, both at q₂ = 0.
    let model = Planar2r::PELICAN.model("pelican").unwrap();
    let eig = mass_matrix(&model, &[0.0, 0.0]).symmetric_eigenvalues();
    let (lo, hi) = (eig.min(), eig.max());
    assert!((hi - 0.36143).abs() < 5e-6, "{hi}");
    assert!((lo - 0.01090).abs() < 5e-6, "{lo}");
}

fn random_chain() -> impl Strategy<Value = Model> {
    random_chain_of(7)
}

/// Random trees of 1 to `max_len` joints (mostly chains), revolute and prismatic,
/// about arbitrary axes.
fn random_chain_of(max_len: usize) -> impl Strategy<Value = Model> {
    let joint = (
        prop::bool::weighted(0.8),
        prop::array::uniform3(-1.0f64..1.0),
        prop::array::uniform3(-0.5f64..0.5),
        prop::array::uniform3(-3.2f64..3.2),
        0.1f64..5.0,
        prop::array::uniform3(-0.3f64..0.3),
        prop::array::uniform3(0.01f64..0.5),
        prop::array::uniform3(-3.2f64..3.2),
    );
    (
        prop::collection::vec(joint, 1..=max_len),
        prop::collection::vec(0.0f64..1.0, max_len),
    )
        .prop_map(|(js, parent_pick)| {
            let joints = js
                .into_iter()
                .enumerate()
                .map(
                    |(i, (revolute, axis, xyz, rpy, mass, com, principal, inertia_rpy))| {
                        let axis = Vector3::from(axis) + Vector3::new(0.0, 0.0, 1e-3);
                        let r = nalgebra::Rotation3::from_euler_angles(
                            inertia_rpy[0],
                            inertia_rpy[1],
                            inertia_rpy[2],
                        );
                        let inertia = r.matrix()
                            * Matrix3::from_diagonal(&Vector3::from(principal))
                            * r.matrix().transpose();
                        // Mostly a chain; sometimes a branch (a tree).
                        let parent = if i == 0 {
                            None
                        } else if parent_pick[i] < 0.8 {
                            Some(i - 1)
                        } else {
                            Some(((parent_pick[i] * 10.0) as usize) % i)
                        };
                        Joint {
                            name: format!("j{i}"),
                            kind: if revolute {
                                JointKind::Revolute
                            } else {
                                JointKind::Prismatic
                            },
                            parent,
                            origin: Placement::from_xyz_rpy(xyz, rpy),
                            axis,
                            limits: None,
                            body: Inertial {
                                mass,
                                com: Vector3::from(com),
                                inertia: (inertia + inertia.transpose()) * 0.5,
                            },
                        }
                    },
                )
                .collect();
            Model::new("random", joints, Vector3::new(0.0, 0.0, -9.81)).unwrap()
        })
}

/// (q, q̇, q̈ or τ).
type State = (Vec<f64>, Vec<f64>, Vec<f64>);

fn state(n: usize) -> impl Strategy<Value = State> {
    (
        prop::collection::vec(-3.0f64..3.0, n),
        prop::collection::vec(-2.0f64..2.0, n),
        prop::collection::vec(-20.0f64..20.0, n),
    )
}

fn chain_and_state() -> impl Strategy<Value = (Model, State)> {
    states_of(random_chain())
}

fn states_of(models: impl Strategy<Value = Model>) -> impl Strategy<Value = (Model, State)> {
    models.prop_flat_map(|m| {
        let n = m.dof();
        (Just(m), state(n))
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn mass_matrix_is_symmetric_positive_definite((model, (q, _, _)) in chain_and_state()) {
        let m = mass_matrix(&model, &q);
        prop_assert!((&m - m.transpose()).abs().max() <= 1e-12 * (1.0 + m.abs().max()));
        let eig = m.symmetric_eigenvalues();
        prop_assert!(eig.min() > 0.0, "eigenvalues {eig}");
    }

    #[test]
    fn rnea_equals_m_qdd_plus_c_qd_plus_g((model, (q, qd, qdd)) in chain_and_state()) {
        let tau = rnea(&model, &q, &qd, &qdd);
        let m = mass_matrix(&model, &q);
        let c = coriolis_matrix(&model, &q, &qd);
        let rebuilt = &m * DVector::from_row_slice(&qdd) + &c * DVector::from_row_slice(&qd) + gravity_torque(&model, &q);
        prop_assert!((&tau - rebuilt).abs().max() <= 1e-9 * (1.0 + tau.abs().max()));
    }

    #[test]
    fn m_dot_minus_2c_is_skew_symmetric((model, (q, qd, _)) in chain_and_state()) {
        // Ṁ by central differences along q̇.
        let h = 1e-6;
        let qp: Vec<f64> = q.iter().zip(&qd).map(|(a, b)| a + h * b).collect();
        let qm: Vec<f64> = q.iter().zip(&qd).map(|(a, b)| a - h * b).collect();
        let m_dot = (mass_matrix(&model, &qp) - mass_matrix(&model, &qm)) / (2.0 * h);
        let s = &m_dot - coriolis_matrix(&model, &q, &qd) * 2.0;
        let scale = 1.0 + m_dot.abs().max();
        prop_assert!((&s + s.transpose()).abs().max() <= 1e-6 * scale, "S + Sᵀ = {}", &s + s.transpose());
    }

    #[test]
    fn composite_gravity_equals_rnea_gravity((model, (q, _, _)) in chain_and_state()) {
        // gravity_generic (composite bodies, used by the sound bounds) against RNEA.
        let g = gravity_torque(&model, &q);
        let composite = gaintune::model::dynamics::gravity_generic(&model, &q);
        for (a, b) in g.iter().zip(&composite) {
            prop_assert!((a - b).abs() <= 1e-10 * (1.0 + g.abs().max()), "{a} vs {b}");
        }
    }

    #[test]
    fn f64_crba_agrees_with_the_generic_crba((model, (q, _, _)) in states_of(random_chain_of(12))) {
        // mass_matrix is an f64 specialisation of mass_matrix_generic (which the
        // interval and dual bounds use); up to 12 joints covers its heap path too.
        let m = mass_matrix(&model, &q);
        let generic = mass_matrix_generic(&model, &q);
        prop_assert!(relative_gap(m.as_slice(), &generic) <= 1e-12);
    }

    #[test]
    fn aba_solves_m_qdd_equals_tau_minus_bias((model, (q, qd, tau)) in states_of(random_chain_of(12))) {
        prop_assert!(aba_gap(&model, &q, &qd, &tau) <= 1e-9);
    }

    #[test]
    fn rnea_inverts_aba((model, (q, qd, tau)) in chain_and_state()) {
        let qdd = aba(&model, &q, &qd, &tau).expect("every joint moves mass");
        let back = rnea(&model, &q, &qd, qdd.as_slice());
        let tau = DVector::from_row_slice(&tau);
        prop_assert!((&back - &tau).abs().max() <= 1e-8 * (1.0 + tau.abs().max()), "{back} vs {tau}");
    }
}

/// max |a − b| / max(1, max |b|).
fn relative_gap(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    let scale = b.iter().fold(1.0_f64, |m, x| m.max(x.abs()));
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
        / scale
}

/// ABA's q̈ against the solution of M q̈ = τ − (C q̇ + g), relative.
fn aba_gap(model: &Model, q: &[f64], qd: &[f64], tau: &[f64]) -> f64 {
    let qdd = aba(model, q, qd, tau).expect("every joint moves mass");
    let bias = rnea(model, q, qd, &vec![0.0; model.dof()]);
    let rhs = DVector::from_row_slice(tau) - bias;
    let solved = mass_matrix(model, q)
        .cholesky()
        .expect("M is positive definite")
        .solve(&rhs);
    relative_gap(qdd.as_slice(), solved.as_slice())
}

#[test]
fn f64_fast_paths_agree_with_the_generic_crba_on_arm6_ur5_and_panda() {
    // Panda to its left finger: 8 joints (7 revolute, 1 prismatic), the most whose
    // work the fast paths keep on the stack; longer trees (the heap path) are in the
    // property tests above.
    let fixtures = [
        (include_str!("fixtures/arm6.urdf"), None, 6),
        (include_str!("fixtures/ur5.urdf"), None, 6),
        (
            include_str!("fixtures/panda.urdf"),
            Some("panda_leftfinger"),
            8,
        ),
    ];
    // A small deterministic generator: states spread over ±3 rad (±0.04 m on the
    // prismatic fingers), velocities ±2, torques ±20.
    let mut seed = 0x9e37_79b9_7f4a_7c15_u64;
    let mut uniform = move |lo: f64, hi: f64| {
        seed = seed
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        lo + (hi - lo) * ((seed >> 11) as f64 / (1u64 << 53) as f64)
    };
    for (text, tip, dof) in fixtures {
        let model =
            gaintune::model::urdf::model_from_urdf(text, tip, Vector3::new(0.0, 0.0, -9.81))
                .expect("fixture URDF loads");
        assert_eq!(model.dof(), dof, "{}", model.name);
        for _ in 0..50 {
            let q: Vec<f64> = model
                .joints
                .iter()
                .map(|j| match j.kind {
                    JointKind::Revolute => uniform(-3.0, 3.0),
                    JointKind::Prismatic => uniform(0.0, 0.04),
                })
                .collect();
            let qd: Vec<f64> = q.iter().map(|_| uniform(-2.0, 2.0)).collect();
            let tau: Vec<f64> = q.iter().map(|_| uniform(-20.0, 20.0)).collect();
            let m = mass_matrix(&model, &q);
            let gap = relative_gap(m.as_slice(), &mass_matrix_generic(&model, &q));
            assert!(gap <= 1e-12, "{}: M(q) gap {gap:e} at {q:?}", model.name);
            let gap = aba_gap(&model, &q, &qd, &tau);
            assert!(gap <= 1e-10, "{}: ABA gap {gap:e} at {q:?}", model.name);
        }
    }
}
