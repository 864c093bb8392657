//! gaintune and Pinocchio (C++, through pinbench.cpp) in one process, alternating
//! batches of 200 calls of each and keeping each side's fastest batch: on a machine
//! whose cores are shared with other work, both sides see the same load, so the
//! ratio holds where separate runs of the two benchmarks drift apart.
//!
//! Built and run by interleaved.sh (it copies this file into examples/ for the
//! build and removes it again); not part of the crate's targets.

use std::hint::black_box;
use std::time::Instant;

use gaintune::model::dynamics::{aba, mass_matrix, rnea};
use gaintune::model::urdf::model_from_urdf;
use nalgebra::Vector3;

unsafe extern "C" {
    fn pin_init();
    fn pin_rnea(n: i32) -> f64;
    fn pin_crba(n: i32) -> f64;
    fn pin_aba(n: i32) -> f64;
}

const BATCH: usize = 200;

fn per_call_ns(f: &mut dyn FnMut()) -> f64 {
    let t = Instant::now();
    f();
    t.elapsed().as_nanos() as f64 / BATCH as f64
}

fn main() {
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
    let rounds: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(3000);
    // SAFETY: pinbench.cpp's functions take and return plain values; pin_init runs
    // first and once.
    unsafe { pin_init() };
    let mut ours: [Box<dyn FnMut()>; 3] = [
        Box::new(|| {
            for _ in 0..BATCH {
                black_box(rnea(
                    black_box(&model),
                    black_box(&q),
                    black_box(&v),
                    black_box(&a),
                ));
            }
        }),
        Box::new(|| {
            for _ in 0..BATCH {
                black_box(mass_matrix(black_box(&model), black_box(&q)));
            }
        }),
        Box::new(|| {
            for _ in 0..BATCH {
                black_box(aba(
                    black_box(&model),
                    black_box(&q),
                    black_box(&v),
                    black_box(&tau),
                ));
            }
        }),
    ];
    let n = BATCH as i32;
    // SAFETY: as above.
    let mut theirs: [Box<dyn FnMut()>; 3] = [
        Box::new(|| {
            black_box(unsafe { pin_rnea(n) });
        }),
        Box::new(|| {
            black_box(unsafe { pin_crba(n) });
        }),
        Box::new(|| {
            black_box(unsafe { pin_aba(n) });
        }),
    ];
    for (k, name) in ["rnea", "crba", "aba"].iter().enumerate() {
        let (mut best_ours, mut best_theirs) = (f64::INFINITY, f64::INFINITY);
        for _ in 0..rounds {
            best_ours = best_ours.min(per_call_ns(&mut ours[k]));
            best_theirs = best_theirs.min(per_call_ns(&mut theirs[k]));
        }
        println!(
            "{name}: gaintune {best_ours:.0} ns, Pinocchio {best_theirs:.0} ns, ratio {:.2}",
            best_ours / best_theirs
        );
    }
}
