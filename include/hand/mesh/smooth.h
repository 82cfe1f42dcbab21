#pragma once
#include <Eigen/Core>

namespace hand::mesh {

/// Uniform-weight ("umbrella") Laplacian smoothing, the paper's MeshLab step after isosurface
/// meshing (2 levels). Each iteration is a simultaneous (Jacobi) update
/// \f[ p_i \leftarrow p_i + \lambda \Big( \frac{1}{|N(i)|} \sum_{j \in N(i)} p_j - p_i \Big) \f]
/// with N(i) the vertices sharing an edge with i; vertices in no face stay put, boundary
/// vertices are treated like the others. Plain Laplacian smoothing shrinks: a sphere of
/// radius r with edges of length h loses about lambda h² / (2 r) of radius per iteration.
///
/// preserve_volume: after every iteration the mesh is scaled about its volume centroid by
/// (V_0 / V)^{1/3}, which restores the enclosed volume V_0 of the input exactly (a global
/// correction, not Taubin lambda/mu: the shape still evens out locally but the size is kept).
/// Meaningful for closed meshes only.
///
/// @param[in,out] V  #V by 3 positions (mm)
/// @param[in]     F  #F by 3 triangle indices
/// @param[in]     iterations  number of smoothing steps (>= 0)
/// @param[in]     lambda  step in (0, 1]; 1 moves each vertex to the mean of its neighbours
/// @param[in]     preserve_volume  restore the enclosed volume after each step
///
/// Throws hand::Error for bad V/F (see io::validate_mesh), iterations < 0, lambda outside
/// (0, 1], or preserve_volume on a mesh whose signed volume is zero or changes sign.
void laplacian_smooth(Eigen::MatrixXd& V, const Eigen::MatrixXi& F, int iterations,
                      double lambda = 0.5, bool preserve_volume = false);

}  // namespace hand::mesh
