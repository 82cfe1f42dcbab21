#include "hand/sim/contact.h"

#include <flann/flann.hpp>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <mutex>

#include "hand/core/error.h"
#include "hand/mesh/mesh_query.h"
#include "hand/sim/embed.h"

namespace hand::sim {
namespace {

// A vertex and a face are in contact only when their normals are at least this far from
// agreeing (cos of 120 degrees apart: -0.5): pads in opposition, the sides of a closed fold.
constexpr double kFacingCos = 0.5;

// A free vertex less than this inside a bone at rest lies on its surface (mm).
constexpr double kOnSurfaceMm = 1e-3;

// The per-thread penalty lists of a parallel search, joined in vertex order (deterministic).
struct Found {
  int vertex;
  PlanePenalty penalty;
  double depth;
  int surface = -1;  // the bone (BoneCollider)
};

ContactReport join(std::vector<Found>& found, std::vector<PlanePenalty>& out) {
  std::sort(found.begin(), found.end(), [](const Found& a, const Found& b) { return a.vertex < b.vertex; });
  ContactReport r;
  for (const Found& f : found) {
    out.push_back(f.penalty);
    ++r.contacts;
    if (f.depth > r.max_depth_mm) r.max_depth_mm = f.depth, r.deepest_vertex = f.vertex, r.deepest_surface = f.surface;
  }
  return r;
}

}  // namespace

double penetration(const PlanePenalty& c, const Eigen::Vector3d& x) {
  return std::max(0.0, (c.point - x).dot(c.normal));
}

Eigen::Vector3d closest_on_triangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                    const Eigen::Vector3d& c) {
  const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return a;
  const Eigen::Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return a + d1 / (d1 - d3) * ab;
  const Eigen::Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return a + d2 / (d2 - d6) * ac;
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) return b + (d4 - d3) / ((d4 - d3) + (d5 - d6)) * (c - b);
  const double denom = 1 / (va + vb + vc);
  return a + ab * (vb * denom) + ac * (vc * denom);
}

Eigen::MatrixXi skin_faces(const Eigen::MatrixXi& T, const std::vector<char>& bone_vertex) {
  const Eigen::MatrixXi B = boundary_faces(T);
  std::vector<int> keep;
  for (int f = 0; f < B.rows(); ++f) {
    bool inner = true;
    for (int k = 0; k < 3; ++k) inner = inner && bone_vertex[static_cast<std::size_t>(B(f, k))];
    if (!inner) keep.push_back(f);
  }
  Eigen::MatrixXi S(static_cast<Eigen::Index>(keep.size()), 3);
  for (std::size_t i = 0; i < keep.size(); ++i) S.row(static_cast<Eigen::Index>(i)) = B.row(keep[i]);
  return S;
}

// ---------------------------------------------------------------- bones

struct BoneCollider::Impl {
  struct Bone {
    int index;
    std::unique_ptr<mesh::MeshQuery> query;  // neutral frame
    Eigen::AlignedBox3d box;
  };
  std::vector<Bone> bones;
  std::vector<int> free;
  std::vector<std::vector<int>> inside_at_rest;  // per free vertex: bones it is inside at rest

  // Whether q (in bone b's neutral frame) is inside it.
  static bool inside(const Bone& b, const Eigen::Vector3d& q) { return b.box.contains(q) && b.query->inside(q); }
};

BoneCollider::BoneCollider(const TriMesh& inner, int num_bones, std::vector<char> free, const Eigen::MatrixXd& rest)
    : impl_(new Impl) {
  std::vector<std::vector<int>> faces(static_cast<std::size_t>(num_bones));
  for (int f = 0; f < inner.F.rows(); ++f) {
    const int b = inner.face_labels.size() ? inner.face_labels[f] : -1;
    if (b < 0 || b >= num_bones)
      throw Error("bone surfaces: face " + std::to_string(f) + " has bone label " + std::to_string(b) +
                  ", not one of the skeleton's " + std::to_string(num_bones) + " bones");
    faces[static_cast<std::size_t>(b)].push_back(f);
  }
  for (int b = 0; b < num_bones; ++b) {
    const auto& list = faces[static_cast<std::size_t>(b)];
    if (list.empty()) continue;
    Eigen::MatrixXi F(static_cast<Eigen::Index>(list.size()), 3);
    Impl::Bone bone{b, nullptr, {}};
    for (std::size_t i = 0; i < list.size(); ++i) {
      F.row(static_cast<Eigen::Index>(i)) = inner.F.row(list[i]);
      for (int k = 0; k < 3; ++k) bone.box.extend(inner.V.row(inner.F(list[i], k)).transpose());
    }
    bone.query = std::make_unique<mesh::MeshQuery>(inner.V, F, "bone surface " + std::to_string(b));
    impl_->bones.push_back(std::move(bone));
  }
  for (std::size_t v = 0; v < free.size(); ++v)
    if (free[v]) impl_->free.push_back(static_cast<int>(v));
  // A free vertex inside a bone at rest has not entered it: it lies where that bone's part of
  // the bones' union is an open surface (bones that touch), whose inside test is meaningless,
  // or where coarse meshes overlap. Measured on a 1.2 mm subject meshed at 4 mm: tissue 1.24 mm
  // "inside" at rest, and the penalties held the rest frame at |g| 1664 N.
  impl_->inside_at_rest.resize(impl_->free.size());
  if (rest.rows() == 0) return;
  if (rest.rows() != static_cast<Eigen::Index>(free.size()) || rest.cols() != 3)
    throw Error("bone contact: " + std::to_string(rest.rows()) + " rest positions for " + std::to_string(free.size()) +
                " vertices");
  // Vertices on a bone's surface (the sliding ones of a joint) are inside by rounding: kept.
  tbb::parallel_for(std::size_t(0), impl_->free.size(), [&](std::size_t i) {
    const Eigen::Vector3d x = rest.row(impl_->free[i]).transpose();
    for (const Impl::Bone& b : impl_->bones)
      if (Impl::inside(b, x) && b.query->closest(x).distance > kOnSurfaceMm) impl_->inside_at_rest[i].push_back(b.index);
  });
}

int BoneCollider::inside_at_rest() const {
  int n = 0;
  for (const auto& l : impl_->inside_at_rest) n += !l.empty();
  return n;
}

BoneCollider::~BoneCollider() = default;
BoneCollider::BoneCollider(BoneCollider&&) noexcept = default;

ContactReport BoneCollider::detect(const Eigen::MatrixXd& X, const std::vector<rig::Rigid>& bones, double stiffness,
                                   std::vector<PlanePenalty>& out) const {
  tbb::enumerable_thread_specific<std::vector<Found>> local;
  tbb::parallel_for(std::size_t(0), impl_->free.size(), [&](std::size_t i) {
    const int v = impl_->free[i];
    const Eigen::Vector3d x = X.row(v).transpose();
    Found deepest{v, {}, 0};
    const std::vector<int>& ignored = impl_->inside_at_rest[i];
    for (const Impl::Bone& b : impl_->bones) {
      if (std::find(ignored.begin(), ignored.end(), b.index) != ignored.end()) continue;
      const rig::Rigid& M = bones.at(static_cast<std::size_t>(b.index));
      const Eigen::Vector3d q = M.inverse() * x;  // in the bone's neutral frame
      if (!Impl::inside(b, q)) continue;
      const mesh::ClosestPoint c = b.query->closest(q);
      if (c.distance <= deepest.depth) continue;
      const Eigen::Vector3d n = M.linear() * (c.point - q) / std::max(c.distance, 1e-300);
      deepest = {v, {v, M * c.point, n, stiffness}, c.distance, b.index};
    }
    if (deepest.depth > 0) local.local().push_back(deepest);
  });
  std::vector<Found> found;
  for (auto& l : local) found.insert(found.end(), l.begin(), l.end());
  return join(found, out);
}

// ---------------------------------------------------------------- skin

struct SkinCollider::Impl {
  Eigen::MatrixXd rest;              // skin vertices' rest positions
  std::vector<int> vertex;           // skin vertex -> tet vertex
  Eigen::MatrixXi F;                 // skin faces, in skin vertex indices
  std::vector<std::vector<int>> faces_of;  // skin vertex -> incident faces
  double exclusion2 = 64, search = 3, max_depth = 1;
};

SkinCollider::SkinCollider(const Eigen::MatrixXd& V_rest, const Eigen::MatrixXi& skin, double exclusion_mm,
                           double search_mm, double max_depth_mm)
    : impl_(new Impl) {
  std::vector<int> local(static_cast<std::size_t>(V_rest.rows()), -1);
  impl_->F.resize(skin.rows(), 3);
  for (int f = 0; f < skin.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      int& l = local[static_cast<std::size_t>(skin(f, k))];
      if (l < 0) {
        l = static_cast<int>(impl_->vertex.size());
        impl_->vertex.push_back(skin(f, k));
      }
      impl_->F(f, k) = l;
    }
  impl_->rest.resize(static_cast<Eigen::Index>(impl_->vertex.size()), 3);
  for (std::size_t i = 0; i < impl_->vertex.size(); ++i) impl_->rest.row(static_cast<Eigen::Index>(i)) = V_rest.row(impl_->vertex[i]);
  impl_->faces_of.resize(impl_->vertex.size());
  for (int f = 0; f < impl_->F.rows(); ++f)
    for (int k = 0; k < 3; ++k) impl_->faces_of[static_cast<std::size_t>(impl_->F(f, k))].push_back(f);
  impl_->exclusion2 = exclusion_mm * exclusion_mm;
  impl_->search = search_mm;
  impl_->max_depth = max_depth_mm;
}

SkinCollider::~SkinCollider() = default;
SkinCollider::SkinCollider(SkinCollider&&) noexcept = default;

ContactReport SkinCollider::detect(const Eigen::MatrixXd& X, double stiffness, std::vector<PlanePenalty>& out) const {
  const Impl& m = *impl_;
  const std::size_t n = m.vertex.size();
  std::vector<double> rows(3 * n);
  for (std::size_t i = 0; i < n; ++i)
    for (int k = 0; k < 3; ++k) rows[3 * i + k] = X(m.vertex[i], k);
  flann::Matrix<double> data(rows.data(), n, 3);
  flann::KDTreeSingleIndex<flann::L2_Simple<double>> index(data, flann::KDTreeSingleIndexParams(10));
  index.buildIndex();
  auto x_of = [&](int s) { return Eigen::Vector3d(rows[3 * s], rows[3 * s + 1], rows[3 * s + 2]); };
  auto vertex_normal = [&](int s) {
    Eigen::Vector3d nsum = Eigen::Vector3d::Zero();  // area-weighted
    for (int f : m.faces_of[static_cast<std::size_t>(s)])
      nsum += (x_of(m.F(f, 1)) - x_of(m.F(f, 0))).cross(x_of(m.F(f, 2)) - x_of(m.F(f, 0)));
    return Eigen::Vector3d(nsum.normalized());
  };
  tbb::enumerable_thread_specific<std::vector<Found>> local;
  struct Folded {
    int vertices = 0;
    double deepest = 0;
  };
  tbb::enumerable_thread_specific<Folded> passed;
  tbb::parallel_for(std::size_t(0), n, [&](std::size_t i) {
    const Eigen::Vector3d x = x_of(static_cast<int>(i));
    Eigen::Vector3d nx = Eigen::Vector3d::Zero();  // the vertex's normal, once a face is behind it
    flann::Matrix<double> q(const_cast<double*>(rows.data() + 3 * i), 1, 3);
    std::vector<std::vector<int>> idx;
    std::vector<std::vector<double>> d2;
    flann::SearchParams sp;
    sp.cores = 1;
    index.radiusSearch(q, idx, d2, static_cast<float>(m.search * m.search), sp);
    Found deepest{m.vertex[i], {}, 0};
    double folded = 0;
    for (int u : idx[0]) {
      if ((m.rest.row(u) - m.rest.row(static_cast<Eigen::Index>(i))).squaredNorm() < m.exclusion2) continue;
      for (int f : m.faces_of[static_cast<std::size_t>(u)]) {
        bool near = false;
        for (int k = 0; k < 3; ++k)
          near = near || (m.rest.row(m.F(f, k)) - m.rest.row(static_cast<Eigen::Index>(i))).squaredNorm() < m.exclusion2;
        if (near) continue;
        const Eigen::Vector3d a = x_of(m.F(f, 0)), b = x_of(m.F(f, 1)), c = x_of(m.F(f, 2));
        const Eigen::Vector3d normal = (b - a).cross(c - a);
        if (normal.norm() <= 0) continue;
        const Eigen::Vector3d nn = normal.normalized(), p = closest_on_triangle(x, a, b, c);
        const double s = (x - p).dot(nn), d = (x - p).norm();
        // Behind the face, and in front of it rather than beside it.
        if (s >= 0 || -s < 0.5 * d || d > m.search || d <= deepest.depth) continue;
        // Two sheets pressed together face each other; a vertex whose own normal agrees with
        // the face's lies in one buckled sheet (the wrinkles of a flexion crease), not in contact.
        if (nx.isZero()) nx = vertex_normal(static_cast<int>(i));
        if (nx.dot(nn) > -kFacingCos) continue;
        if (d > m.max_depth) {  // folded through, not pressed: reported, not pushed
          folded = std::max(folded, d);
          continue;
        }
        deepest = {m.vertex[i], {m.vertex[i], p, nn, stiffness}, d};
      }
    }
    if (deepest.depth > 0) local.local().push_back(deepest);
    if (folded > 0) {
      Folded& p = passed.local();
      p.deepest = std::max(p.deepest, folded);
      ++p.vertices;
    }
  });
  std::vector<Found> found;
  for (auto& l : local) found.insert(found.end(), l.begin(), l.end());
  ContactReport r = join(found, out);
  for (const Folded& p : passed) {
    r.passed += p.vertices;
    r.max_passed_mm = std::max(r.max_passed_mm, p.deepest);
  }
  return r;
}

}  // namespace hand::sim
