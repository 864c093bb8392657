//! RNEA, CRBA and ABA on the 6-DOF fixture arm (tests/fixtures/arm6.urdf), and one
//! sound-bound box evaluation, in ns per call. Pinocchio's figures on the same URDF
//! come from benches/pinocchio_dynamics.py (see BENCHMARKS.md).
//!
//! Run: `cargo bench --bench dynamics`

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use gaintune::model::dynamics::{aba, mass_matrix, rnea};
use gaintune::model::urdf::model_from_urdf;
use nalgebra::Vector3;

fn bench(c: &mut Criterion) {
    let model = model_from_urdf(
        include_str!("../tests/fixtures/arm6.urdf"),
        None,
        Vector3::new(0.0, 0.0, -9.81),
    )
    .expect("fixture URDF");
    let q = [0.3, -0.7, 1.1, 0.4, -0.9, 0.2];
    let v = [0.5, -0.2, 0.8, -1.0, 0.3, 0.6];
    let a = [1.0, 0.5, -0.5, 0.2, -0.3, 0.9];
    let tau = [10.0, -5.0, 3.0, 1.0, -0.5, 0.2];
    c.bench_function("dynamics/arm6/rnea", |b| {
        b.iter(|| {
            rnea(
                black_box(&model),
                black_box(&q),
                black_box(&v),
                black_box(&a),
            )
        })
    });
    c.bench_function("dynamics/arm6/crba", |b| {
        b.iter(|| mass_matrix(black_box(&model), black_box(&q)))
    });
    c.bench_function("dynamics/arm6/aba", |b| {
        b.iter(|| {
            aba(
                black_box(&model),
                black_box(&q),
                black_box(&v),
                black_box(&tau),
            )
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
