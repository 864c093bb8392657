//! Prints Kasac et al.'s Sec. 5 table beside gaintune's tuned gains.
//!
//! Run: `cargo run --release --example paper_table`

use gaintune::{commands, contract};

fn main() {
    // Kasac Sec. 5: λ_M{M} = 1.33, k_c = 0.7, k_g = 75.46, s = ½tanh(2x), τ = 0.01;
    // q_d = (π/4, π/3) (the paper does not print it; see shared/reference/README.md).
    let cases = [(500.0, 0.0, 37.4, 921.4), (150.0, 350.0, 44.8, 367.1)];
    println!("Kasac et al., Sec. 5 — published vs gaintune (fixed point of (54)–(55))");
    println!("as_printed: the paper's m̄ = λ_M + k_c s_M, k₁ = K_P − k_g (reproduces its table);");
    println!(
        "sufficient: m̄ = λ_M + √n k_c s_M, k₁ = K_P − √n k_g (what certificates use; tune's default)"
    );
    println!(
        "{:>10} {:>6} {:>6} | {:>8} {:>10} | {:>10} {:>10} | {:>7} {:>7} | {:>9} | certified",
        "formulas", "K_P", "K̄_P", "K_D pub", "K_I pub", "K_D", "K_I", "ΔK_D %", "ΔK_I %", "Î (49)"
    );
    for ((kp, kp_bar, kd_pub, ki_pub), formulas) in cases
        .iter()
        .flat_map(|c| ["as_printed", "sufficient"].map(|f| (*c, f)))
    {
        let request = format!(
            r#"{{"robot": {{"bounds": {{"dof": 2, "lambda_max": 1.33, "k_c": 0.7, "k_g": 75.46}}}},
                "controller": {{"kp": {kp}, "kp_bar": {kp_bar}, "sigma_p": 0.5, "s_max": 0.5}},
                "q_d": [{}, {}], "tau": 0.01, "optimizer": {{"formulas": "{formulas}"}}}}"#,
            std::f64::consts::FRAC_PI_4,
            std::f64::consts::FRAC_PI_3
        );
        let response = contract::parse_request(&request)
            .and_then(|raw| contract::tune_problem(&raw))
            .map(|problem| commands::tune(&problem));
        match response {
            Ok(r) => {
                let (kd, ki) = match (&r.gains.kd, &r.gains.ki) {
                    (Some(kd), Some(ki)) => (kd[0], ki[0]),
                    _ => (f64::NAN, f64::NAN),
                };
                println!(
                    "{formulas:>10} {kp:>6} {kp_bar:>6} | {kd_pub:>8.1} {ki_pub:>10.1} | {kd:>10.4} {ki:>10.4} | {:>7.3} {:>7.3} | {:>9.6} | {}",
                    100.0 * (kd - kd_pub) / kd_pub,
                    100.0 * (ki - ki_pub) / ki_pub,
                    r.performance_estimate.unwrap_or(f64::NAN),
                    r.certified
                );
            }
            Err(e) => eprintln!("invalid request: {e}"),
        }
    }
}
