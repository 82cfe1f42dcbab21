#include "hand/sim/cholmod_solver.h"

#include <cholmod.h>

#include <string>

#include "hand/core/error.h"

namespace hand::sim {

struct CholmodSolver::Impl {
  cholmod_common common{};
  cholmod_factor* L = nullptr;
  int n = -1;
  bool factorized = false;

  Impl() {
    cholmod_start(&common);
    common.supernodal = CHOLMOD_SUPERNODAL;
    // Quiet: "not positive definite" is a result factorize() reports, other failures throw
    // with CHOLMOD's status.
    common.print = 0;
    // The ordering with the least fill of AMD, METIS and CHOLMOD's nested dissection: the
    // analysis is done once per mesh and the factorization every Newton step. Measured on a
    // 38,574-tet hand (29,670 DOFs): AMD 5.95M nonzeros in L and 2.8 GFlop per factorization,
    // METIS 5.58M and 2.2 GFlop, nested dissection 5.55M and 2.3 GFlop (0.58 s against
    // AMD's 0.68-0.77 s, one thread).
    common.nmethods = 3;
    common.method[0].ordering = CHOLMOD_AMD;
    common.method[1].ordering = CHOLMOD_METIS;
    common.method[2].ordering = CHOLMOD_NESDIS;
    common.postorder = 1;
  }
  ~Impl() {
    if (L) cholmod_free_factor(&L, &common);
    cholmod_finish(&common);
  }

  // A view of Eigen's compressed upper triangle as a CHOLMOD symmetric matrix (no copy).
  static cholmod_sparse view(const Eigen::SparseMatrix<double>& A) {
    cholmod_sparse s{};
    s.nrow = static_cast<size_t>(A.rows());
    s.ncol = static_cast<size_t>(A.cols());
    s.nzmax = static_cast<size_t>(A.nonZeros());
    s.p = const_cast<int*>(A.outerIndexPtr());
    s.i = const_cast<int*>(A.innerIndexPtr());
    s.x = const_cast<double*>(A.valuePtr());
    s.stype = 1;
    s.itype = CHOLMOD_INT;
    s.xtype = CHOLMOD_REAL;
    s.dtype = CHOLMOD_DOUBLE;
    s.sorted = 1;
    s.packed = 1;
    return s;
  }
};

CholmodSolver::CholmodSolver() : impl_(std::make_unique<Impl>()) {}
CholmodSolver::~CholmodSolver() = default;

void CholmodSolver::analyze(const Eigen::SparseMatrix<double>& A) {
  if (A.rows() != A.cols() || !A.isCompressed())
    throw Error("cholmod: the matrix must be square and compressed");
  if (impl_->L) cholmod_free_factor(&impl_->L, &impl_->common);
  cholmod_sparse s = Impl::view(A);
  impl_->L = cholmod_analyze(&s, &impl_->common);
  if (!impl_->L)
    throw Error("cholmod: symbolic analysis failed (status " +
                std::to_string(impl_->common.status) + ")");
  impl_->n = static_cast<int>(A.rows());
  impl_->factorized = false;
}

bool CholmodSolver::factorize(const Eigen::SparseMatrix<double>& A) {
  if (!impl_->L || A.rows() != impl_->n || !A.isCompressed())
    throw Error("cholmod: factorize() without analyze() of a matrix of this size");
  cholmod_sparse s = Impl::view(A);
  impl_->factorized = false;
  const int ok = cholmod_factorize(&s, impl_->L, &impl_->common);
  if (!ok || impl_->common.status == CHOLMOD_NOT_POSDEF ||
      impl_->L->minor < impl_->L->n) {
    message_ = impl_->common.status == CHOLMOD_NOT_POSDEF || impl_->L->minor < impl_->L->n
                   ? "matrix not positive definite (column " + std::to_string(impl_->L->minor) +
                         " of " + std::to_string(impl_->n) + ")"
                   : "factorization failed (status " + std::to_string(impl_->common.status) + ")";
    return false;
  }
  message_.clear();
  impl_->factorized = true;
  return true;
}

void CholmodSolver::solve(const Eigen::VectorXd& b, Eigen::VectorXd& x) {
  if (!impl_->factorized || b.size() != impl_->n)
    throw Error("cholmod: solve() without a successful factorize() of this size");
  cholmod_dense B{};
  B.nrow = B.ncol = 0;
  B.nrow = static_cast<size_t>(b.size());
  B.ncol = 1;
  B.nzmax = B.nrow;
  B.d = B.nrow;
  B.x = const_cast<double*>(b.data());
  B.xtype = CHOLMOD_REAL;
  B.dtype = CHOLMOD_DOUBLE;
  cholmod_dense* X = cholmod_solve(CHOLMOD_A, impl_->L, &B, &impl_->common);
  if (!X)
    throw Error("cholmod: solve failed (status " + std::to_string(impl_->common.status) + ")");
  x = Eigen::Map<const Eigen::VectorXd>(static_cast<const double*>(X->x), b.size());
  cholmod_free_dense(&X, &impl_->common);
}

bool CholmodSolver::factorized() const { return impl_->factorized; }

long CholmodSolver::analyzed_size() const { return impl_->L ? static_cast<long>(impl_->L->n) : 0; }

double CholmodSolver::factor_nonzeros() const {
  return impl_->L ? impl_->common.lnz : 0.0;
}

}  // namespace hand::sim
