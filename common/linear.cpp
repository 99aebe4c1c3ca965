#include "common/linear.hpp"

#include <unsupported/Eigen/MatrixFunctions>
#include <vector>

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

DiscreteLinearSystem memoryless(const Eigen::MatrixXd& j) {
  return {SparseMatrix(0, 0), SparseMatrix(0, j.cols()), SparseMatrix(j.rows(), 0), j.sparseView(0.0, 0.0)};
}

DiscreteLinearSystem delay_line(Eigen::Index m, Eigen::Index n) {
  if (n == 0) return memoryless(Eigen::MatrixXd::Identity(m, m));
  DiscreteLinearSystem d{SparseMatrix(m * n, m * n), SparseMatrix(m * n, m), SparseMatrix(m, m * n),
                         SparseMatrix(m, m)};
  std::vector<Eigen::Triplet<double>> shift, in, out;
  for (Eigen::Index c = 0; c < m; ++c) {
    in.emplace_back(c, c, 1.0);
    out.emplace_back(c, (n - 1) * m + c, 1.0);
    for (Eigen::Index i = 1; i < n; ++i) shift.emplace_back(i * m + c, (i - 1) * m + c, 1.0);
  }
  d.f.setFromTriplets(shift.begin(), shift.end());
  d.g.setFromTriplets(in.begin(), in.end());
  d.h.setFromTriplets(out.begin(), out.end());
  return d;
}

namespace {

using Triplets = std::vector<Eigen::Triplet<double>>;

void add_block(Triplets& t, const SparseMatrix& m, Eigen::Index row, Eigen::Index col) {
  for (Eigen::Index k = 0; k < m.outerSize(); ++k)
    for (SparseMatrix::InnerIterator it(m, k); it; ++it) t.emplace_back(it.row() + row, it.col() + col, it.value());
}

// [top; bottom] and [left, right] of sparse blocks.
SparseMatrix stacked(const SparseMatrix& top, const SparseMatrix& bottom) {
  Triplets t;
  add_block(t, top, 0, 0);
  add_block(t, bottom, top.rows(), 0);
  SparseMatrix out(top.rows() + bottom.rows(), top.cols());
  out.setFromTriplets(t.begin(), t.end());
  return out;
}

SparseMatrix side_by_side(const SparseMatrix& left, const SparseMatrix& right) {
  Triplets t;
  add_block(t, left, 0, 0);
  add_block(t, right, 0, left.cols());
  SparseMatrix out(left.rows(), left.cols() + right.cols());
  out.setFromTriplets(t.begin(), t.end());
  return out;
}

}  // namespace

SparseMatrix block_matrix(const SparseMatrix& a, const SparseMatrix& b, const SparseMatrix& c, const SparseMatrix& d) {
  return stacked(side_by_side(a, b), side_by_side(c, d));
}

DiscreteLinearSystem series(const DiscreteLinearSystem& a, const DiscreteLinearSystem& b) {
  const Eigen::Index na = a.states(), nb = b.states();
  DiscreteLinearSystem s;
  s.f = block_matrix(a.f, SparseMatrix(na, nb), b.g * a.h, b.f);
  s.g = stacked(a.g, b.g * a.j);
  s.h = side_by_side(b.j * a.h, b.h);
  s.j = b.j * a.j;
  return s;
}

}  // namespace qcar
