// Pinocchio's RNEA, CRBA and ABA on tests/fixtures/arm6.urdf at the state of
// benches/dynamics.rs, as a shared library for interleaved.rs (see interleaved.sh):
// each pin_* function runs n calls and returns a sink.
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody.hpp>

static pinocchio::Model * M;
static pinocchio::Data * D;
static Eigen::VectorXd q(6), v(6), a(6), tau(6);

extern "C" void pin_init() {
  M = new pinocchio::Model();
  pinocchio::Model & model = *M;
#include "/tmp/arm6_model.inc"
  D = new pinocchio::Data(model);
  q << 0.3, -0.7, 1.1, 0.4, -0.9, 0.2;
  v << 0.5, -0.2, 0.8, -1.0, 0.3, 0.6;
  a << 1.0, 0.5, -0.5, 0.2, -0.3, 0.9;
  tau << 10.0, -5.0, 3.0, 1.0, -0.5, 0.2;
}
extern "C" double pin_rnea(int n) {
  double s = 0;
  for (int i = 0; i < n; ++i) s += pinocchio::rnea(*M, *D, q, v, a)[0];
  return s;
}
extern "C" double pin_crba(int n) {
  double s = 0;
  for (int i = 0; i < n; ++i) s += pinocchio::crba(*M, *D, q)(0, 0);
  return s;
}
extern "C" double pin_aba(int n) {
  double s = 0;
  for (int i = 0; i < n; ++i) s += pinocchio::aba(*M, *D, q, v, tau)[0];
  return s;
}
