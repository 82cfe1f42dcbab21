#pragma once
// hsurf's steps (issue 4): which label maps to mesh and where their meshes go, reading and
// naming their labels, the figures of each bone, the distance to reference meshes, and the
// staged write of every set.
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "hand/io/mesh_io.h"
#include "hand/io/volume.h"
#include "hand/mesh/surface_distance.h"
#include "hand/rig/skeleton.h"
#include "hand/seg/label_surface.h"

namespace hand::seg {

/// One label map to mesh, where its meshes go, and what became of it.
struct SurfaceJob {
  std::string input;    ///< label map
  std::string out_dir;  ///< <bone>.obj land here
  std::string key;      ///< name in the summary: "cancellous", "full" or "labels"
  std::string compare;  ///< optional folder of reference meshes <bone>.obj
  Volume labels;                   ///< load_surface_job()
  std::vector<int> ids;            ///< bone labels present (>= 2)
  std::vector<std::string> names;  ///< like ids: the skeleton's bone name, else "label_ID"
  std::vector<TriMesh> meshes;               ///< like ids (label_surfaces)
  std::vector<LabelSurfaceSummary> sums;     ///< like ids
  std::vector<bool> compared;                ///< like ids: a reference mesh was found
  std::vector<mesh::SurfaceDistance> distances;  ///< like ids, where compared
};

/// The jobs of a subject's pose (subject folder layout): seg/POSE-cancellous.nii.gz ->
/// bones/POSE/cancellous/, and for p00 seg/p00-full.nii.gz -> bones/p00/full/; with `truth`
/// compared with truth/bones/POSE/MODE/. A missing map is skipped (logged); throws
/// hand::Error naming the stage that makes them when neither is there, or for no such folder.
std::vector<SurfaceJob> subject_surface_jobs(const std::string& dir, const std::string& pose,
                                             bool truth);

/// Reads job.input, checks that it is a label map and names its labels (>= 2) after the
/// skeleton's bones; a label of no bone is written as label_ID.obj (warned). Throws
/// hand::Error naming the file for no bone label, or more than 64 unknown labels (an
/// integer-typed scan, not a label map).
void load_surface_job(SurfaceJob& job, const rig::Skeleton& skeleton);

/// job.compared and job.distances: each meshed bone against job.compare/<bone>.obj (a missing
/// reference is warned about and left out). Nothing when job.compare is empty.
void compare_surfaces(SurfaceJob& job);

/// The figures of bone `b` of a job: status, voxels, sizes, closedness, seconds, and the
/// distances when compared.
nlohmann::json surface_figures(const SurfaceJob& job, std::size_t b);

/// Every job's meshes into a staging folder beside its out_dir, then all moved into place
/// (files already in an out_dir stay); a failure leaves no new file or folder. A bone
/// without a mesh is warned about and not written.
void write_surface_jobs(const std::vector<SurfaceJob>& jobs);

}  // namespace hand::seg
