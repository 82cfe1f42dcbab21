#pragma once
// Assembly of the elastic energy over a tet mesh: total energy, gradient and sparse Hessian,
// TBB-parallel over tets with a result that does not depend on the thread count.
#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <vector>

#include "hand/io/tet_io.h"
#include "hand/sim/elastic.h"

namespace hand::sim {

/// A tet mesh's rest data and its Hessian's sparsity pattern, built once; the per-iteration
/// calls refill the values. Unknowns are vertex-major, x = (x0, y0, z0, x1, ...), 3 #V.
/// The Hessian is stored as its upper triangle (diagonal included), column-major with int
/// indices, as CHOLMOD reads a symmetric matrix (stype = 1).
///
/// Determinism: the tets are cut into chunks of neighbours (consecutive in a Morton order of
/// their centroids), and the chunks greedily coloured so that no two chunks of one colour
/// share a vertex; colours run in order, the chunks of a colour in parallel and the tets of a
/// chunk in order, so every gradient and Hessian entry is summed in the same order whatever
/// the thread count (and a chunk's entries stay in cache).
class ElasticModel {
 public:
  /// @param[in] V   #V by 3 rest positions (mm)
  /// @param[in] T   #T by 4 positively oriented tets
  /// @param[in] E   #T Young's modulus (Pa)
  /// @param[in] nu  #T Poisson's ratio
  /// @param[in] volume_weight  TetRest::volume_weight of every tet: 1 the paper's material,
  ///                           0 plain Saint-Venant–Kirchhoff
  /// Throws hand::Error as precompute_rest does.
  ElasticModel(const Eigen::MatrixXd& V, const Eigen::MatrixXi& T, const Eigen::VectorXd& E,
               const Eigen::VectorXd& nu, double volume_weight = 1);

  /// From htet's mesh: cell fields "E_Pa" and "nu", else the material table indexed by cell
  /// field "material". Throws hand::Error when neither is there.
  explicit ElasticModel(const TetMesh& mesh, double volume_weight = 1);

  int num_vertices() const { return num_vertices_; }
  const Eigen::MatrixXi& tets() const { return T_; }
  const std::vector<TetRest>& rest() const { return rest_; }
  /// Number of colours of the parallel schedule.
  int num_colors() const { return static_cast<int>(color_start_.size()) - 1; }
  /// Number of chunks of the parallel schedule.
  int num_chunks() const { return static_cast<int>(chunk_start_.size()) - 1; }

  /// Total elastic energy \f$ \sum_t V_t \psi(F_t) \f$ (N mm).
  /// @param[in] X  #V by 3 deformed positions (mm)
  double energy(const Eigen::MatrixXd& X) const;

  /// Energy and gradient.
  /// @param[out] g  3 #V gradient (N)
  double energy_gradient(const Eigen::MatrixXd& X, Eigen::VectorXd& g) const;

  /// Energy, gradient and Hessian; each tet's Hessian made PSD when `project` is set
  /// (tet_energy_gradient_psd_hessian: its d2psi/dF2 projected), else the exact Hessian.
  /// @param[out] g  3 #V gradient (N)
  /// @param[out] H  3 #V square upper triangle (N/mm); given the pattern when it does not have
  ///                it (empty or another size), else only its values are rewritten
  double energy_gradient_hessian(const Eigen::MatrixXd& X, Eigen::VectorXd& g,
                                 Eigen::SparseMatrix<double>& H, bool project) const;

  /// The Hessian's pattern with zero values (upper triangle, every diagonal entry present).
  const Eigen::SparseMatrix<double>& pattern() const { return pattern_; }
  /// Position in H.valuePtr() of diagonal entry d (0 <= d < 3 #V).
  int diagonal_position(int d) const { return diagonal_[static_cast<std::size_t>(d)]; }

  /// Smallest J = det F over the tets (the line search rejects J <= 0).
  double min_jacobian(const Eigen::MatrixXd& X) const;

 private:
  void build_schedule(const Eigen::MatrixXd& V);
  void build_pattern();

  int num_vertices_ = 0;
  Eigen::MatrixXi T_;
  std::vector<TetRest> rest_;
  std::vector<int> tet_order_;    ///< tets chunk by chunk, the chunks sorted by colour
  std::vector<int> chunk_start_;  ///< chunk k is tet_order_[chunk_start_[k], chunk_start_[k+1])
  std::vector<int> color_start_;  ///< colour c is chunks [color_start_[c], color_start_[c+1])
  Eigen::SparseMatrix<double> pattern_;
  std::vector<int> positions_;  ///< 78 per tet: value index of each local upper entry
  std::vector<int> diagonal_;   ///< 3 #V value index of each diagonal entry
};

}  // namespace hand::sim
