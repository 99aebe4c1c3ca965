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

}  // namespace qcar
