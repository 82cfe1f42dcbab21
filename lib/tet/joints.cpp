// Joint-tet removal (the paper's Fig. 12) and the range-of-motion sweep that finds where
// the tissue must slide over a joint instead of sticking to the bone.
#include <tbb/parallel_for.h>

#include <Eigen/Dense>
#include <cmath>

#include "hand/core/error.h"
#include "hand/core/progress.h"
#include "hand/mesh/boolean.h"
#include "hand/mesh/mesh_query.h"
#include "face_geometry.h"
#include "hand/tet/hand_tets.h"

namespace hand::tet {
namespace {

using detail::face_centroid;
using detail::face_normal;



// The inner faces of one bone as a mesh of their own, with the map back to inner faces.
struct BoneFaces {
  std::vector<int> faces;
  std::unique_ptr<mesh::MeshQuery> query;
  BoneFaces(const TriMesh& inner, int bone) {
    for (Eigen::Index f = 0; f < inner.F.rows(); ++f)
      if (inner.face_labels[f] == bone) faces.push_back(static_cast<int>(f));
    if (faces.empty()) return;
    Eigen::MatrixXi F(faces.size(), 3);
    for (std::size_t i = 0; i < faces.size(); ++i) F.row(i) = inner.F.row(faces[i]);
    query = std::make_unique<mesh::MeshQuery>(inner.V, F, "inner surface of bone " + std::to_string(bone));
  }
  // The inner face nearest p, and its distance.
  std::pair<int, double> nearest(const Eigen::Vector3d& p) const {
    const mesh::ClosestPoint c = query->closest(p);
    return {faces[c.face], c.distance};
  }
  Eigen::Vector3d nearest_point(const Eigen::Vector3d& p) const { return query->closest(p).point; }
};

// The facing articular triangles of a joint: the child's within `reach` of the parent with
// opposing normals, and the parent faces nearest their corners (also opposing).
void articular_faces(const TriMesh& inner, const BoneFaces& parent, const BoneFaces& child,
                     const HandTetOptions& o, std::vector<int>& s_child, std::vector<int>& s_parent) {
  for (int f : child.faces) {
    const auto [pf, d] = parent.nearest(face_centroid(inner, f));
    const Eigen::Vector3d n = face_normal(inner, f);
    if (d > o.articular_mm || n.dot(face_normal(inner, pf)) > o.opposing_dot) continue;
    s_child.push_back(f);
    for (int k = 0; k < 3; ++k) {
      const auto [qf, dq] = parent.nearest(inner.V.row(inner.F(f, k)).transpose());
      if (dq <= o.articular_mm && n.dot(face_normal(inner, qf)) <= o.opposing_dot) s_parent.push_back(qf);
    }
  }
}

}  // namespace

namespace {

// Whether p lies in tet t (barycentric coordinates all >= 0).
bool in_tet(const TetMesh& m, Eigen::Index t, const Eigen::Vector3d& p) {
  const Eigen::Vector3d a = m.V.row(m.T(t, 0));
  Eigen::Matrix3d M;
  M << m.V.row(m.T(t, 1)).transpose() - a, m.V.row(m.T(t, 2)).transpose() - a, m.V.row(m.T(t, 3)).transpose() - a;
  const Eigen::Vector3d l = M.partialPivLu().solve(p - a);
  return l.minCoeff() >= -1e-9 && l.sum() <= 1 + 1e-9;
}

// Midpoints between points of the child's articular faces and the parent: the middle of the
// gap. The points: each face's centroid and corners, or (edges) its edge midpoints.
std::vector<Eigen::Vector3d> gap_points(const TriMesh& inner, const BoneFaces& parent, const std::vector<int>& sc,
                                        bool edges) {
  std::vector<Eigen::Vector3d> out;
  for (int f : sc) {
    const Eigen::Vector3d a = inner.V.row(inner.F(f, 0)), b = inner.V.row(inner.F(f, 1)), c = inner.V.row(inner.F(f, 2));
    const std::vector<Eigen::Vector3d> on =
        edges ? std::vector<Eigen::Vector3d>{(a + b) / 2, (b + c) / 2, (c + a) / 2}
              : std::vector<Eigen::Vector3d>{(a + b + c) / 3, a, b, c};
    for (const Eigen::Vector3d& p : on) out.push_back(0.5 * (p + parent.nearest_point(p)));
  }
  return out;
}

// How many of the points some kept tet near them contains; with `take`, those tets are
// marked for removal.
int covered(const TetMesh& m, const Eigen::MatrixXd& C, std::vector<char>& remove,
            const std::vector<Eigen::Vector3d>& pts, bool take = false) {
  if (pts.empty()) return 0;
  Eigen::Vector3d lo = pts[0], hi = pts[0];
  for (const auto& p : pts) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
  lo.array() -= 5.0;
  hi.array() += 5.0;
  std::vector<Eigen::Index> near;
  for (Eigen::Index t = 0; t < C.rows(); ++t)
    if (!remove[t] && (C.row(t).transpose().array() >= lo.array()).all() && (C.row(t).transpose().array() <= hi.array()).all())
      near.push_back(t);
  int n = 0;
  for (const auto& p : pts)
    for (Eigen::Index t : near)
      if (!remove[t] && in_tet(m, t, p)) {
        ++n;
        if (take) remove[t] = 1;
        break;
      }
  return n;
}

}  // namespace

std::vector<char> joint_tets(const TetMesh& mesh, const TriMesh& inner, int inner_offset, const rig::Skeleton& S,
                             const HandTetOptions& o, nlohmann::json* figures) {
  const Eigen::Index nt = mesh.T.rows();
  Eigen::MatrixXd C(nt, 3);
  for (Eigen::Index t = 0; t < nt; ++t)
    C.row(t) = (mesh.V.row(mesh.T(t, 0)) + mesh.V.row(mesh.T(t, 1)) + mesh.V.row(mesh.T(t, 2)) +
                mesh.V.row(mesh.T(t, 3))) / 4.0;
  std::vector<char> remove(nt, 0);
  // The bone of each mesh vertex on the inner surface (-1 elsewhere).
  std::vector<int> bone_of(mesh.V.rows(), -1);
  for (Eigen::Index f = 0; f < inner.F.rows(); ++f)
    for (int k = 0; k < 3; ++k) bone_of[inner_offset + inner.F(f, k)] = inner.face_labels[f];
  for (const auto& j : S.joints) {
    const BoneFaces parent(inner, j.parent), child(inner, j.child);
    int removed = 0;
    std::vector<Eigen::Vector3d> gaps;
    if (parent.query && child.query) {
      std::vector<int> sc, sp;
      articular_faces(inner, parent, child, o, sc, sp);
      gaps = gap_points(inner, parent, sc, true);  // for the figure: not the ones removed by
      // Tets straddling the hull that still hold the middle of the gap at a face's centre or corners.
      removed += covered(mesh, C, remove, gap_points(inner, parent, sc, false), true);
      std::vector<int> corners;
      for (const auto* list : {&sc, &sp})
        for (int f : *list)
          for (int k = 0; k < 3; ++k) corners.push_back(inner.F(f, k));
      Eigen::MatrixXd P(corners.size(), 3);
      for (std::size_t i = 0; i < corners.size(); ++i) P.row(i) = inner.V.row(corners[i]);
      const Eigen::MatrixXd H = mesh::convex_hull_planes(P);
      if (H.rows() > 0) {
        const Eigen::Vector3d lo = P.colwise().minCoeff(), hi = P.colwise().maxCoeff();
        for (Eigen::Index t = 0; t < nt; ++t) {
          const Eigen::Vector3d c = C.row(t);
          if ((c.array() < lo.array()).any() || (c.array() > hi.array()).any()) continue;
          if (((H.leftCols<3>() * c).array() + H.col(3).array()).maxCoeff() <= 1e-9 && !remove[t]) {
            remove[t] = 1;
            ++removed;
          }
        }
      }
    }
    // Tets that bridge the gap: every corner on one of the two bones, both bones touched.
    for (Eigen::Index t = 0; t < nt; ++t) {
      int parent_corners = 0, child_corners = 0;
      for (int k = 0; k < 4; ++k) {
        const int b = bone_of[mesh.T(t, k)];
        parent_corners += b == j.parent;
        child_corners += b == j.child;
      }
      if (parent_corners > 0 && child_corners > 0 && parent_corners + child_corners == 4 && !remove[t]) {
        remove[t] = 1;
        ++removed;
      }
    }
    if (figures)
      (*figures)[j.name] = {{"removed", removed},
                            {"gap_samples", gaps.size()},
                            {"gap_samples_in_tets", covered(mesh, C, remove, gaps)}};
  }
  return remove;
}

namespace {

// The angles of a joint's sweep: a 1-degree (step) grid over its range; one sample for 0 DOF.
std::vector<Eigen::VectorXd> sweep_samples(const rig::RigJoint& rj, double step, int& row_length) {
  std::vector<Eigen::VectorXd> out;
  row_length = 1;
  if (rj.dofs == 0) {
    out.emplace_back(0);
    return out;
  }
  auto values = [&](int d) {
    std::vector<double> v;
    const double lo = rj.range_deg(d, 0), hi = rj.range_deg(d, 1);
    const int n = std::max(1, static_cast<int>(std::ceil((hi - lo) / step - 1e-9)));
    for (int i = 0; i <= n; ++i) v.push_back(lo + (hi - lo) * i / n);
    return v;
  };
  const std::vector<double> a = values(0);
  row_length = static_cast<int>(a.size());
  const std::vector<double> b = rj.dofs == 2 ? values(1) : std::vector<double>{0.0};
  for (double y : b)
    for (double x : a) {
      Eigen::VectorXd q(rj.dofs);
      q[0] = x;
      if (rj.dofs == 2) q[1] = y;
      out.push_back(q);
    }
  return out;
}

}  // namespace

std::vector<char> swept_articular_vertices(const TriMesh& inner, const std::vector<TriMesh>& bones,
                                           const rig::Skeleton& S, const rig::Rig& rig, const HandTetOptions& o,
                                           nlohmann::json* figures) {
  std::vector<char> in_u(inner.V.rows(), 0);
  nlohmann::json fig = nlohmann::json::object();
  const double step_rad = o.sweep_step_deg * M_PI / 180.0;
  for (const auto& j : S.joints) {
    Timer timer;
    const int r = rig.joint_index(j.name);
    if (r < 0 || bones[j.child].F.rows() == 0) continue;
    // The child's coarse (inner-surface) triangles, as the paper sweeps B_coarse.
    const BoneFaces child_faces(inner, j.child);
    if (!child_faces.query) continue;
    const rig::RigJoint& rj = rig.joints[r];
    int row = 1;
    const std::vector<Eigen::VectorXd> q = sweep_samples(rj, o.sweep_step_deg, row);
    std::vector<rig::Rigid> inv(q.size());
    for (std::size_t s = 0; s < q.size(); ++s) inv[s] = rj.motion(q[s]).inverse();
    const mesh::MeshQuery& child = *child_faces.query;
    std::vector<int> faces;
    for (Eigen::Index f = 0; f < inner.F.rows(); ++f)
      if (inner.face_labels[f] == j.parent) faces.push_back(static_cast<int>(f));
    const Eigen::Vector3d centre = rj.dofs > 0 ? rj.center : Eigen::Vector3d(bones[j.child].V.colwise().mean());
    std::vector<char> hit(faces.size(), 0);
    std::vector<long> queries(faces.size(), 0);
    tbb::parallel_for(std::size_t(0), faces.size(), [&](std::size_t fi) {
      const int f = faces[fi];
      Eigen::Vector3d pts[4] = {face_centroid(inner, f), inner.V.row(inner.F(f, 0)), inner.V.row(inner.F(f, 1)),
                                inner.V.row(inner.F(f, 2))};
      for (const Eigen::Vector3d& p : pts) {
        // A step in either DOF moves the child by at most |p - c| per radian (plus the
        // residuals' drift), so a distance d bounds the samples around it: (d - reach) / move
        // steps along the row are ruled out, and the next row inherits d - move per step.
        const double move = step_rad * ((p - centre).norm() + 5.0) + 0.05;
        std::vector<double> bound(row, -1.0);
        for (std::size_t first = 0; first < q.size(); first += row) {
          std::vector<double> next(row, -1.0);
          for (int i = 0; i < row;) {
            if (bound[i] >= o.articular_mm) {
              next[i] = std::max(next[i], bound[i] - move);
              ++i;
              continue;
            }
            const double d = child.distance(inv[first + i] * p);
            ++queries[fi];
            if (d < o.articular_mm) {
              hit[fi] = 1;
              return;
            }
            const int skip = static_cast<int>((d - o.articular_mm) / move);
            for (int m = 0; m <= skip && i + m < row; ++m) next[i + m] = std::max(next[i + m], d - (m + 1) * move);
            i += skip + 1;
          }
          bound.swap(next);
        }
      }
    });
    int faces_in_u = 0;
    long total = 0;
    for (std::size_t i = 0; i < faces.size(); ++i) {
      total += queries[i];
      if (!hit[i]) continue;
      ++faces_in_u;
      for (int k = 0; k < 3; ++k) in_u[inner.F(faces[i], k)] = 1;
    }
    fig[j.name] = {{"samples", q.size()}, {"parent_faces_in_region", faces_in_u}, {"distance_queries", total},
                   {"seconds", timer.seconds()}};
  }
  if (figures) *figures = fig;
  return in_u;
}

}  // namespace hand::tet
