#pragma once
// Central-difference Jacobians for checking hand-written ones (fixed step, no randomness).

#include <Eigen/Core>

namespace slam::geometry::testing {

template <int M, int N, typename F>
Eigen::Matrix<double, M, N> numeric_jacobian(F f, double step = 1e-6) {
  Eigen::Matrix<double, M, N> J;
  for (int i = 0; i < N; ++i) {
    Eigen::Matrix<double, N, 1> d = Eigen::Matrix<double, N, 1>::Zero();
    d[i] = step;
    J.col(i) = (f(d) - f(-d)) / (2.0 * step);
  }
  return J;
}

}  // namespace slam::geometry::testing
