#pragma once
// The items of hview's figures built from the project's files (no VTK here): bones coloured per
// bone, the translucent skin, rig axes, bones posed by a rig, label-map slices, and the scene
// of files named on the command line.
#include <memory>
#include <string>
#include <vector>

#include "hand/io/mesh_io.h"
#include "hand/io/volume.h"
#include "hand/rig/rig.h"
#include "hand/rig/skeleton.h"
#include "hand/view/figure.h"

namespace hand::view {

/// A mesh drawn as bone `name`: opaque, bone_colour(name), in the legend.
MeshItem bone_item(TriMesh mesh, const std::string& name);
/// A skin: skin_colour(), translucent below opacity 1, not in the legend.
MeshItem skin_item(TriMesh mesh, const std::string& name, double opacity);
/// A mesh file as an item: a bone when its name (without extension) is a bone of `skeleton`,
/// else a skin (opaque). Throws hand::Error naming the file when it cannot be read.
MeshItem read_mesh_item(const std::string& path, const rig::Skeleton& skeleton);
/// Every mesh file of a folder (sorted by name) through read_mesh_item. Throws hand::Error
/// naming the folder when it is missing or holds no mesh.
std::vector<MeshItem> read_mesh_folder(const std::string& folder, const rig::Skeleton& skeleton);

/// Per joint with DOFs, its axes as arrows of `length_mm` centred on the joint centre: the
/// first DOF's (flexion) red, the second's (abduction) blue; and the centre as a small sphere.
std::vector<Arrow> rig_arrows(const rig::Rig& rig, double length_mm = 22);
/// The legend lines of rig_arrows' colours.
std::vector<LegendEntry> rig_legend();

/// The neutral bones (named by skeleton bone) moved by the rig to `angles`; items whose name is
/// not a bone of the skeleton are left where they are.
std::vector<MeshItem> posed_bones(const std::vector<MeshItem>& neutral, const rig::Skeleton& skeleton,
                                  const rig::Rig& rig, const rig::Angles& angles);

/// Three orthogonal slices of `mri` through the bones, `labels` (same grid; may be null)
/// blended in their bones' colours with their outlines drawn: the k slice (grid axes j right,
/// i up) with the j slice (k right) beside it and the i slice (k up) below it, rows and columns
/// aligned, lines where the slices cross; each slice through the most labelled voxels, cropped
/// to the hand (tissue and labels, 3 mm around). Scaled to fit width x height at the voxels'
/// physical aspect.
/// Throws hand::Error naming `labels_what` when the labels are on another grid.
ImageItem slices_item(std::shared_ptr<const Volume> mri, std::shared_ptr<const Volume> labels,
                      const rig::Skeleton& skeleton, const std::string& labels_what = "labels");
/// The legend of the labels present in `labels` (bone names and colours).
std::vector<LegendEntry> label_legend(const Volume& labels, const rig::Skeleton& skeleton);

/// A cut-away tet item: the plane through the middle finger's MP centre (the box's centre
/// without one) with normal `normal`; the tets on the other side are kept.
TetItem cut_tets(TetMesh mesh, const rig::Rig* rig, const Eigen::Vector3d& normal);

/// The files of hview's explicit mode as one figure: mesh files and folders of meshes
/// (read_mesh_item; a skin translucent when bones or tets are shown with it), tet meshes
/// (.vtu .node .ele .msh .veg; with `cut` their dorsal half cut away, and with bone meshes
/// given their cavities left open), rig.json (its axes; its hand frame in
/// *frame), volumes (the first an MRI, a second one or an integer-typed one its labels: a
/// slices panel beside the 3D panel). Throws hand::Error naming a file that is missing, bad,
/// or of no kind above.
Figure figure_from_files(const std::vector<std::string>& paths, const rig::Skeleton& skeleton, bool cut,
                         HandFrame* frame);

}  // namespace hand::view
