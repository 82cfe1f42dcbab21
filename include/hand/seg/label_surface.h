#pragma once
// Bone surfaces from a label map (the paper's section 3.1, last step; hsurf): an implicit
// function per label, isosurface meshing [Boissonnat & Oudot 2005; CGAL Mesh_3], n levels of
// Laplacian smoothing, and a quality check of every output mesh.
#include <Eigen/Core>
#include <cstddef>
#include <functional>
#include <string>
#include <vector>

#include "hand/io/mesh_io.h"
#include "hand/io/volume.h"

namespace hand {
class Progress;
}

namespace hand::seg {

/// Which implicit function of the label's voxels is meshed.
enum class LabelImplicitKind {
  /// Binary mask of the label blurred with a Gaussian of sigma_mm, level 1/2, trilinear.
  SmoothedIndicator,
  /// Signed Euclidean distance between the voxel centres inside and outside (exact distance
  /// transform, ± half a voxel step so that the zero level lies between the two), blurred
  /// with sigma_mm like the indicator, trilinear.
  SignedDistance,
};

struct LabelSurfaceOptions {
  /// Signed distance by default: on the hphantom truth labels at 0.5 mm it is 15-20% closer
  /// to the truth surfaces than the smoothed indicator with the same blur (mean surface
  /// distance 0.048 vs 0.055 mm on full bones, 0.053 vs 0.064 mm on cancellous bones).
  LabelImplicitKind kind = LabelImplicitKind::SignedDistance;
  /// Gaussian blur in mm (world); < 0: one voxel (the smallest spacing); 0: none. Against
  /// the voxel staircase; it also moves the level set inwards on curved parts by about
  /// sigma² H (H mean curvature), which curvature_correction cancels to first order.
  double sigma_mm = -1;
  /// Mesh the level set of B - (sigma²/2) ΔB instead of the blurred field B (one step of
  /// Gaussian deconvolution: B = G_σ * I ≈ I + (σ²/2) ΔI). Cancels the sigma² H shrinkage
  /// (at 0.5 mm: mean distance 0.11 -> 0.05 mm on cancellous bones).
  bool curvature_correction = true;
  double padding_mm = 1.0;           ///< margin of the cropped grid beyond the blur's support
  /// Mesher: upper bound on the surface Delaunay ball radii. 0.4 mm gives the 27 full bones
  /// of hphantom 150k triangles (the paper: 155k for 23 bones); 0.5 mm gives 100k, and the
  /// mean distance to the truth grows from 0.048 to 0.058 mm. Triangles scale as 1/facet².
  double facet_size_mm = 0.4;
  double approximation_mm = 0.05;    ///< mesher: facet circumcentre to surface distance bound
  double facet_angle_deg = 30;       ///< mesher: lower bound on facet angles
  /// Umbrella Laplacian smoothing steps (the paper: 2). On labels that are already smooth
  /// they mostly shrink (about lambda h² / 4 R per step, h the edge length, R the radius):
  /// on hphantom at 0.5 mm 0 steps give 0.044 / 0.047 mm (full / cancellous), 2 steps
  /// 0.048 / 0.053 mm.
  int smooth_iterations = 2;
  double smooth_lambda = 0.5;        ///< step of each smoothing iteration, (0, 1]
  bool preserve_volume = false;      ///< rescale after each step to keep the enclosed volume
  /// Keep only the connected component of largest volume (drops specks of the label map
  /// far from the bone, and also internal cavities); the count dropped is in the summary.
  bool largest_component = true;
  bool check_self_intersections = true;
};

/// Outcome of one label's mesh: Ok, or the first check it failed.
enum class SurfaceStatus {
  Ok,
  Empty,             ///< the label has no voxels, or nothing of it survives the blur
  MeshingFailed,     ///< the mesher or the smoothing reported an error (message)
  NotClosed,         ///< boundary edges
  NotManifold,       ///< non-manifold edges or vertices
  NotOriented,       ///< inconsistent orientation, or a negative enclosed volume
  SelfIntersecting,  ///< pairs of faces that cross
};
const char* status_name(SurfaceStatus s);

struct LabelSurfaceSummary {
  int label = 0;
  SurfaceStatus status = SurfaceStatus::Empty;
  std::string message;              ///< why, when not Ok
  std::size_t voxels = 0;           ///< voxels carrying the label
  double label_volume_mm3 = 0;      ///< voxels times the voxel volume
  int vertices = 0, faces = 0;      ///< of the output
  int components = 0;               ///< of the mesher's output
  int dropped_components = 0;       ///< removed by largest_component
  bool closed = false, manifold = false, oriented = false;
  int self_intersections = -1;      ///< face pairs (up to 1000); -1 when not checked
  double area_mm2 = 0, volume_mm3 = 0;  ///< of the output
  double seconds = 0;
};

/// The implicit function of one label (what label_surface meshes), for inspection and tests.
/// f(p) < 0 inside, f > 0 outside, p in world mm; f = 1/2 (indicator) or the padding
/// distance (signed distance) outside the cropped grid. The ball B(center, radius) encloses
/// the cropped grid, so f > 0 on its sphere.
struct LabelImplicit {
  std::function<double(const Eigen::Vector3d&)> f;
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  double radius = 0;
  std::size_t voxels = 0;  ///< voxels carrying the label
  double min_value = 0;    ///< smallest f on the grid (>= 0: nothing to mesh)
};

/// The implicit function of `label` in `labels`, on a grid cropped to the label's voxels
/// plus the blur support (4 sigma) and padding_mm; voxels outside the volume count as
/// outside, so a label touching the volume border still gives a closed surface (just beyond
/// the last voxel centre). Values are trilinear in the continuous voxel index of
/// p (through the volume's world -> index map, so oblique grids are handled); the blur is
/// separable along the grid axes with sigma_mm / spacing voxels per axis (the world-space
/// Gaussian for the orthogonal grids of scanners). Throws hand::Error as label_surface.
LabelImplicit label_implicit(const Volume& labels, int label, const LabelSurfaceOptions& options);

/// One closed surface (world mm, outward counter-clockwise faces) of the voxels of `labels`
/// equal to `label`: label_implicit, mesh::mesh_implicit, largest component, Laplacian
/// smoothing, then checks (closed, manifold, oriented with positive volume, no
/// self-intersections). A mesh that fails a check is returned with that status in the
/// summary (an empty mesh for Empty and MeshingFailed); this is not an exception.
/// Throws hand::Error for bad input: a volume that is not a label map (VoxelKind::Label),
/// non-finite or non-integer voxels, bad options.
TriMesh label_surface(const Volume& labels, int label, const LabelSurfaceOptions& options = {},
                      LabelSurfaceSummary* summary = nullptr);

/// label_surface for every label in `ids`, in parallel (TBB; each label meshes
/// sequentially, so the result is the same as label by label, bit for bit). Scans the volume
/// once. `progress`, when given, advances by one per finished label. Throws as label_surface.
std::vector<TriMesh> label_surfaces(const Volume& labels, const std::vector<int>& ids,
                                    const LabelSurfaceOptions& options = {},
                                    std::vector<LabelSurfaceSummary>* summaries = nullptr,
                                    Progress* progress = nullptr);

/// The label values >= min_label present in `labels`, ascending. Throws hand::Error as
/// label_surface for a volume that is not a valid label map.
std::vector<int> present_labels(const Volume& labels, int min_label = 2);

/// Throws hand::Error when `labels` is not a label map: kind Intensity, empty, non-finite
/// or non-integer voxels (naming the first bad voxel).
void check_label_map(const Volume& labels);

}  // namespace hand::seg
