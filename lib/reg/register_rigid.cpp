#include "hand/reg/register_rigid.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <limits>
#include <utility>
#include <vector>

#include "hand/core/error.h"
#include "hand/core/progress.h"

namespace hand::reg {

namespace {

constexpr double kDegToRad = 3.14159265358979323846 / 180;

// Centroid and principal axes (columns, descending variance, right-handed).
void principal_axes(const Eigen::MatrixXd& X, Eigen::Vector3d& c, Eigen::Matrix3d& U) {
  c = X.colwise().mean().transpose();
  const Eigen::MatrixXd Y = X.rowwise() - c.transpose();
  const Eigen::Matrix3d C = Y.transpose() * Y / std::max<double>(1, X.rows());
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(C);
  // Eigen sorts ascending.
  U.col(0) = es.eigenvectors().col(2);
  U.col(1) = es.eigenvectors().col(1);
  U.col(2) = U.col(0).cross(U.col(1));
}

}  // namespace

Eigen::Isometry3d register_rigid(const Eigen::MatrixXd& S, const IcpTarget& target,
                                 const Eigen::Isometry3d& initial, const RegisterOptions& o,
                                 RegisterSummary* summary) {
  Timer timer;
  if (S.rows() == 0) throw Error("registration: no source points");
  std::vector<std::pair<std::string, Eigen::Isometry3d>> starts;
  starts.emplace_back("initial", initial);
  Eigen::Vector3d cs, ct;
  Eigen::Matrix3d Us, Ut;
  if (o.centroid_aligned || o.principal_axes) {
    principal_axes(S, cs, Us);
    principal_axes(target.vertices(), ct, Ut);
  }
  if (o.centroid_aligned) {
    Eigen::Isometry3d T = initial;
    T.translation() = ct - T.linear() * cs;
    starts.emplace_back("initial+centroid", T);
  }
  if (o.principal_axes) {
    const double flips[4][2] = {{1, 1}, {1, -1}, {-1, 1}, {-1, -1}};
    for (const auto& f : flips) {
      const Eigen::Vector3d d(f[0], f[1], f[0] * f[1]);
      Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
      T.linear() = Ut * d.asDiagonal() * Us.transpose();
      T.translation() = ct - T.linear() * cs;
      starts.emplace_back(std::string("pca") + (f[0] > 0 ? "+" : "-") + (f[1] > 0 ? "+" : "-"), T);
    }
  }

  // Coarse screening on an even subsample when S is large.
  const bool screen = o.screen_points > 0 && S.rows() > o.screen_points;
  Eigen::MatrixXd sub;
  IcpOptions screen_icp = o.icp;
  if (screen) {
    const Eigen::Index step = (S.rows() + o.screen_points - 1) / o.screen_points;
    sub.resize((S.rows() + step - 1) / step, 3);
    for (Eigen::Index i = 0, k = 0; i < S.rows(); i += step, ++k) sub.row(k) = S.row(i);
    screen_icp.max_iterations = std::min(o.icp.max_iterations, o.screen_iterations);
  }
  const Eigen::MatrixXd& P = screen ? sub : S;
  RegisterSummary best;
  Eigen::Isometry3d best_T = initial;
  double best_score = std::numeric_limits<double>::infinity();
  bool have = false;
  int tried = 0;
  std::vector<RegisterCandidate> results;
  for (const auto& [name, T0] : starts) {
    IcpSummary s;
    const Eigen::Isometry3d T = icp(P, target, T0, screen ? screen_icp : o.icp, &s);
    ++tried;
    const bool ok = s.status != IcpStatus::TooFewPairs;
    const double score = ok ? s.rms_mm / std::max(s.inlier_fraction, 1e-9)
                            : std::numeric_limits<double>::infinity();
    if (ok) results.push_back({name, T, score});
    // A principal-axes start must beat the parent chain's clearly: on nearly symmetric
    // bones its sign flips fit about as well, 180° off.
    const bool from_chain = name.rfind("pca", 0) != 0;
    if (!have || score < (from_chain ? 1.0 : 0.8) * best_score) {
      have = true;
      best_score = score;
      best_T = T;
      best.icp = s;
      best.hypothesis = name;
    }
    if (ok && o.accept_rms_mm > 0 && s.status == IcpStatus::Converged && s.rms_mm <= o.accept_rms_mm)
      break;
  }
  // Distinct runners-up, best first.
  std::stable_sort(results.begin(), results.end(),
                   [](const RegisterCandidate& a, const RegisterCandidate& b) { return a.score < b.score; });
  std::vector<Eigen::Isometry3d> taken{best_T};
  for (const auto& c : results) {
    if (c.hypothesis == best.hypothesis || !(c.score <= o.alternative_ratio * best_score)) continue;
    bool distinct = true;
    for (const auto& T : taken)
      distinct = distinct && Eigen::AngleAxisd(c.transform.linear() * T.linear().transpose()).angle() > 5 * kDegToRad;
    if (!distinct) continue;
    taken.push_back(c.transform);
    best.alternatives.push_back(c);
  }
  if (screen) best_T = icp(S, target, best_T, o.icp, &best.icp);
  best.hypotheses = tried;
  best.seconds = timer.seconds();
  if (summary) *summary = best;
  return best_T;
}

}  // namespace hand::reg
