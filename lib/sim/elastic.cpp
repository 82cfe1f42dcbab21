#include "hand/sim/elastic.h"

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <Eigen/SVD>
#include <cmath>
#include <limits>
#include <string>

#include "hand/core/error.h"

namespace hand::sim {

Lame lame_from_young(double youngs_pa, double poisson) {
  if (!(youngs_pa > 0) || !std::isfinite(youngs_pa))
    throw Error("material: Young's modulus " + std::to_string(youngs_pa) + " Pa is not > 0");
  if (!(poisson > -1.0 && poisson < 0.5))
    throw Error("material: Poisson's ratio " + std::to_string(poisson) + " is not in (-1, 0.5)");
  const double E = youngs_pa * 1e-6;  // Pa -> N/mm²
  return {E / (2 * (1 + poisson)), E * poisson / ((1 + poisson) * (1 - 2 * poisson))};
}

std::vector<TetRest> precompute_rest(const Eigen::MatrixXd& V, const Eigen::MatrixXi& T,
                                     const Eigen::VectorXd& E, const Eigen::VectorXd& nu) {
  if (V.cols() != 3 || T.cols() != 4) throw Error("tet mesh: V must be #V by 3 and T #T by 4");
  if (E.size() != T.rows() || nu.size() != T.rows())
    throw Error("tet mesh: " + std::to_string(T.rows()) + " tets but " +
                std::to_string(E.size()) + " Young's moduli and " + std::to_string(nu.size()) +
                " Poisson's ratios");
  std::vector<TetRest> rest(static_cast<std::size_t>(T.rows()));
  for (Eigen::Index t = 0; t < T.rows(); ++t) {
    const std::string tet = "tet " + std::to_string(t);
    for (int k = 0; k < 4; ++k)
      if (T(t, k) < 0 || T(t, k) >= V.rows())
        throw Error("tet mesh", tet + ": vertex index " + std::to_string(T(t, k)) +
                                    " out of range (#V = " + std::to_string(V.rows()) + ")");
    Eigen::Matrix3d Dm;
    double longest = 0;
    for (int k = 0; k < 3; ++k) Dm.col(k) = (V.row(T(t, k + 1)) - V.row(T(t, 0))).transpose();
    for (int a = 0; a < 4; ++a)
      for (int b = a + 1; b < 4; ++b)
        longest = std::max(longest, (V.row(T(t, a)) - V.row(T(t, b))).norm());
    const double vol = Dm.determinant() / 6;
    if (!(vol > 1e-12 * longest * longest * longest))
      throw Error("tet mesh", tet + (vol < 0 ? " is inverted" : " is degenerate") +
                                  " (rest volume " + std::to_string(vol) + " mm³)");
    TetRest& r = rest[static_cast<std::size_t>(t)];
    r.Dm_inv = Dm.inverse();
    r.volume = vol;
    try {
      r.lame = lame_from_young(E(t), nu(t));
    } catch (const Error& e) {
      throw Error("tet mesh", tet + ": " + e.what());
    }
  }
  return rest;
}

Eigen::Matrix3d deformation_gradient(const Eigen::Matrix<double, 3, 4>& x,
                                     const Eigen::Matrix3d& Dm_inv) {
  Eigen::Matrix3d Ds;
  for (int k = 0; k < 3; ++k) Ds.col(k) = x.col(k + 1) - x.col(0);
  return Ds * Dm_inv;
}

namespace {

// cof F = dJ/dF, columns [f1 x f2, f2 x f0, f0 x f1].
Eigen::Matrix3d cofactor(const Eigen::Matrix3d& F) {
  Eigen::Matrix3d C;
  C.col(0) = F.col(1).cross(F.col(2));
  C.col(1) = F.col(2).cross(F.col(0));
  C.col(2) = F.col(0).cross(F.col(1));
  return C;
}

struct Kinematics {
  Eigen::Matrix3d F, E, S, cof;
  double J = 1, trE = 0;
};

Kinematics kinematics(const Eigen::Matrix<double, 3, 4>& x, const TetRest& r) {
  Kinematics k;
  k.F = deformation_gradient(x, r.Dm_inv);
  k.E = 0.5 * (k.F.transpose() * k.F - Eigen::Matrix3d::Identity());
  k.trE = k.E.trace();
  k.S = 2 * r.lame.mu * k.E + r.lame.lambda * k.trE * Eigen::Matrix3d::Identity();
  k.cof = cofactor(k.F);
  k.J = k.F.determinant();
  return k;
}

// The volume term w v(J), v(J) = lambda/2 (J - 1)^2 + b(J), and its first two derivatives
// (w = TetRest::volume_weight). b is the collapse barrier (kBarrierJ): without it StVK's
// energy stays finite as a tet is flattened, and a strongly compressed crease collapses to
// J = 0, where the line search cannot move any more.
struct Volume {
  double v, d1, d2;
};
Volume volume_term(double J, const TetRest& r) {
  const double lambda = r.lame.lambda, w = r.volume_weight;
  Volume t{0.5 * lambda * (J - 1) * (J - 1), lambda * (J - 1), lambda};
  const double j0 = kBarrierJ, kappa = std::max(lambda, kBarrierStiffness);
  if (J < j0 && J > 0) {
    const double d = J - j0, l = std::log(J / j0);
    t.v += -kappa * d * d * l;
    t.d1 += -kappa * (2 * d * l + d * d / J);
    t.d2 += -kappa * (2 * l + 4 * d / J - d * d / (J * J));
  } else if (J <= 0) {
    t.v = std::numeric_limits<double>::infinity();
  }
  return {w * t.v, w * t.d1, w * t.d2};
}

double density(const Kinematics& k, const TetRest& r) {
  const Lame& m = r.lame;
  return m.mu * k.E.squaredNorm() + 0.5 * m.lambda * k.trE * k.trE + volume_term(k.J, r).v;
}

// g = V0 P Dm^-T for x1..x3, g0 = -(g1 + g2 + g3).
void gradient(const Kinematics& k, const TetRest& r, Eigen::Matrix<double, 12, 1>& g) {
  const Eigen::Matrix3d P = k.F * k.S + volume_term(k.J, r).d1 * k.cof;
  const Eigen::Matrix3d G = r.volume * P * r.Dm_inv.transpose();
  g.segment<3>(0) = -G.rowwise().sum();
  for (int a = 0; a < 3; ++a) g.segment<3>(3 * (a + 1)) = G.col(a);
}

// [v]x, the cross-product matrix: [v]x w = v x w.
Eigen::Matrix3d cross_matrix(const Eigen::Vector3d& v) {
  Eigen::Matrix3d M;
  M << 0, -v(2), v(1), v(2), 0, -v(0), -v(1), v(0), 0;
  return M;
}

// d2psi/dF2 (9 by 9, vec column-major: index 3 j + i for F(i, j)) in closed form,
// A(3j+i, 3l+k) = dP_ij / dF_kl =
//   delta_ik S_lj + mu ((F F^T)_ik delta_jl + F_il F_kj) + lambda F_ij F_kl
//   + v''(J) cof_ij cof_kl + v'(J) d2J/dF_ij dF_kl,
// (v the weighted volume term) where d2J/dF2 has 3 by 3 blocks (j, l) = -eps_jlm [f_m]x.
// Every term is symmetric as computed, so A is exactly symmetric.
Eigen::Matrix<double, 9, 9> stress_derivative(const Kinematics& k, const TetRest& r) {
  const Eigen::Matrix3d& F = k.F;
  const double mu = r.lame.mu, lambda = r.lame.lambda;
  const Volume vol = volume_term(k.J, r);
  const Eigen::Map<const Eigen::Matrix<double, 9, 1>> f(F.data()), c(k.cof.data());
  Eigen::Matrix<double, 9, 9> A = lambda * f * f.transpose() + vol.d2 * c * c.transpose();
  const Eigen::Matrix3d FFt = mu * F * F.transpose();
  for (int l = 0; l < 3; ++l)
    for (int j = 0; j < 3; ++j) {
      auto block = A.block<3, 3>(3 * j, 3 * l);
      block.noalias() += (mu * F.col(l)) * F.col(j).transpose();
      block.diagonal().array() += k.S(l, j);
      if (j == l) block += FFt;
    }
  const double h = vol.d1;
  for (int j = 0; j < 3; ++j) {
    const int l = (j + 1) % 3, m = (j + 2) % 3;
    const Eigen::Matrix3d Hm = h * cross_matrix(F.col(m));
    A.block<3, 3>(3 * j, 3 * l) -= Hm;
    A.block<3, 3>(3 * l, 3 * j) += Hm;
  }
  return A;
}

// Rows of Bm, the 4 by 3 matrix with F = [x0 .. x3] Bm: -(sum of Dm^-1 rows), then the rows
// of Dm^-1. B = d vec(F) / dx is Bm^T (x) I3, so B(3j+i, 3a+i) = Bm(a, j).
Eigen::Matrix<double, 4, 3> shape_gradients(const Eigen::Matrix3d& Dm_inv) {
  Eigen::Matrix<double, 4, 3> Bm;
  Bm.row(0) = -Dm_inv.colwise().sum();
  Bm.bottomRows<3>() = Dm_inv;
  return Bm;
}

// H = V0 B^T A B through B's Kronecker structure: C = A B column block by column block, then
// block (a, b) of H = V0 sum_j Bm(a, j) C(block row j, block column b), for a <= b and
// mirrored; the diagonal blocks symmetrized (H exactly symmetric).
void hessian_from_stress_derivative(const Eigen::Matrix<double, 9, 9>& A, const TetRest& r,
                                    Eigen::Matrix<double, 12, 12>& H) {
  const Eigen::Matrix<double, 4, 3> Bm = shape_gradients(r.Dm_inv);
  Eigen::Matrix<double, 9, 12> C;
  for (int b = 0; b < 4; ++b)
    C.block<9, 3>(0, 3 * b).noalias() = r.volume * (Bm(b, 0) * A.block<9, 3>(0, 0) +
                                                    Bm(b, 1) * A.block<9, 3>(0, 3) +
                                                    Bm(b, 2) * A.block<9, 3>(0, 6));
  for (int b = 0; b < 4; ++b)
    for (int a = 0; a <= b; ++a) {
      const Eigen::Matrix3d Hab = Bm(a, 0) * C.block<3, 3>(0, 3 * b) +
                                  Bm(a, 1) * C.block<3, 3>(3, 3 * b) +
                                  Bm(a, 2) * C.block<3, 3>(6, 3 * b);
      if (a == b) {
        H.block<3, 3>(3 * a, 3 * a) = 0.5 * (Hab + Hab.transpose());
      } else {
        H.block<3, 3>(3 * a, 3 * b) = Hab;
        H.block<3, 3>(3 * b, 3 * a) = Hab.transpose();
      }
    }
}

// d2psi/dF2 projected to PSD through its analytic eigensystem (Teran, Sifakis, Irving and
// Fedkiw 2005, "Robust quasistatic finite elements and flesh simulation", sec. 5; Smith, de
// Goes and Kim 2019, "Analytic eigensystems for isotropic distortion energies"). With the
// rotation-variant SVD F = U diag(s) V^T (U, V rotations), psi is a function of s,
//   psi(s) = mu/4 sum (s_i^2 - 1)^2 + lambda/8 (sum s_i^2 - 3)^2 + v(s1 s2 s3)  (v: volume_term),
// and the 9 eigenvectors are vec(U D V^T): D = diag(q) for the eigenvectors q of the 3 by 3
// Hessian of psi(s), and D = (e_i e_j^T +- e_j e_i^T) / sqrt 2 for each pair i < j, with the
// eigenvalues (psi_i - psi_j) / (s_i - s_j) ("flip", +) and (psi_i + psi_j) / (s_i + s_j)
// ("twist", -), here in closed form without a division (k the third index):
//   flip  = mu (s_i^2 + s_i s_j + s_j^2 - 1) + lambda/2 (|s|^2 - 3) - v'(J) s_k,
//   twist = mu (s_i^2 - s_i s_j + s_j^2 - 1) + lambda/2 (|s|^2 - 3) + v'(J) s_k.
// A is left alone when no eigenvalue is negative; else A = sum over the positive eigenvalues
// l of l v v^T.
void project_stress_derivative(const Kinematics& k, const TetRest& r,
                               Eigen::Matrix<double, 9, 9>& A) {
  const double mu = r.lame.mu, lambda = r.lame.lambda;
  const Volume vol = volume_term(k.J, r);
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(k.F, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d U = svd.matrixU(), V = svd.matrixV();
  Eigen::Vector3d s = svd.singularValues();
  if (U.determinant() < 0) {
    U.col(2) *= -1;
    s(2) *= -1;
  }
  if (V.determinant() < 0) {
    V.col(2) *= -1;
    s(2) *= -1;
  }
  const double J = s.prod(), base = 0.5 * lambda * (s.squaredNorm() - 3);
  // d2psi/ds2: diagonal mu (3 s_i^2 - 1) + base + lambda s_i^2 + v'' (s_j s_k)^2, off the
  // diagonal lambda s_i s_j + (v'' J + v') s_k.
  Eigen::Matrix3d Hs;
  for (int i = 0; i < 3; ++i) {
    const int j = (i + 1) % 3, m = (i + 2) % 3;
    Hs(i, i) = mu * (3 * s(i) * s(i) - 1) + base + lambda * s(i) * s(i) +
               vol.d2 * s(j) * s(j) * s(m) * s(m);
    Hs(j, m) = Hs(m, j) = lambda * s(j) * s(m) + (vol.d2 * J + vol.d1) * s(i);
  }
  // Pairs (i, j) with k the third index: i = (k + 1) % 3, j = (k + 2) % 3.
  Eigen::Vector3d flip, twist;
  for (int c = 0; c < 3; ++c) {
    const double si = s((c + 1) % 3), sj = s((c + 2) % 3);
    flip(c) = mu * (si * si + si * sj + sj * sj - 1) + base - vol.d1 * s(c);
    twist(c) = mu * (si * si - si * sj + sj * sj - 1) + base + vol.d1 * s(c);
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(Hs);
  if (es.eigenvalues().minCoeff() >= 0 && flip.minCoeff() >= 0 && twist.minCoeff() >= 0) return;
  // W's columns: sqrt(l) vec(U D V^T) for the positive eigenvalues l; A = W W^T.
  // vec(u_a v_b^T)(3 j + i) = U(i, a) V(j, b).
  auto outer = [&](int a, int b) {
    Eigen::Matrix<double, 9, 1> v;
    for (int j = 0; j < 3; ++j) v.segment<3>(3 * j) = U.col(a) * V(j, b);
    return v;
  };
  Eigen::Matrix<double, 9, 9> W = Eigen::Matrix<double, 9, 9>::Zero();
  for (int e = 0; e < 3; ++e) {
    const double l = es.eigenvalues()(e);
    if (l <= 0) continue;
    const Eigen::Vector3d q = std::sqrt(l) * es.eigenvectors().col(e);
    W.col(e) = q(0) * outer(0, 0) + q(1) * outer(1, 1) + q(2) * outer(2, 2);
  }
  for (int c = 0; c < 3; ++c) {
    const int i = (c + 1) % 3, j = (c + 2) % 3;
    const Eigen::Matrix<double, 9, 1> ij = outer(i, j), ji = outer(j, i);
    if (flip(c) > 0) W.col(3 + c) = std::sqrt(0.5 * flip(c)) * (ij + ji);
    if (twist(c) > 0) W.col(6 + c) = std::sqrt(0.5 * twist(c)) * (ij - ji);
  }
  A.noalias() = W.lazyProduct(W.transpose());
}

// Energy, gradient and Hessian, with d2psi/dF2 projected to PSD when `psd` is set.
double energy_gradient_hessian(const Eigen::Matrix<double, 3, 4>& x, const TetRest& rest, bool psd,
                               Eigen::Matrix<double, 12, 1>& g, Eigen::Matrix<double, 12, 12>& H) {
  const Kinematics k = kinematics(x, rest);
  gradient(k, rest, g);
  Eigen::Matrix<double, 9, 9> A = stress_derivative(k, rest);
  if (psd) project_stress_derivative(k, rest, A);
  hessian_from_stress_derivative(A, rest, H);
  return rest.volume * density(k, rest);
}

}  // namespace

double tet_energy(const Eigen::Matrix<double, 3, 4>& x, const TetRest& rest) {
  return rest.volume * density(kinematics(x, rest), rest);
}

double tet_energy_gradient(const Eigen::Matrix<double, 3, 4>& x, const TetRest& rest,
                           Eigen::Matrix<double, 12, 1>& g) {
  const Kinematics k = kinematics(x, rest);
  gradient(k, rest, g);
  return rest.volume * density(k, rest);
}

double tet_energy_gradient_hessian(const Eigen::Matrix<double, 3, 4>& x, const TetRest& rest,
                                   Eigen::Matrix<double, 12, 1>& g,
                                   Eigen::Matrix<double, 12, 12>& H) {
  return energy_gradient_hessian(x, rest, false, g, H);
}

double tet_energy_gradient_psd_hessian(const Eigen::Matrix<double, 3, 4>& x, const TetRest& rest,
                                       Eigen::Matrix<double, 12, 1>& g,
                                       Eigen::Matrix<double, 12, 12>& H) {
  return energy_gradient_hessian(x, rest, true, g, H);
}

void project_psd(Eigen::Matrix<double, 12, 12>& H) {
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 12, 12>> es(H);
  Eigen::Matrix<double, 12, 1> d = es.eigenvalues();
  if (d.minCoeff() >= 0) return;
  d = d.cwiseMax(0.0);
  H.noalias() = es.eigenvectors() * d.asDiagonal() * es.eigenvectors().transpose();
}

}  // namespace hand::sim
