// Pinocchio's C++ RNEA, CRBA and ABA on tests/fixtures/arm6.urdf at the state of
// benches/dynamics.rs, in ns per call (best of 5 runs of 1e6 calls). Build and run
// with ./run.sh (needs `pip install pin` and Debian's libeigen3-dev).
#include <chrono>
#include <cstdio>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody.hpp>

template <class F> double best_ns(F f) {
  double best = 1e300;
  const int n = 1000000;
  for (int r = 0; r < 5; ++r) {
    auto t0 = std::chrono::steady_clock::now();
    for (int i = 0; i < n; ++i) f();
    auto t1 = std::chrono::steady_clock::now();
    best = std::min(best, std::chrono::duration<double, std::nano>(t1 - t0).count() / n);
  }
  return best;
}

int main() {
  pinocchio::Model model;
  // The pip package's URDF parser headers do not compile here, so emit_model.py
  // (Pinocchio's Python parser) writes the model as C++ statements, included here.
#include "/tmp/arm6_model.inc"
  pinocchio::Data data(model);
  Eigen::VectorXd q(6), v(6), a(6), tau(6);
  q << 0.3, -0.7, 1.1, 0.4, -0.9, 0.2;
  v << 0.5, -0.2, 0.8, -1.0, 0.3, 0.6;
  a << 1.0, 0.5, -0.5, 0.2, -0.3, 0.9;
  tau << 10.0, -5.0, 3.0, 1.0, -0.5, 0.2;
  double sink = 0;
  double t_rnea = best_ns([&] { sink += pinocchio::rnea(model, data, q, v, a)[0]; });
  double t_crba = best_ns([&] { sink += pinocchio::crba(model, data, q)(0, 0); });
  double t_aba = best_ns([&] { sink += pinocchio::aba(model, data, q, v, tau)[0]; });
  std::printf("rnea %.0f ns\ncrba %.0f ns\naba %.0f ns\n(sink %g)\n", t_rnea, t_crba, t_aba, sink);
}
