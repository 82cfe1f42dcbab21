#include "hand/sim/elastic.h"

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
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

// The volume term v(J) = lambda/2 (J - 1)^2 + b(J) and its first two derivatives. b is the
// collapse barrier (volume_barrier): without it StVK's energy stays finite as a tet is
// flattened, and a strongly compressed crease collapses to J = 0, where the line search
// cannot move any more.
struct Volume {
  double v, d1, d2;
};
Volume volume_term(double J, const Lame& m) {
  Volume t{0.5 * m.lambda * (J - 1) * (J - 1), m.lambda * (J - 1), m.lambda};
  const double j0 = kBarrierJ, kappa = m.lambda;
  if (J < j0 && J > 0) {
    const double d = J - j0, l = std::log(J / j0);
    t.v += -kappa * d * d * l;
    t.d1 += -kappa * (2 * d * l + d * d / J);
    t.d2 += -kappa * (2 * l + 4 * d / J - d * d / (J * J));
  } else if (J <= 0) {
    t.v = std::numeric_limits<double>::infinity();
  }
  return t;
}

double density(const Kinematics& k, const Lame& m) {
  return m.mu * k.E.squaredNorm() + 0.5 * m.lambda * k.trE * k.trE + volume_term(k.J, m).v;
}

// g = V0 P Dm^-T for x1..x3, g0 = -(g1 + g2 + g3).
void gradient(const Kinematics& k, const TetRest& r, Eigen::Matrix<double, 12, 1>& g) {
  const Eigen::Matrix3d P = k.F * k.S + volume_term(k.J, r.lame).d1 * k.cof;
  const Eigen::Matrix3d G = r.volume * P * r.Dm_inv.transpose();
  g.segment<3>(0) = -G.rowwise().sum();
  for (int a = 0; a < 3; ++a) g.segment<3>(3 * (a + 1)) = G.col(a);
}

// d2psi/dF2 (9 by 9, vec column-major: index 3 j + i for F(i, j)), column by column as dP
// of the unit direction dF = e_i e_j^T.
Eigen::Matrix<double, 9, 9> stress_derivative(const Kinematics& k, const Lame& m) {
  Eigen::Matrix<double, 9, 9> A;
  const Eigen::Matrix3d& F = k.F;
  const Volume vol = volume_term(k.J, m);
  for (int j = 0; j < 3; ++j)
    for (int i = 0; i < 3; ++i) {
      Eigen::Matrix3d dF = Eigen::Matrix3d::Zero();
      dF(i, j) = 1;
      const Eigen::Matrix3d dE = 0.5 * (dF.transpose() * F + F.transpose() * dF);
      Eigen::Matrix3d dcof;
      dcof.col(0) = dF.col(1).cross(F.col(2)) + F.col(1).cross(dF.col(2));
      dcof.col(1) = dF.col(2).cross(F.col(0)) + F.col(2).cross(dF.col(0));
      dcof.col(2) = dF.col(0).cross(F.col(1)) + F.col(0).cross(dF.col(1));
      const Eigen::Matrix3d dP =
          dF * k.S + F * (2 * m.mu * dE + m.lambda * dE.trace() * Eigen::Matrix3d::Identity()) +
          vol.d2 * k.cof(i, j) * k.cof + vol.d1 * dcof;
      A.col(3 * j + i) = Eigen::Map<const Eigen::Matrix<double, 9, 1>>(dP.data());
    }
  return 0.5 * (A + A.transpose());  // symmetric up to rounding; make it exact
}

// B = d vec(F) / dx (9 by 12): F(i, j) = sum_a x_a(i) Bm(a, j), Bm rows: -(sum of Dm^-1 rows),
// then the rows of Dm^-1.
Eigen::Matrix<double, 9, 12> dF_dx(const Eigen::Matrix3d& Dm_inv) {
  Eigen::Matrix<double, 4, 3> Bm;
  Bm.row(0) = -Dm_inv.colwise().sum();
  Bm.bottomRows<3>() = Dm_inv;
  Eigen::Matrix<double, 9, 12> B = Eigen::Matrix<double, 9, 12>::Zero();
  for (int a = 0; a < 4; ++a)
    for (int j = 0; j < 3; ++j)
      for (int i = 0; i < 3; ++i) B(3 * j + i, 3 * a + i) = Bm(a, j);
  return B;
}

}  // namespace

double tet_energy(const Eigen::Matrix<double, 3, 4>& x, const TetRest& rest) {
  return rest.volume * density(kinematics(x, rest), rest.lame);
}

double tet_energy_gradient(const Eigen::Matrix<double, 3, 4>& x, const TetRest& rest,
                           Eigen::Matrix<double, 12, 1>& g) {
  const Kinematics k = kinematics(x, rest);
  gradient(k, rest, g);
  return rest.volume * density(k, rest.lame);
}

double tet_energy_gradient_hessian(const Eigen::Matrix<double, 3, 4>& x, const TetRest& rest,
                                   Eigen::Matrix<double, 12, 1>& g,
                                   Eigen::Matrix<double, 12, 12>& H) {
  const Kinematics k = kinematics(x, rest);
  gradient(k, rest, g);
  const Eigen::Matrix<double, 9, 12> B = dF_dx(rest.Dm_inv);
  H.noalias() = rest.volume * (B.transpose() * (stress_derivative(k, rest.lame) * B));
  H = 0.5 * (H + H.transpose()).eval();
  return rest.volume * density(k, rest.lame);
}

void project_psd(Eigen::Matrix<double, 12, 12>& H) {
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 12, 12>> es(H);
  Eigen::Matrix<double, 12, 1> d = es.eigenvalues();
  if (d.minCoeff() >= 0) return;
  d = d.cwiseMax(0.0);
  H.noalias() = es.eigenvectors() * d.asDiagonal() * es.eigenvectors().transpose();
}

}  // namespace hand::sim
