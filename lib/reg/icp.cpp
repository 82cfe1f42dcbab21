#include "hand/reg/icp.h"

#include <flann/flann.hpp>

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "hand/core/error.h"
#include "hand/core/progress.h"
#include "hand/io/mesh_io.h"

namespace hand::reg {

const char* status_name(IcpStatus status) {
  switch (status) {
    case IcpStatus::Converged: return "converged";
    case IcpStatus::MaxIterations: return "max_iterations";
    case IcpStatus::TooFewPairs: return "too_few_pairs";
  }
  return "unknown";
}

struct IcpTarget::Impl {
  Eigen::MatrixXd V, N;
  std::vector<double> rows;  // row-major copy of V that the FLANN index points into
  std::unique_ptr<flann::KDTreeSingleIndex<flann::L2_Simple<double>>> index;

  // The k nearest vertices (k = 1 or 2) of the listed rows of P, exact, row-major results.
  void search(const Eigen::MatrixXd& P, const std::vector<int>* rows, int k,
              std::vector<int>& idx, std::vector<double>& d2) const {
    const std::size_t n = rows ? rows->size() : static_cast<std::size_t>(P.rows());
    std::vector<double> q(3 * n);
    for (std::size_t i = 0; i < n; ++i) {
      const Eigen::Index r = rows ? (*rows)[i] : static_cast<Eigen::Index>(i);
      for (int c = 0; c < 3; ++c) q[3 * i + c] = P(r, c);
    }
    idx.assign(k * n, -1);
    d2.assign(k * n, std::numeric_limits<double>::infinity());
    if (n == 0) return;
    flann::Matrix<double> qm(q.data(), n, 3);
    flann::Matrix<int> im(idx.data(), n, k);
    flann::Matrix<double> dm(d2.data(), n, k);
    flann::SearchParams sp;
    sp.eps = 0;
    sp.sorted = true;
    sp.cores = 1;
    index->knnSearch(qm, im, dm, k, sp);
  }
};

IcpTarget::IcpTarget(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F) : impl_(new Impl) {
  io::validate_mesh(V, F, "ICP target");
  if (F.rows() == 0 || V.rows() == 0) throw Error("ICP target: no faces");
  impl_->V = V;
  impl_->N = Eigen::MatrixXd::Zero(V.rows(), 3);
  for (int f = 0; f < F.rows(); ++f) {
    const Eigen::Vector3d a = V.row(F(f, 0)), b = V.row(F(f, 1)), c = V.row(F(f, 2));
    const Eigen::RowVector3d n = (b - a).cross(c - a).transpose();  // twice the area
    for (int k = 0; k < 3; ++k) impl_->N.row(F(f, k)) += n;
  }
  for (int i = 0; i < V.rows(); ++i) {
    const double l = impl_->N.row(i).norm();
    if (l > 0) impl_->N.row(i) /= l;
  }
  impl_->rows.resize(3 * V.rows());
  for (int i = 0; i < V.rows(); ++i)
    for (int k = 0; k < 3; ++k) impl_->rows[3 * i + k] = V(i, k);
  flann::Matrix<double> data(impl_->rows.data(), V.rows(), 3);
  impl_->index.reset(new flann::KDTreeSingleIndex<flann::L2_Simple<double>>(
      data, flann::KDTreeSingleIndexParams(10)));
  impl_->index->buildIndex();
}

IcpTarget::~IcpTarget() = default;
IcpTarget::IcpTarget(IcpTarget&&) noexcept = default;
IcpTarget& IcpTarget::operator=(IcpTarget&&) noexcept = default;

const Eigen::MatrixXd& IcpTarget::vertices() const { return impl_->V; }
const Eigen::MatrixXd& IcpTarget::normals() const { return impl_->N; }

void IcpTarget::nearest(const Eigen::MatrixXd& P, Eigen::VectorXi& I, Eigen::VectorXd& D) const {
  std::vector<int> idx;
  std::vector<double> d2;
  impl_->search(P, nullptr, 1, idx, d2);
  I.resize(P.rows());
  D.resize(P.rows());
  for (Eigen::Index i = 0; i < P.rows(); ++i) {
    I(i) = idx[i];
    D(i) = std::sqrt(std::max(0.0, d2[i]));
  }
}

void IcpTarget::nearest_with_margin(const Eigen::MatrixXd& P, const std::vector<int>& rows,
                                    Eigen::VectorXi& I, Eigen::VectorXd& D,
                                    Eigen::VectorXd& margin) const {
  const int k = impl_->V.rows() > 1 ? 2 : 1;
  std::vector<int> idx;
  std::vector<double> d2;
  impl_->search(P, &rows, k, idx, d2);
  I.conservativeResize(P.rows());
  D.conservativeResize(P.rows());
  margin.conservativeResize(P.rows());
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const int r = rows[i];
    I(r) = idx[k * i];
    D(r) = std::sqrt(std::max(0.0, d2[k * i]));
    margin(r) = k == 2 ? 0.5 * (std::sqrt(std::max(0.0, d2[k * i + 1])) - D(r))
                       : std::numeric_limits<double>::infinity();
  }
}

namespace {

// Inlier mask from the pair distances.
int select_inliers(const Eigen::VectorXd& D, const IcpOptions& o, std::vector<char>& keep) {
  const int n = static_cast<int>(D.size());
  keep.assign(n, 0);
  std::vector<double> d;
  d.reserve(n);
  for (int i = 0; i < n; ++i)
    if (D(i) <= o.max_distance_mm) d.push_back(D(i));
  if (d.empty()) return 0;
  double limit = o.max_distance_mm;
  if (o.trim == IcpTrim::Fraction && o.trim_fraction < 1) {
    const std::size_t k = std::max<std::size_t>(
        1, static_cast<std::size_t>(std::ceil(o.trim_fraction * static_cast<double>(n))));
    if (k < d.size()) {
      std::nth_element(d.begin(), d.begin() + (k - 1), d.end());
      limit = std::min(limit, d[k - 1]);
    }
  } else if (o.trim == IcpTrim::Mad) {
    const std::size_t m = d.size() / 2;
    std::nth_element(d.begin(), d.begin() + m, d.end());
    const double med = d[m];
    for (double& x : d) x = std::abs(x - med);
    std::nth_element(d.begin(), d.begin() + m, d.end());
    limit = std::min(limit, med + o.mad_k * 1.4826 * d[m]);
  }
  int count = 0;
  for (int i = 0; i < n; ++i)
    if (D(i) <= limit) {
      keep[i] = 1;
      ++count;
    }
  return count;
}

// ICP on one set of source points (icp() runs it on a subsample first, then on all).
Eigen::Isometry3d icp_points(const Eigen::MatrixXd& S, const IcpTarget& target,
                             const Eigen::Isometry3d& initial, const IcpOptions& o,
                             IcpSummary* summary) {
  Timer timer;
  const Eigen::MatrixXd& TV = target.vertices();
  const Eigen::MatrixXd& TN = target.normals();
  const int n = static_cast<int>(S.rows());
  const int min_pairs = std::max(o.min_pairs, 6);

  Eigen::Isometry3d T = initial;
  IcpSummary sum;
  Eigen::MatrixXd P;
  Eigen::VectorXi I;
  Eigen::VectorXd D;
  std::vector<char> keep;
  double prev_rms = -1;
  // Pairing is exact but incremental: a point that has moved less than its margin since its
  // last search (half the gap to its second-nearest vertex) keeps its nearest vertex, and
  // only the others are searched again (late iterations move the points by microns).
  Eigen::MatrixXd Pq;       // each point where it was last searched
  Eigen::VectorXd margin;   // and its margin then
  std::vector<int> stale;
  // Moves the source, pairs and trims; returns the inlier count and sets rms.
  auto evaluate = [&](double& rms) {
    P = (S * T.linear().transpose()).rowwise() + T.translation().transpose();
    stale.clear();
    if (Pq.rows() != n) {
      Pq = P;
      for (int i = 0; i < n; ++i) stale.push_back(i);
    } else {
      for (int i = 0; i < n; ++i) {
        if ((P.row(i) - Pq.row(i)).squaredNorm() < margin(i) * margin(i)) {
          D(i) = (P.row(i) - TV.row(I(i))).norm();
        } else {
          stale.push_back(i);
          Pq.row(i) = P.row(i);
        }
      }
    }
    target.nearest_with_margin(P, stale, I, D, margin);
    const int m = select_inliers(D, o, keep);
    double ss = 0;
    for (int i = 0; i < n; ++i)
      if (keep[i]) {
        const double r = TN.row(I(i)).dot(P.row(i) - TV.row(I(i)));
        ss += r * r;
      }
    rms = m > 0 ? std::sqrt(ss / m) : 0;
    return m;
  };

  double rms = 0;
  int m = evaluate(rms);
  sum.status = IcpStatus::MaxIterations;
  // Stagnation: pairing with the nearest target *vertex* makes the trimmed RMS jump in its
  // last digits as pairs switch, so near the optimum the relative change can stay above the
  // tolerance for ever. No improvement of the best RMS by the tolerance in kStall iterations
  // counts as converged.
  constexpr int kStall = 5;
  double best_rms = rms;
  int stall = 0;
  for (int it = 0; it < o.max_iterations; ++it) {
    if (m < min_pairs) {
      sum.status = IcpStatus::TooFewPairs;
      sum.message = std::to_string(m) + " of " + std::to_string(n) + " source points within " +
                    std::to_string(o.max_distance_mm) + " mm of the target (need " +
                    std::to_string(min_pairs) + "): no overlap";
      break;
    }
    // 1e-8 mm is zero for a hand: below it the relative change is rounding noise.
    if (rms < 1e-8 || (prev_rms >= 0 && std::abs(prev_rms - rms) <= o.tolerance * prev_rms) ||
        stall >= kStall) {
      sum.status = IcpStatus::Converged;
      break;
    }
    // Normal equations about the inlier centroid (better conditioned than about the origin).
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    for (int i = 0; i < n; ++i)
      if (keep[i]) c += P.row(i).transpose();
    c /= m;
    Eigen::Matrix<double, 6, 6> A = Eigen::Matrix<double, 6, 6>::Zero();
    Eigen::Matrix<double, 6, 1> b = Eigen::Matrix<double, 6, 1>::Zero();
    for (int i = 0; i < n; ++i) {
      if (!keep[i]) continue;
      const Eigen::Vector3d p = P.row(i).transpose() - c, nn = TN.row(I(i)).transpose();
      const double r = nn.dot(P.row(i).transpose() - TV.row(I(i)).transpose());
      Eigen::Matrix<double, 6, 1> J;
      J << p.cross(nn), nn;
      A.noalias() += J * J.transpose();  // fixed-size outer product: faster than rankUpdate here
      b -= J * r;
    }
    const double damping = 1e-12 * std::max(A.trace(), 1e-30);
    A.diagonal().array() += damping;
    const Eigen::Matrix<double, 6, 1> x = A.ldlt().solve(b);
    const Eigen::Vector3d w = x.head<3>(), t = x.tail<3>();
    Eigen::Isometry3d step = Eigen::Isometry3d::Identity();
    const double angle = w.norm();
    if (angle > 0) step.linear() = Eigen::AngleAxisd(angle, w / angle).toRotationMatrix();
    // Rotation about c, then t.
    step.translation() = c - step.linear() * c + t;
    T = step * T;
    // Keep R orthonormal over many updates.
    Eigen::Quaterniond q(T.linear());
    T.linear() = q.normalized().toRotationMatrix();
    prev_rms = rms;
    m = evaluate(rms);
    sum.iterations = it + 1;
    if (rms < best_rms * (1 - o.tolerance)) {
      best_rms = rms;
      stall = 0;
    } else {
      ++stall;
    }
    if (angle < 1e-12 && t.norm() < 1e-12) {
      sum.status = IcpStatus::Converged;
      break;
    }
  }
  if (sum.status == IcpStatus::MaxIterations && o.max_iterations > 0 && m >= min_pairs &&
      prev_rms >= 0 && std::abs(prev_rms - rms) <= o.tolerance * prev_rms)
    sum.status = IcpStatus::Converged;
  if (sum.status == IcpStatus::MaxIterations && sum.message.empty())
    sum.message = "no convergence in " + std::to_string(o.max_iterations) + " iterations";
  if (m < min_pairs && sum.status != IcpStatus::TooFewPairs) {
    sum.status = IcpStatus::TooFewPairs;
    sum.message = std::to_string(m) + " inlier pairs left: no overlap";
  }
  sum.rms_mm = rms;
  sum.inlier_fraction = n > 0 ? static_cast<double>(m) / n : 0;
  sum.seconds = timer.seconds();
  if (summary) *summary = sum;
  return T;
}

}  // namespace

Eigen::Isometry3d icp(const Eigen::MatrixXd& S, const IcpTarget& target,
                      const Eigen::Isometry3d& initial, const IcpOptions& o,
                      IcpSummary* summary) {
  Timer timer;
  if (S.cols() != 3) throw Error("ICP: source points must be #S by 3");
  if (!S.allFinite()) throw Error("ICP: non-finite source points");
  if (o.max_iterations < 0 || !(o.tolerance >= 0) || !(o.trim_fraction > 0 && o.trim_fraction <= 1) ||
      !(o.max_distance_mm > 0) || !(o.mad_k > 0) || o.coarse_points < 0)
    throw Error("ICP: invalid options (max_iterations >= 0, tolerance >= 0, trim_fraction in (0, 1], "
                "max_distance_mm > 0, mad_k > 0, coarse_points >= 0)");
  IcpSummary fine;
  Eigen::Isometry3d start = initial;
  IcpOptions fine_options = o;
  int coarse_iterations = 0;
  if (o.coarse_points > 0 && o.max_iterations > 0 && S.rows() > 2 * static_cast<Eigen::Index>(o.coarse_points)) {
    const Eigen::Index step = (S.rows() + o.coarse_points - 1) / o.coarse_points;
    Eigen::MatrixXd sub((S.rows() + step - 1) / step, 3);
    for (Eigen::Index i = 0, k = 0; i < S.rows(); i += step, ++k) sub.row(k) = S.row(i);
    IcpSummary coarse;
    const Eigen::Isometry3d T = icp_points(sub, target, initial, o, &coarse);
    // Only a converged subsample is a start; one iteration budget for both stages.
    if (coarse.status == IcpStatus::Converged && coarse.iterations < o.max_iterations) {
      start = T;
      coarse_iterations = coarse.iterations;
      fine_options.max_iterations = o.max_iterations - coarse.iterations;
    }
  }
  const Eigen::Isometry3d T = icp_points(S, target, start, fine_options, &fine);
  fine.iterations += coarse_iterations;
  fine.seconds = timer.seconds();
  if (summary) *summary = fine;
  return T;
}

}  // namespace hand::reg
