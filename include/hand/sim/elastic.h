#pragma once
// The paper's soft-tissue material (PAPER.md section 4, "Materials"), one tet at a time:
// Saint-Venant–Kirchhoff plus a volume term, with energy, gradient and Hessian side by side.
// Units: mm, N (stresses and Lamé parameters in N/mm² = MPa); Young's modulus arrives in Pa.
#include <Eigen/Core>
#include <vector>

namespace hand::sim {

/// Lamé parameters in N/mm².
struct Lame {
  double mu = 0;
  double lambda = 0;
};

/// Lamé parameters of an isotropic material from Young's modulus (Pa, as htet writes it in
/// cell field "E_Pa") and Poisson's ratio:
/// \f[ \mu = \frac{E}{2(1+\nu)}, \quad \lambda = \frac{E\nu}{(1+\nu)(1-2\nu)},
///     \quad E\,[\mathrm{N/mm^2}] = 10^{-6} E\,[\mathrm{Pa}] \f]
/// Throws hand::Error unless E > 0 and -1 < nu < 0.5.
Lame lame_from_young(double youngs_pa, double poisson);

/// What the energy needs of one rest tet: the inverse rest shape matrix and the rest volume.
struct TetRest {
  Eigen::Matrix3d Dm_inv;  ///< inverse of [X1-X0, X2-X0, X3-X0] (rest positions, mm)
  double volume = 0;       ///< rest volume (mm³)
  Lame lame;               ///< N/mm²
  /// Factor of the volume term \f$ \frac{\lambda}{2}(J-1)^2 \f$: 1 is the paper's material,
  /// 0 plain Saint-Venant–Kirchhoff (to compare with other StVK codes).
  double volume_weight = 1;
};

/// Rest data of every tet.
/// @param[in] V   #V by 3 rest positions (mm)
/// @param[in] T   #T by 4 vertex indices, positively oriented
/// @param[in] E   #T Young's modulus per tet (Pa)
/// @param[in] nu  #T Poisson's ratio per tet
/// @return        #T rest data
/// Throws hand::Error naming the tet for an index out of range, a degenerate or inverted rest
/// tet (volume <= 1e-12 times its longest edge cubed) or a bad material.
std::vector<TetRest> precompute_rest(const Eigen::MatrixXd& V, const Eigen::MatrixXi& T,
                                     const Eigen::VectorXd& E, const Eigen::VectorXd& nu);

/// Deformation gradient of one tet, \f$ F = D_s D_m^{-1} \f$ with
/// \f$ D_s = [x_1-x_0, x_2-x_0, x_3-x_0] \f$.
/// @param[in] x  3 by 4 deformed vertex positions (columns x0..x3)
Eigen::Matrix3d deformation_gradient(const Eigen::Matrix<double, 3, 4>& x,
                                     const Eigen::Matrix3d& Dm_inv);

/// Below this J the collapse barrier acts (see tet_energy).
constexpr double kBarrierJ = 0.25;
/// The barrier's least stiffness (N/mm²): the soft creases' lambda (0.006) is too weak beside
/// the 10 N/mm bone springs to keep a squeezed crease from flattening.
constexpr double kBarrierStiffness = 4.0;

/// Energy of one tet, \f$ W = V_0 \, \psi(F) \f$, with the paper's density and a barrier
/// \f[ \psi(F) = \mu \|E\|_F^2 + \frac{\lambda}{2} (\operatorname{tr} E)^2
///              + w \left(\frac{\lambda}{2} (J - 1)^2 + b(J)\right), \quad
///   E = \tfrac12 (F^T F - I), \quad J = \det F, \f]
/// w = TetRest::volume_weight (1 the paper's material, 0 plain StVK), and
/// \f$ b(J) = -\kappa (J - \hat J)^2 \ln(J / \hat J) \f$, \f$ \kappa = \max(\lambda, \f$ kBarrierStiffness), for \f$ 0 < J < \hat J \f$ = kBarrierJ,
/// 0 above (C2 at \f$ \hat J \f$, as IPC's barrier) and infinite at J <= 0. The paper's energy
/// stays finite as a tet flattens, so StVK under strong compression (a flexed crease) collapses
/// tets to J = 0; the barrier leaves every tet with J >= 0.25 exactly as the paper has it.
/// At small strain it is linear elasticity with Lamé \f$ (\mu, (1 + w)\lambda) \f$: with w = 1
/// the volume term doubles lambda (for nu = 0.3 the bar's modulus is 1.058 E).
/// @param[in] x  3 by 4 deformed vertex positions (mm)
double tet_energy(const Eigen::Matrix<double, 3, 4>& x, const TetRest& rest);

/// Energy and gradient of one tet. With the first Piola–Kirchhoff stress
/// \f[ P = \frac{\partial\psi}{\partial F} = F\,(2\mu E + \lambda \operatorname{tr}(E) I)
///        + v'(J) \operatorname{cof} F, \quad
///   \operatorname{cof} F = [f_1 \times f_2,\ f_2 \times f_0,\ f_0 \times f_1] \f]
/// (v the weighted volume term of tet_energy, f_i the columns of F), the gradient is
/// \f$ [g_1, g_2, g_3] = V_0 P D_m^{-T} \f$ and \f$ g_0 = -(g_1 + g_2 + g_3) \f$.
/// @param[out] g  12 gradient, vertex-major (x0, y0, z0, x1, ...) (N)
/// @return energy (N mm)
double tet_energy_gradient(const Eigen::Matrix<double, 3, 4>& x, const TetRest& rest,
                           Eigen::Matrix<double, 12, 1>& g);

/// Energy, gradient and Hessian of one tet. With \f$ dF \f$ any direction,
/// \f[ dP = dF\,S + F\,(2\mu\,dE + \lambda \operatorname{tr}(dE) I)
///        + v''(J) (\operatorname{cof} F : dF) \operatorname{cof} F
///        + v'(J)\, d\!\operatorname{cof} F, \quad
///   S = 2\mu E + \lambda \operatorname{tr}(E) I, \quad dE = \tfrac12(dF^T F + F^T dF), \f]
/// \f$ d\operatorname{cof} F = [df_1 \times f_2 + f_1 \times df_2, \ldots] \f$; the 9 by 9
/// \f$ \partial^2\psi/\partial F^2 \f$ is dP over the 9 unit directions, and
/// \f$ H = V_0 B^T (\partial^2\psi/\partial F^2) B \f$ with \f$ B = \partial\,\mathrm{vec} F /
/// \partial x \f$ (9 by 12).
/// @param[out] g  12 gradient (N)
/// @param[out] H  12 by 12 Hessian (N/mm), symmetric, not projected
/// @return energy (N mm)
double tet_energy_gradient_hessian(const Eigen::Matrix<double, 3, 4>& x, const TetRest& rest,
                                   Eigen::Matrix<double, 12, 1>& g,
                                   Eigen::Matrix<double, 12, 12>& H);

/// As tet_energy_gradient_hessian, with a positive semi-definite Hessian for Newton's method:
/// \f$ H = V_0 B^T [\partial^2\psi/\partial F^2]_+ B \f$, where \f$ [\cdot]_+ \f$ clamps the
/// negative eigenvalues of the 9 by 9 matrix to 0 (A PSD implies \f$ B^T A B \f$ PSD). The
/// eigensystem is analytic (Teran et al. 2005, sec. 5; Smith et al. 2019): from the SVD of F, a
/// 3 by 3 block and six closed-form "flip" and "twist" values; where none is negative, H is the
/// exact Hessian. Not the same matrix as project_psd of the 12 by 12 H where the element is
/// indefinite, but as valid for Newton and 2.5 times cheaper.
/// @param[out] g  12 gradient (N)
/// @param[out] H  12 by 12 PSD Hessian (N/mm), exactly symmetric
/// @return energy (N mm)
double tet_energy_gradient_psd_hessian(const Eigen::Matrix<double, 3, 4>& x, const TetRest& rest,
                                       Eigen::Matrix<double, 12, 1>& g,
                                       Eigen::Matrix<double, 12, 12>& H);

/// Projects a symmetric 12 by 12 matrix to the nearest positive semi-definite one (Frobenius):
/// \f$ H = Q \Lambda Q^T \mapsto Q \max(\Lambda, 0) Q^T \f$. A matrix that is already PSD
/// comes back unchanged up to rounding.
/// @param[in,out] H  12 by 12 symmetric matrix
void project_psd(Eigen::Matrix<double, 12, 12>& H);

}  // namespace hand::sim
