//! Rigid-body algorithms: closed-form 2R against the generic algorithms, and physical
//! identities on random chains (M symmetric positive definite, Ṁ − 2C skew-symmetric,
//! RNEA(ABA(τ)) = τ).

use gaintune::model::dynamics::{
    aba, coriolis_matrix, coriolis_times_velocity, gravity_torque, mass_matrix, rnea,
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
        prop::collection::vec(joint, 1..=7),
        prop::collection::vec(0.0f64..1.0, 7),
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
    random_chain().prop_flat_map(|m| {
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
    fn rnea_inverts_aba((model, (q, qd, tau)) in chain_and_state()) {
        let qdd = aba(&model, &q, &qd, &tau).expect("every joint moves mass");
        let back = rnea(&model, &q, &qd, qdd.as_slice());
        let tau = DVector::from_row_slice(&tau);
        prop_assert!((&back - &tau).abs().max() <= 1e-8 * (1.0 + tau.abs().max()), "{back} vs {tau}");
    }
}
