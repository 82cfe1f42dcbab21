#pragma once
// Sparse Cholesky of a symmetric matrix with CHOLMOD (supernodal): the symbolic analysis once
// per pattern, the numeric factorization per Newton iteration.
#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <memory>
#include <string>

namespace hand::sim {

/// Owns a CHOLMOD workspace and factor (CHOLMOD headers stay in lib/sim/cholmod_solver.cpp).
/// The matrices given are the upper triangle of a symmetric matrix (ElasticModel's Hessian),
/// compressed column-major.
class CholmodSolver {
 public:
  CholmodSolver();
  ~CholmodSolver();
  CholmodSolver(const CholmodSolver&) = delete;
  CholmodSolver& operator=(const CholmodSolver&) = delete;

  /// Fill-reducing ordering and symbolic factorization of A's pattern (supernodal).
  /// Throws hand::Error when A is not square or CHOLMOD fails (out of memory).
  void analyze(const Eigen::SparseMatrix<double>& A);

  /// Numeric factorization A = L L^T with the analyzed pattern. Returns false when A is not
  /// positive definite (message() says at which column); then solve() must not be called.
  /// Throws hand::Error without a prior analyze() or for another size.
  bool factorize(const Eigen::SparseMatrix<double>& A);

  /// x = A^-1 b with the last successful factorization.
  /// @param[in]  b  n right-hand side
  /// @param[out] x  n solution
  void solve(const Eigen::VectorXd& b, Eigen::VectorXd& x);

  /// Whether solve() may be called: the last factorize() succeeded.
  bool factorized() const;

  /// Why the last factorize() failed, empty after a success.
  const std::string& message() const { return message_; }
  /// The order of the analyzed matrix, 0 before analyze().
  long analyzed_size() const;
  /// Nonzeros of the factor L (after analyze()).
  double factor_nonzeros() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::string message_;
};

}  // namespace hand::sim
