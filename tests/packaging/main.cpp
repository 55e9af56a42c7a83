// SPDX-License-Identifier: MIT
#include <cmath>
#include <cstdio>
#include <nidmpc/nidmpc.hpp>

int main() {
  const nidmpc::TrackingProblem<> problem(nidmpc::RobotProfile::gritsbot(), {});
  nidmpc::CvodesSweep<nidmpc::TrackingProblem<>> sweep(problem);
  Eigen::Matrix<double, 1, 1> l;
  l << 0.1;
  const auto& r = sweep.evaluate(Eigen::Vector3d(0.4, 0.0, M_PI / 2), 0.0, l, 1.0);
  std::printf("dJ/dl = %.6f, dJ/ddt = %.6f\n", r.grad_p(0), r.grad_dt);
  // Golden values of the issue: -0.424798, -0.932008.
  return std::abs(r.grad_p(0) + 0.424798) < 1e-4 && std::abs(r.grad_dt + 0.932008) < 1e-4 ? 0 : 1;
}
