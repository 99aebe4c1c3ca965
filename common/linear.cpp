#include "common/linear.hpp"

#include <unsupported/Eigen/MatrixFunctions>

namespace qcar {

Eigen::MatrixXd matrix_exponential(const Eigen::MatrixXd& m) { return m.exp(); }

ZeroOrderHold zero_order_hold(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b, double h) {
  const Eigen::Index n = a.rows();
  const Eigen::Index m = b.cols();
  Eigen::MatrixXd block = Eigen::MatrixXd::Zero(n + m, n + m);
  block.topLeftCorner(n, n) = a * h;
  block.topRightCorner(n, m) = b * h;
  const Eigen::MatrixXd e = matrix_exponential(block);
  return {e.topLeftCorner(n, n), e.topRightCorner(n, m)};
}

DiscreteLinearSystem delay_line(Eigen::Index m, Eigen::Index n) {
  using Eigen::MatrixXd;
  if (n == 0) return {MatrixXd::Zero(0, 0), MatrixXd::Zero(0, m), MatrixXd::Zero(m, 0), MatrixXd::Identity(m, m)};
  DiscreteLinearSystem d{MatrixXd::Zero(m * n, m * n), MatrixXd::Zero(m * n, m), MatrixXd::Zero(m, m * n),
                         MatrixXd::Zero(m, m)};
  d.g.topRows(m) = MatrixXd::Identity(m, m);
  for (Eigen::Index i = 1; i < n; ++i) d.f.block(i * m, (i - 1) * m, m, m) = MatrixXd::Identity(m, m);
  d.h.rightCols(m) = MatrixXd::Identity(m, m);
  return d;
}

DiscreteLinearSystem series(const DiscreteLinearSystem& a, const DiscreteLinearSystem& b) {
  const Eigen::Index na = a.states(), nb = b.states();
  DiscreteLinearSystem s{Eigen::MatrixXd::Zero(na + nb, na + nb), Eigen::MatrixXd(na + nb, a.g.cols()),
                         Eigen::MatrixXd(b.h.rows(), na + nb), b.j * a.j};
  s.f.topLeftCorner(na, na) = a.f;
  s.f.bottomLeftCorner(nb, na) = b.g * a.h;
  s.f.bottomRightCorner(nb, nb) = b.f;
  s.g << a.g, b.g * a.j;
  s.h << b.j * a.h, b.h;
  return s;
}

}  // namespace qcar
