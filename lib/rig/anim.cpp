#include "hand/rig/anim.h"

#include <algorithm>
#include <cmath>
#include <set>

#include "hand/core/error.h"
#include "hand/io/csv.h"

namespace hand::rig {

namespace {

std::string number(double x) { return io::format_number(x); }

}  // namespace

Animation read_animation(const std::string& path, const Skeleton& sk) {
  const io::CsvTable t = io::read_csv(path);
  const std::vector<std::string> dofs = sk.dof_names();
  const std::set<std::string> known(dofs.begin(), dofs.end());
  int label_col = -1, time_col = -1;
  std::vector<std::pair<int, std::string>> dof_cols;
  std::set<std::string> seen;
  for (std::size_t c = 0; c < t.header.size(); ++c) {
    const std::string& h = t.header[c];
    if (!seen.insert(h).second) throw Error(path, "column '" + h + "' appears twice");
    if (h == "pose" || h == "frame")
      label_col = static_cast<int>(c);
    else if (h == "time")
      time_col = static_cast<int>(c);
    else if (known.count(h))
      dof_cols.emplace_back(static_cast<int>(c), h);
    else
      throw Error(path, "column '" + h + "' is not a DOF of skeleton '" + sk.name +
                            "' (nor pose, frame or time)");
  }
  if (dof_cols.empty()) throw Error(path, "no DOF column (expected names like " + dofs.front() + ")");
  Animation a;
  for (std::size_t r = 0; r < t.rows.size(); ++r) {
    const auto& row = t.rows[r];
    const std::string where = path + ": row " + std::to_string(r + 2);
    Angles q;
    for (const auto& d : dofs) q[d] = 0;
    for (const auto& [c, name] : dof_cols) q[name] = io::parse_number(row[c], where + ", column " + name);
    a.frames.push_back(q);
    if (label_col >= 0) a.labels.push_back(row[label_col]);
    if (time_col >= 0) a.times.push_back(io::parse_number(row[time_col], where + ", column time"));
  }
  return a;
}

void write_animation(const std::string& path, const Skeleton& sk, const Animation& a) {
  io::CsvTable t;
  const bool labels = !a.labels.empty(), times = !a.times.empty();
  if ((labels && a.labels.size() != a.frames.size()) || (times && a.times.size() != a.frames.size()))
    throw Error(path, "animation labels or times disagree with its frames in number");
  if (labels) t.header.push_back("pose");
  if (times) t.header.push_back("time");
  const std::vector<std::string> dofs = sk.dof_names();
  for (const auto& d : dofs) t.header.push_back(d);
  for (std::size_t f = 0; f < a.frames.size(); ++f) {
    std::vector<std::string> row;
    if (labels) row.push_back(a.labels[f]);
    if (times) row.push_back(number(a.times[f]));
    for (const auto& d : dofs) {
      const auto it = a.frames[f].find(d);
      const double v = it == a.frames[f].end() ? 0.0 : it->second;
      if (!std::isfinite(v)) throw Error(path, "frame " + std::to_string(f) + ": " + d + " is not finite");
      row.push_back(number(v));
    }
    t.rows.push_back(row);
  }
  io::write_csv(path, t);
}

Animation resample(const Animation& a, double fps) {
  if (!(fps > 0) || !std::isfinite(fps)) throw Error("resample", "the frame rate must be positive");
  if (a.times.size() != a.frames.size() || a.frames.empty())
    throw Error("resample", "the animation needs a time for every frame");
  for (std::size_t i = 1; i < a.times.size(); ++i)
    if (!(a.times[i] >= a.times[i - 1])) throw Error("resample", "times decrease at frame " + std::to_string(i));
  const double t0 = a.times.front(), span = a.times.back() - t0;
  if (span * fps > 1e7) throw Error("resample", "over 10 million frames");
  const long n = static_cast<long>(std::floor(span * fps + 1e-9)) + 1;
  Animation out;
  std::size_t k = 0;
  for (long i = 0; i < n; ++i) {
    const double t = t0 + i / fps;
    while (k + 1 < a.times.size() && a.times[k + 1] <= t) ++k;
    const std::size_t k1 = std::min(k + 1, a.times.size() - 1);
    const double dt = a.times[k1] - a.times[k];
    const double u = dt > 0 ? std::clamp((t - a.times[k]) / dt, 0.0, 1.0) : 0.0;
    Angles q = a.frames[k];
    for (auto& [name, deg] : q) {
      const auto it = a.frames[k1].find(name);
      if (it != a.frames[k1].end()) deg += u * (it->second - deg);
    }
    out.frames.push_back(q);
    out.times.push_back(t);
  }
  return out;
}

std::vector<std::string> clamp_to_range(const Rig& rig, Angles& angles) {
  std::vector<std::string> lines;
  for (auto& [name, deg] : angles) {
    bool found = false;
    for (const auto& j : rig.joints)
      for (int d = 0; d < j.dofs; ++d) {
        if (j.dof_names[d] != name) continue;
        found = true;
        const double lo = j.range_deg(d, 0), hi = j.range_deg(d, 1);
        const double c = std::min(std::max(deg, lo), hi);
        if (c != deg) {
          lines.push_back(name + " " + number(deg) + " -> " + number(c) + " (range " + number(lo) +
                          " to " + number(hi) + ")");
          deg = c;
        }
      }
    if (!found) lines.push_back("unknown DOF " + name);
  }
  return lines;
}

std::vector<Angles> sweep_joint(const Rig& rig, const std::string& joint, double step_deg) {
  const int k = rig.joint_index(joint);
  if (k < 0) throw Error("sweep", "the rig has no joint '" + joint + "'");
  const RigJoint& j = rig.joints[k];
  if (j.dofs == 0) throw Error("sweep", "joint '" + joint + "' has no DOFs to sweep");
  if (!(step_deg > 0) || !std::isfinite(step_deg)) throw Error("sweep", "the step must be a positive number of degrees");
  auto samples = [&](int d) {
    std::vector<double> v;
    const double lo = j.range_deg(d, 0), hi = j.range_deg(d, 1);
    const int n = static_cast<int>(std::ceil((hi - lo) / step_deg - 1e-9));
    for (int i = 0; i < n; ++i) v.push_back(lo + i * step_deg);
    v.push_back(hi);
    return v;
  };
  for (int d = 0; d < j.dofs; ++d)
    if ((j.range_deg(d, 1) - j.range_deg(d, 0)) / step_deg > 1e4)
      throw Error("sweep", "a step of " + number(step_deg) + " degrees gives over 10000 samples of " + j.dof_names[d]);
  std::vector<Angles> frames;
  const std::vector<double> s0 = samples(0);
  const std::vector<double> s1 = j.dofs == 2 ? samples(1) : std::vector<double>{0};
  for (double a : s0)
    for (double b : s1) {
      Angles q;
      q[j.dof_names[0]] = a;
      if (j.dofs == 2) q[j.dof_names[1]] = b;
      frames.push_back(q);
    }
  return frames;
}

}  // namespace hand::rig
