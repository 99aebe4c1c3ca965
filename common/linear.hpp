// Linear-algebra helpers shared by the plant, the controller and the
// stability analysis: matrix exponential, zero-order-hold discretisation
//   Phi = e^{A h},  Gamma = (int_0^h e^{A s} ds) B,
// and a discrete linear system  s' = F s + G u,  y = H s + J u, held sparse:
// delay lines are shift registers, so a system with 10^5 states has only a
// few times 10^5 non-zeros.
#pragma once

#include <Eigen/Dense>
#include <Eigen/SparseCore>

namespace qcar {

using Vector4 = Eigen::Matrix<double, 4, 1>;
using Matrix4 = Eigen::Matrix<double, 4, 4>;

Eigen::MatrixXd matrix_exponential(const Eigen::MatrixXd& m);

struct ZeroOrderHold {
  Eigen::MatrixXd phi;    // e^{A h}
  Eigen::MatrixXd gamma;  // int_0^h e^{A s} ds B
};

// Exact via the block exponential expm([[A, B], [0, 0]] h) = [[Phi, Gamma], [0, I]].
ZeroOrderHold zero_order_hold(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b, double h);

using SparseMatrix = Eigen::SparseMatrix<double>;

// s_{k+1} = F s_k + G u_k,  y_k = H s_k + J u_k.  A memoryless map has zero states.
struct DiscreteLinearSystem {
  SparseMatrix f, g, h, j;
  Eigen::Index states() const { return f.rows(); }
};

// A memoryless y = J u.
DiscreteLinearSystem memoryless(const Eigen::MatrixXd& j);

// y_k = u_{k-n} for `channels` inputs, zero before the first n steps.
DiscreteLinearSystem delay_line(Eigen::Index channels, Eigen::Index steps);

// [[A, B], [C, D]] of sparse blocks (rows of A and B agree, and so on).
SparseMatrix block_matrix(const SparseMatrix& a, const SparseMatrix& b, const SparseMatrix& c, const SparseMatrix& d);

// `second` fed by `first`: u -> first -> second -> y. States [first; second].
DiscreteLinearSystem series(const DiscreteLinearSystem& first, const DiscreteLinearSystem& second);

}  // namespace qcar
