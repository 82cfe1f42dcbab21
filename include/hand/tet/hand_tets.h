#pragma once
// htet's stage (PAPER.md section 4, issue 13): the soft-tissue tet mesh of a hand between
// its skin and its bones, with joint tets removed, bone constraints and materials.
#include <Eigen/Core>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "hand/io/mesh_io.h"
#include "hand/io/tet_io.h"
#include "hand/io/volume.h"
#include "hand/mesh/mesh_query.h"
#include "hand/mesh/remesh.h"
#include "hand/mesh/repair.h"
#include "hand/rig/rig.h"
#include "hand/rig/skeleton.h"
#include "hand/tet/tetrahedralize.h"

namespace hand::tet {

/// Skin face labels (input and tet/creases.ply): 0 none; input 1 finger-joint crease, 2 palm
/// line, 3 nail; output creases.ply: 1 + index of the skeleton joint whose crease it is
/// (palm lines go to the nearest MP joint), nails 1000 + bone index.
constexpr int kInputCrease = 1, kInputPalm = 2, kInputNail = 3;

/// Materials by region. Each tet gets the first that applies: a per-joint crease material
/// ("crease:pip2"), "crease", "dorsal", else "palmar" (which defaults to "default").
struct MaterialTable {
  std::map<std::string, Material> regions;
  /// The paper's values: default 12000 Pa / 0.495, crease 2000 Pa / 0.45, dorsal 6000 Pa;
  /// density 1000 kg/m³.
  static MaterialTable paper();
};
/// Reads {"default"|"palmar"|"dorsal"|"crease"|"crease:JOINT": {"E_Pa", "nu", "density"}}
/// over the paper's values. Throws hand::Error naming the file for an empty or unreadable
/// file, an unknown region or key, E <= 0 or above 1e9 Pa, nu outside (0, 0.5), density <= 0.
MaterialTable load_materials(const std::string& path, const rig::Skeleton& skeleton);

struct HandTetOptions {
  mesh::RemeshOptions skin;   ///< coarse_mm 2.5, fine_mm (crease) 0.5
  mesh::RepairOptions repair; ///< for skins that are not one closed oriented surface
  /// Fit the skin rigidly to the skin surface of HandTetInputs::mri first (reg::align_skin).
  bool align = false;
  double bone_mm = 2.5;       ///< bone remeshing target
  bool auto_creases = false;  ///< creases from the rig even when the skin has labels
  double crease_band_mm = 3.0;   ///< width of an automatic joint crease band
  double crease_depth_mm = 3.0;  ///< tets this close to a crease face are crease tissue
  double articular_mm = 2.5;     ///< joint-tet removal and sweep distance (paper: 2.5)
  double opposing_dot = -0.7;    ///< normals this opposed face each other across a joint
  double sweep_step_deg = 1.0;   ///< range-of-motion sweep step per DOF
  double attach_mm = 0.01;       ///< inner vertices this close to a bone are attached
  /// Inner vertices this close to a flexing joint's centre, on the side its flexion closes
  /// (palmar for the fingers), are left free to slide: the crease tissue between two
  /// phalanges that flex together has somewhere to go (0: off, the paper's constraints).
  double flexion_release_mm = 0;
  TetgenOptions tetgen;
  /// TetGen -m: the surfaces' edge lengths as the interior's size field (finer under the
  /// creases). Off by default: on the 1.5 mm phantom it gives 256k tets against 141k.
  bool size_field = false;
  MaterialTable materials = MaterialTable::paper();
};

struct HandTetInputs {
  TriMesh skin;                ///< world mm; face_labels optional (see kInputCrease)
  std::vector<TriMesh> bones;  ///< per skeleton bone, neutral full bone (empty: absent)
  rig::Skeleton skeleton;
  rig::Rig rig;
  std::string skin_path, bones_dir, rig_path;  ///< for messages
  Volume mri;                  ///< the neutral scan, for HandTetOptions::align
  std::string mri_path;
};

/// A tet vertex attached to a bone: its neutral position moves rigidly with the bone.
/// On the inner surface: the inner-surface triangle and barycentric coordinates of the
/// attachment point; nail vertices: triangle -1 (the point is the vertex itself).
struct Constraint {
  int vertex = -1, bone = -1, triangle = -1;
  Eigen::Vector3d barycentric = Eigen::Vector3d::Zero();
  Eigen::Vector3d point = Eigen::Vector3d::Zero();
  bool nail = false;
};

struct HandTets {
  TetMesh mesh;        ///< cell data material, E_Pa, nu, density; point data constrained
  TriMesh outer;       ///< remeshed skin, face_labels = creases.ply labels
  TriMesh inner;       ///< remeshed bones (union), face_labels = bone index
  std::vector<Constraint> constraints;
  nlohmann::json figures = nlohmann::json::object();  ///< tet/summary.json's figures
  std::map<std::string, double> seconds;              ///< per step
};

/// The whole stage: creases, skin and bone remeshing, the bone union, the
/// self-intersection check, TetGen, joint-tet removal, the range-of-motion sweep,
/// constraints and materials. Throws hand::Error (exit 2) for input it cannot use (a skin
/// that is open after repair or does not enclose the bones, a bone without a rig joint,
/// intersecting surfaces, NaN), hand::QualityError when the result fails its checks.
HandTets build_hand_tets(const HandTetInputs& inputs, const HandTetOptions& options);

/// Writes OUT/hand.vtu, hand.node/.ele (+ "veg", "msh" in formats), outer.obj, inner.obj,
/// creases.ply, constraints.json and summary.json, staged: all or nothing.
void write_hand_tets(const std::string& out_dir, const HandTets& tets, const rig::Skeleton& skeleton,
                     const std::vector<std::string>& formats);

// The steps, exposed for tests.

/// Reads the inputs: the skin (.ply keeps its face labels), BONES_DIR/<bone>.obj for every
/// skeleton bone (a missing one is left out with a warning), the rig and the skeleton
/// (empty: the default one). Throws hand::Error naming the file.
HandTetInputs read_hand_tet_inputs(const std::string& skin, const std::string& bones_dir, const std::string& rig,
                                   const std::string& skeleton);

/// Neighbouring fingers whose skins are one beyond their web: digits are chains of three
/// bones on flexing joints that end the skeleton (a finger's phalanges, the thumb's metacarpal
/// and phalanges), neighbours when their base joints lie within 25 mm. Per pair: the midpoints
/// between their bone axes at tenths of each bone, from the base out, tested inside `skin`;
/// {"digits": [a, b], "joined_mm", "first_bone_mm", "to": "bone fraction", "beyond_web"}, with
/// beyond_web when joined past 0.6 of the first bone (a real web reaches about half of it). The
/// tissue between such fingers is one, and tears when they move apart (build_hand_tets warns).
nlohmann::json joined_digits(const HandTetInputs& in, const mesh::MeshQuery& skin);

/// Automatic crease labels (kInputCrease / kInputPalm) of skin faces from the rig: a band of
/// `band_mm` across each MP, PIP, DIP and thumb joint on its flexion side (the side the
/// child moves to as it flexes), on skin nearest the joint's two bones; and the distal and
/// proximal palm lines, bands of 2 mm at 0.25 and 0.42 metacarpal lengths proximal of the
/// MP joints II-V on the palmar side.
Eigen::VectorXi auto_creases(const TriMesh& skin, const std::vector<TriMesh>& bones, const rig::Skeleton& skeleton,
                             const rig::Rig& rig, double band_mm);

/// Per bone, the unit dorsal direction (the opposite of where its joint's flexion moves it;
/// bones without a flexing joint take their child joint's, carpals the mean of MP II-V).
std::vector<Eigen::Vector3d> dorsal_directions(const std::vector<TriMesh>& bones, const rig::Skeleton& skeleton,
                                               const rig::Rig& rig);

/// Tets whose centroid lies inside the convex hull of each joint's facing articular
/// triangles (the paper's Fig. 12), tets that bridge the joint (all four corners on the two
/// bones' inner surfaces, both bones touched), and tets that contain the midpoint between an
/// articular face's centroid or corner and the parent. Mesh vertex inner_offset + k is inner
/// vertex k (TetGen keeps the complex's vertices first). Returns per tet true = remove;
/// `figures` per joint: tets removed, and of the midpoints between the edge midpoints of the
/// child's articular faces and the parent (the middle of the gap; other samples than those
/// the removal used) how many a kept tet still contains.
std::vector<char> joint_tets(const TetMesh& mesh, const TriMesh& inner, int inner_offset,
                             const rig::Skeleton& skeleton, const HandTetOptions& options,
                             nlohmann::json* figures);

/// The swept articular region U: per inner-surface vertex, true when a parent triangle it
/// belongs to (a corner or its centroid) comes within articular_mm of the child's inner-
/// surface triangles anywhere in the joint's range of motion (sweep_step_deg steps; a grid
/// for 2 DOFs).
std::vector<char> swept_articular_vertices(const TriMesh& inner, const std::vector<TriMesh>& bones,
                                           const rig::Skeleton& skeleton, const rig::Rig& rig,
                                           const HandTetOptions& options, nlohmann::json* figures);

}  // namespace hand::tet
