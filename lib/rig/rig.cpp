#include "hand/rig/rig.h"

#include <algorithm>
#include <cmath>
#include <set>

#include "hand/core/error.h"
#include "hand/io/json.h"

using nlohmann::json;

namespace hand::rig {

namespace {

constexpr double kDegToRad = M_PI / 180.0;
constexpr double kRadToDeg = 180.0 / M_PI;
// How far from unit length an axis or quaternion in a file may be before it is rejected
// (within it, it is normalised: files written with fewer digits stay loadable).
constexpr double kUnitTolerance = 1e-3;
// Largest |a . b| accepted for the two axes of a 2-DOF joint.
constexpr double kOrthogonalTolerance = 1e-3;

int coefficient_count(Eigen::Index dofs) { return dofs == 1 ? 3 : dofs == 2 ? 6 : -1; }

double evaluate(const Eigen::VectorXd& c, const Eigen::VectorXd& q) {
  if (q.size() == 1) return c[0] + q[0] * (c[1] + c[2] * q[0]);
  return c[0] + c[1] * q[0] + c[2] * q[1] + c[3] * q[0] * q[0] + c[4] * q[0] * q[1] +
         c[5] * q[1] * q[1];
}

Eigen::VectorXd gradient(const Eigen::VectorXd& c, const Eigen::VectorXd& q) {
  Eigen::VectorXd g(q.size());
  if (q.size() == 1) {
    g[0] = c[1] + 2 * c[2] * q[0];
  } else {
    g[0] = c[1] + 2 * c[3] * q[0] + c[4] * q[1];
    g[1] = c[2] + c[4] * q[0] + 2 * c[5] * q[1];
  }
  return g;
}

// Sizes that motion() relies on; a rig built in code can get them wrong, a loaded one cannot.
void check_joint(const RigJoint& j, const Eigen::VectorXd& q) {
  const std::string where = "joint '" + j.name + "'";
  if (j.dofs < 0 || j.dofs > 2)
    throw Error(where, "has " + std::to_string(j.dofs) + " DOFs; a joint has 0, 1 or 2");
  if (q.size() != j.dofs)
    throw Error(where, "needs " + std::to_string(j.dofs) + " angles, got " +
                           std::to_string(q.size()));
  if (j.dofs == 0) return;
  if (j.sampled_deg.rows() != 0 && j.sampled_deg.rows() != j.dofs)
    throw Error(where, "sampled range has " + std::to_string(j.sampled_deg.rows()) +
                           " rows for " + std::to_string(j.dofs) + " DOFs");
  const int n = coefficient_count(j.dofs);
  for (int k = 0; k < 3; ++k)
    if ((j.residual_translation[k].c.size() != 0 && j.residual_translation[k].c.size() != n) ||
        (j.residual_rotation[k].c.size() != 0 && j.residual_rotation[k].c.size() != n))
      throw Error(where, "residual polynomials need " + std::to_string(n) +
                             " coefficients (or none)");
}

}  // namespace

// ---------------------------------------------------------------------------------------
// Evaluation

double Quadratic::value(const Eigen::VectorXd& q, const Eigen::MatrixX2d& box) const {
  if (c.size() == 0) return 0;
  if (c.size() != coefficient_count(q.size()))
    throw Error("residual polynomial", std::to_string(c.size()) + " coefficients for " +
                                           std::to_string(q.size()) + " angles");
  if (box.rows() == 0) return evaluate(c, q);
  if (box.rows() != q.size())
    throw Error("residual polynomial", "sampled box has " + std::to_string(box.rows()) +
                                           " rows for " + std::to_string(q.size()) + " angles");
  Eigen::VectorXd qc = q;
  for (Eigen::Index i = 0; i < q.size(); ++i)
    if (box(i, 0) <= box(i, 1)) qc[i] = std::clamp(q[i], box(i, 0), box(i, 1));
  // A plain loop: at most two terms, and GCC 12 misreads Eigen's packet dot here.
  const Eigen::VectorXd g = gradient(c, qc);
  double v = evaluate(c, qc);
  for (Eigen::Index i = 0; i < q.size(); ++i) v += g[i] * (q[i] - qc[i]);
  return v;
}

Eigen::Matrix3d RigJoint::rotation(const Eigen::VectorXd& q) const {
  check_joint(*this, q);
  if (dofs == 0) return Eigen::Matrix3d::Identity();
  Eigen::Matrix3d R = axis_rotation(axis_a, q[0]);
  if (dofs == 2) R = R * axis_rotation(axis_b, q[1]);
  return R;
}

Rigid RigJoint::motion(const Eigen::VectorXd& q, bool with_residuals) const {
  check_joint(*this, q);
  if (dofs == 0) return offset;
  Eigen::Matrix3d R = rotation(q);
  Eigen::Vector3d xres = Eigen::Vector3d::Zero();
  if (with_residuals) {
    Eigen::Vector3d euler;
    for (int k = 0; k < 3; ++k) {
      xres[k] = residual_translation[k].value(q, sampled_deg);
      euler[k] = residual_rotation[k].value(q, sampled_deg);
    }
    R = euler_xyz(euler) * R;
  }
  Rigid M = Rigid::Identity();
  M.linear() = R;
  M.translation() = center - R * center + xres;
  return M;
}

ResidualExtent residual_extent(const RigJoint& j, const Eigen::MatrixX2d& box, int samples) {
  ResidualExtent e;
  if (j.dofs == 0 || box.rows() != j.dofs || samples < 2) return e;
  for (int a = 0; a < samples; ++a)
    for (int b = 0; b < (j.dofs == 2 ? samples : 1); ++b) {
      Eigen::VectorXd q(j.dofs);
      for (int d = 0; d < j.dofs; ++d)
        q[d] = box(d, 0) + (box(d, 1) - box(d, 0)) * (d == 0 ? a : b) / (samples - 1);
      Eigen::Vector3d x, r;
      for (int k = 0; k < 3; ++k) {
        x[k] = j.residual_translation[k].value(q, j.sampled_deg);
        r[k] = j.residual_rotation[k].value(q, j.sampled_deg);
      }
      e.mm = std::max(e.mm, x.norm());
      e.deg = std::max(e.deg, Eigen::AngleAxisd(euler_xyz(r)).angle() * kRadToDeg);
    }
  return e;
}

RigJoint rig_joint_of(const Skeleton& sk, const Joint& j) {
  RigJoint r;
  r.name = j.name;
  r.parent = sk.bones.at(j.parent).name;
  r.child = sk.bones.at(j.child).name;
  r.dofs = static_cast<int>(j.dofs.size());
  r.range_deg.resize(r.dofs, 2);
  for (int d = 0; d < r.dofs; ++d) {
    r.dof_names.push_back(j.dofs[d].name);
    r.range_deg.row(d) << j.dofs[d].min_deg, j.dofs[d].max_deg;
  }
  r.sampled_deg.resize(0, 2);
  return r;
}

int Rig::joint_index(const std::string& n) const {
  for (std::size_t i = 0; i < joints.size(); ++i)
    if (joints[i].name == n) return static_cast<int>(i);
  return -1;
}

std::vector<Rigid> forward_kinematics(const Skeleton& skeleton, const Rig& rig,
                                      const Angles& angles, const Rigid& root,
                                      bool with_residuals) {
  std::vector<Rigid> world(skeleton.bones.size(), Rigid::Identity());
  for (int b : skeleton.topological_order()) {
    const Bone& bone = skeleton.bones[b];
    if (bone.parent < 0) {
      world[b] = root;
      continue;
    }
    const int sj = skeleton.joint_of_child(b);
    if (sj < 0) {
      world[b] = world[bone.parent];
      continue;
    }
    const Joint& sk = skeleton.joints[sj];
    const int rj = rig.joint_index(sk.name);
    if (rj < 0) throw Error("rig has no joint '" + sk.name + "'");
    const RigJoint& joint = rig.joints[rj];
    if (joint.dofs != static_cast<int>(sk.dofs.size()))
      throw Error("rig joint '" + sk.name + "' has " + std::to_string(joint.dofs) +
                  " DOFs, the skeleton's has " + std::to_string(sk.dofs.size()));
    if (joint.parent != skeleton.bones[sk.parent].name || joint.child != bone.name)
      throw Error("rig joint '" + sk.name + "' connects '" + joint.parent + "' -> '" +
                  joint.child + "', the skeleton's connects '" + skeleton.bones[sk.parent].name +
                  "' -> '" + bone.name + "'");
    if (static_cast<int>(joint.dof_names.size()) != joint.dofs)
      throw Error("rig joint '" + sk.name + "' has " + std::to_string(joint.dofs) + " DOFs but " +
                  std::to_string(joint.dof_names.size()) + " DOF names");
    Eigen::VectorXd q(joint.dofs);
    for (int d = 0; d < joint.dofs; ++d) {
      auto it = angles.find(joint.dof_names[d]);
      q[d] = it == angles.end() ? 0.0 : it->second;
    }
    world[b] = world[bone.parent] * joint.motion(q, with_residuals);
  }
  return world;
}

std::vector<Rigid> neutral_kinematics(const Skeleton& skeleton, const Rig& rig, const Angles& angles) {
  std::vector<Rigid> world = forward_kinematics(skeleton, rig, angles);
  const std::vector<Rigid> zero = forward_kinematics(skeleton, rig, {});
  for (std::size_t b = 0; b < world.size(); ++b) world[b] = world[b] * zero[b].inverse();
  return world;
}

double zero_pose_offset(const std::vector<Rigid>& zero, const std::vector<Eigen::MatrixXd>& points, int& bone) {
  double worst = 0;
  bone = -1;
  for (std::size_t b = 0; b < zero.size() && b < points.size(); ++b)
    for (Eigen::Index i = 0; i < points[b].rows(); ++i) {
      const Eigen::Vector3d p = points[b].row(i).transpose();
      const double d = (zero[b] * p - p).norm();
      if (d > worst) {
        worst = d;
        bone = static_cast<int>(b);
      }
    }
  return worst;
}

Eigen::Matrix3d axis_rotation(const Eigen::Vector3d& axis, double degrees) {
  return Eigen::AngleAxisd(degrees * kDegToRad, axis).toRotationMatrix();
}

Eigen::Matrix3d euler_xyz(const Eigen::Vector3d& d) {
  return (Eigen::AngleAxisd(d.z() * kDegToRad, Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(d.y() * kDegToRad, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(d.x() * kDegToRad, Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

Eigen::Vector3d to_euler_xyz(const Eigen::Matrix3d& R) {
  // R = Rz(g) Ry(b) Rx(a). g from the first column; then Rz(g)^T R = Ry(b) Rx(a) gives b and
  // a. Taking a from the de-rotated matrix (not independently from the last row) keeps the
  // three angles consistent near gimbal lock, where g and a are individually ill-conditioned.
  const double cb = std::hypot(R(0, 0), R(1, 0));
  const double g = cb < 1e-12 ? 0.0 : std::atan2(R(1, 0), R(0, 0));  // locked: put it all in a
  const double cg = std::cos(g), sg = std::sin(g);
  const double b = std::atan2(-R(2, 0), cg * R(0, 0) + sg * R(1, 0));
  const double a = std::atan2(sg * R(0, 2) - cg * R(1, 2), cg * R(1, 1) - sg * R(0, 1));
  auto half_open = [](double deg) { return deg <= -180.0 ? deg + 360.0 : deg; };
  return {half_open(a * kRadToDeg), b * kRadToDeg, half_open(g * kRadToDeg)};
}

// ---------------------------------------------------------------------------------------
// rig.json

namespace {

const json& field(const json& obj, const char* key, const std::string& where) {
  if (!obj.is_object() || !obj.contains(key))
    throw Error(where, std::string("missing '") + key + "'");
  return obj.at(key);
}

double number(const json& v, const std::string& name, const std::string& where) {
  if (!v.is_number()) throw Error(where, "'" + name + "' must be a number, got " + v.dump());
  double x = v.get<double>();
  if (!std::isfinite(x)) throw Error(where, "'" + name + "' is not finite");
  return x;
}

// An array of n numbers (any length when n < 0).
Eigen::VectorXd numbers(const json& v, int n, const std::string& name, const std::string& where) {
  if (!v.is_array() || (n >= 0 && static_cast<int>(v.size()) != n))
    throw Error(where, "'" + name + "' must be an array of " +
                           (n >= 0 ? std::to_string(n) + " numbers" : std::string("numbers")));
  Eigen::VectorXd x(static_cast<Eigen::Index>(v.size()));
  for (std::size_t i = 0; i < v.size(); ++i)
    x[static_cast<Eigen::Index>(i)] = number(v[i], name + "[" + std::to_string(i) + "]", where);
  return x;
}

// A vector that must be of unit length within kUnitTolerance; returned normalised.
Eigen::VectorXd unit(const json& v, int n, const std::string& name, const std::string& where) {
  Eigen::VectorXd x = numbers(v, n, name, where);
  const double norm = x.norm();
  if (std::abs(norm - 1.0) > kUnitTolerance)
    throw Error(where, "'" + name + "' is not of unit length (norm " + std::to_string(norm) + ")");
  return x / norm;
}

json to_json(const Eigen::VectorXd& x) {
  json a = json::array();
  for (Eigen::Index i = 0; i < x.size(); ++i) a.push_back(x[i]);
  return a;
}

json ranges_to_json(const Eigen::MatrixX2d& r) {
  json a = json::array();
  for (Eigen::Index i = 0; i < r.rows(); ++i) a.push_back({r(i, 0), r(i, 1)});
  return a;
}

// dofs entries [min, max]; strict: min < max, else min <= max. An empty array is accepted
// when allow_empty (an unsampled joint).
Eigen::MatrixX2d ranges(const json& v, int dofs, bool strict, bool allow_empty,
                        const std::string& name, const std::string& where) {
  if (!v.is_array()) throw Error(where, "'" + name + "' must be an array of [min, max]");
  if (allow_empty && v.empty()) return Eigen::MatrixX2d(0, 2);
  if (static_cast<int>(v.size()) != dofs)
    throw Error(where, std::to_string(dofs) + " DOFs but " + std::to_string(v.size()) + " '" +
                           name + "' entries");
  Eigen::MatrixX2d r(dofs, 2);
  for (int d = 0; d < dofs; ++d) {
    const std::string item = name + "[" + std::to_string(d) + "]";
    Eigen::VectorXd mm = numbers(v[d], 2, item, where);
    if (strict ? !(mm[0] < mm[1]) : !(mm[0] <= mm[1]))
      throw Error(where, "'" + item + "': min must be " + (strict ? "below" : "at most") + " max");
    r.row(d) = mm.transpose();
  }
  return r;
}

json joint_to_json(const RigJoint& j) {
  json o = {{"name", j.name},        {"parent", j.parent}, {"child", j.child},
            {"dofs", j.dofs},        {"dof_names", j.dof_names}};
  json axes = json::array();
  if (j.dofs >= 1) axes.push_back(to_json(j.axis_a));
  if (j.dofs >= 2) axes.push_back(to_json(j.axis_b));
  o["axes"] = axes;
  o["range_deg"] = ranges_to_json(j.range_deg);
  o["sampled_range_deg"] = ranges_to_json(j.sampled_deg);
  if (j.dofs == 0) {
    Eigen::Quaterniond q(j.offset.linear());
    if (q.w() < 0) q.coeffs() = -q.coeffs();
    o["offset"] = {{"rotation", {q.w(), q.x(), q.y(), q.z()}},
                   {"translation", to_json(j.offset.translation())}};
    return o;
  }
  o["center"] = to_json(j.center);
  json t = json::array(), r = json::array();
  for (int k = 0; k < 3; ++k) {
    t.push_back(to_json(j.residual_translation[k].c));
    r.push_back(to_json(j.residual_rotation[k].c));
  }
  o["residual"] = {{"translation_mm", t}, {"rotation_euler_deg", r}};
  return o;
}

void residuals_from_json(const json& v, const char* key, int dofs, Quadratic out[3],
                         const std::string& where) {
  const json& a = field(v, key, where);
  const std::string name = std::string("residual.") + key;
  if (!a.is_array() || a.size() != 3)
    throw Error(where, "'" + name + "' must hold 3 coefficient arrays (x, y, z)");
  const int n = coefficient_count(dofs);
  for (int k = 0; k < 3; ++k) {
    const std::string item = name + "[" + std::to_string(k) + "]";
    out[k].c = numbers(a[k], -1, item, where);
    if (out[k].c.size() != 0 && out[k].c.size() != n)
      throw Error(where, "'" + item + "' has " + std::to_string(out[k].c.size()) +
                             " coefficients; a " + std::to_string(dofs) + "-DOF joint needs " +
                             std::to_string(n) + " (or none)");
  }
}

RigJoint joint_from_json(const json& o, const std::string& what, std::size_t index) {
  std::string where = what + ": joints[" + std::to_string(index) + "]";
  if (!o.is_object()) throw Error(where, "a joint must be a JSON object");
  RigJoint j;
  auto string_field = [&](const char* key) {
    const json& v = field(o, key, where);
    if (!v.is_string() || v.get<std::string>().empty())
      throw Error(where, std::string("'") + key + "' must be a non-empty string");
    return v.get<std::string>();
  };
  j.name = string_field("name");
  where = what + ": joint '" + j.name + "'";
  j.parent = string_field("parent");
  j.child = string_field("child");
  const json& nd = field(o, "dofs", where);
  if (!nd.is_number_integer() || nd.get<int>() < 0 || nd.get<int>() > 2)
    throw Error(where, "'dofs' must be 0, 1 or 2, got " + nd.dump());
  j.dofs = nd.get<int>();

  // A 0-DOF joint may omit the per-DOF arrays; if present they must be empty.
  const json empty = json::array();
  auto per_dof = [&](const char* key) -> const json& {
    if (j.dofs == 0 && !o.contains(key)) return empty;
    return field(o, key, where);
  };
  const json& names = per_dof("dof_names");
  if (!names.is_array() || static_cast<int>(names.size()) != j.dofs)
    throw Error(where, std::to_string(j.dofs) + " DOFs but " +
                           std::to_string(names.is_array() ? names.size() : 0) + " dof_names");
  std::set<std::string> seen;
  for (std::size_t d = 0; d < names.size(); ++d) {
    if (!names[d].is_string() || names[d].get<std::string>().empty())
      throw Error(where, "dof_names[" + std::to_string(d) + "] must be a non-empty string");
    if (!seen.insert(names[d].get<std::string>()).second)
      throw Error(where, "duplicate DOF name '" + names[d].get<std::string>() + "'");
    j.dof_names.push_back(names[d].get<std::string>());
  }
  const json& axes = per_dof("axes");
  if (!axes.is_array() || static_cast<int>(axes.size()) != j.dofs)
    throw Error(where, std::to_string(j.dofs) + " DOFs but " +
                           std::to_string(axes.is_array() ? axes.size() : 0) + " axes");
  if (j.dofs >= 1) j.axis_a = unit(axes[0], 3, "axes[0]", where);
  if (j.dofs >= 2) {
    j.axis_b = unit(axes[1], 3, "axes[1]", where);
    const double dot = j.axis_a.dot(j.axis_b);
    if (std::abs(dot) > kOrthogonalTolerance)
      throw Error(where, "axes[0] and axes[1] are not orthogonal (dot product " +
                             std::to_string(dot) + ")");
  }
  j.range_deg = ranges(per_dof("range_deg"), j.dofs, true, false, "range_deg", where);
  j.sampled_deg =
      ranges(per_dof("sampled_range_deg"), j.dofs, false, true, "sampled_range_deg", where);

  if (j.dofs == 0) {
    if (o.contains("residual"))
      throw Error(where, "a 0-DOF joint has no residual polynomials (its motion is 'offset')");
    const json& off = field(o, "offset", where);
    Eigen::VectorXd q = unit(field(off, "rotation", where), 4, "offset.rotation", where);
    j.offset = Rigid::Identity();
    j.offset.linear() = Eigen::Quaterniond(q[0], q[1], q[2], q[3]).toRotationMatrix();
    j.offset.translation() =
        numbers(field(off, "translation", where), 3, "offset.translation", where);
    if (o.contains("center")) j.center = numbers(o["center"], 3, "center", where);
    return j;
  }
  if (o.contains("offset"))
    throw Error(where, "'offset' is for 0-DOF joints only; this joint has " +
                           std::to_string(j.dofs) + " DOFs");
  j.center = numbers(field(o, "center", where), 3, "center", where);
  if (o.contains("residual")) {
    const json& res = o["residual"];
    if (!res.is_object()) throw Error(where, "'residual' must be a JSON object");
    residuals_from_json(res, "translation_mm", j.dofs, j.residual_translation, where);
    residuals_from_json(res, "rotation_euler_deg", j.dofs, j.residual_rotation, where);
  }
  return j;
}

}  // namespace

json rig_to_json(const Rig& rig) {
  json joints = json::array();
  for (const auto& j : rig.joints) joints.push_back(joint_to_json(j));
  return {{"format", "mrihand-rig"}, {"version", 1}, {"model", rig.model}, {"joints", joints}};
}

Rig rig_from_json(const json& j, const std::string& what) {
  if (!j.is_object()) throw Error(what, "a rig must be a JSON object");
  const json& format = field(j, "format", what);
  if (format != "mrihand-rig")
    throw Error(what, "'format' must be \"mrihand-rig\", got " + format.dump());
  const json& version = field(j, "version", what);
  if (version != 1)
    throw Error(what, "unsupported rig version " + version.dump() + " (this build reads 1)");
  Rig rig;
  if (j.contains("model")) {
    const json& m = j["model"];
    if (!m.is_string() || (m != "full" && m != "partial" && m != "naive"))
      throw Error(what, "'model' must be \"full\", \"partial\" or \"naive\", got " + m.dump());
    rig.model = m.get<std::string>();
  }
  const json& joints = field(j, "joints", what);
  if (!joints.is_array()) throw Error(what, "'joints' must be an array");
  std::set<std::string> names, dof_names, children;
  for (std::size_t i = 0; i < joints.size(); ++i) {
    RigJoint jt = joint_from_json(joints[i], what, i);
    const std::string where = what + ": joint '" + jt.name + "'";
    if (!names.insert(jt.name).second) throw Error(where, "duplicate joint name");
    if (!children.insert(jt.child).second)
      throw Error(where, "bone '" + jt.child + "' is already moved by another joint");
    for (const auto& d : jt.dof_names)
      if (!dof_names.insert(d).second) throw Error(where, "DOF name '" + d + "' is used twice");
    rig.joints.push_back(std::move(jt));
  }
  return rig;
}

Rig load_rig(const std::string& path) { return rig_from_json(io::read_json(path), path); }

Rig load_rig(const std::string& path, const Skeleton& skeleton) {
  Rig rig = load_rig(path);
  try {
    (void)forward_kinematics(skeleton, rig, {});
  } catch (const Error& e) {
    throw Error(path, std::string(e.what()) + " (rig and skeleton do not match)");
  }
  return rig;
}

void save_rig(const std::string& path, const Rig& rig) {
  json j = rig_to_json(rig);
  rig_from_json(j, path);  // never write a file that load_rig would refuse
  io::write_json(path, j);
}

}  // namespace hand::rig
