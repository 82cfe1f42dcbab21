#include "hand/sim/run_animation.h"

#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <optional>
#include <set>
#include <sstream>

#include "hand/core/error.h"
#include "hand/core/format.h"
#include "hand/core/log.h"
#include "hand/core/progress.h"
#include "hand/io/csv.h"
#include "hand/io/output.h"
#include "hand/io/tet_io.h"
#include "hand/mesh/mesh_stats.h"

namespace hand::sim {
namespace fs = std::filesystem;

namespace {

constexpr char kMagic[8] = {'M', 'R', 'I', 'H', 'S', 'I', 'M', '1'};

std::uint64_t fnv1a(const std::string& s, std::uint64_t h = 1469598103934665603ull) {
  for (unsigned char c : s) h = (h ^ c) * 1099511628211ull;
  return h;
}

// What decides a run's frames: the animation's text, the mesh, the constraints, the options.
std::uint64_t run_key(const SimInputs& in, const std::string& anim_path, const RunOptions& o) {
  std::ostringstream s;
  s << io::read_text_file(anim_path) << '|' << in.mesh.V.rows() << ',' << in.mesh.T.rows() << ','
    << in.constraints.size() << ',' << in.mesh.V.sum() << '|' << o.first << ':' << o.end << '|' << o.options_key;
  return fnv1a(s.str());
}

std::vector<std::string> row_of(int frame, const std::string& name, const FrameResult& r) {
  auto g = [](double v) {
    char b[32];
    std::snprintf(b, sizeof b, "%.9g", v);
    return std::string(b);
  };
  return {std::to_string(frame), std::to_string(r.newton_iterations), g(r.solve.gradient_norm), g(r.solve.energy),
          g(r.solve.min_J), std::to_string(r.inverted), g(r.max_penetration_mm), std::to_string(r.self_contacts),
          fixed(r.seconds, 3), name, to_string(r.solve.status),
          g(r.solve.gradient_norm / std::max(r.solve.initial_gradient_norm, 1e-300)),
          std::to_string(r.continuation_steps), g(r.max_self_penetration_mm), std::to_string(r.solve.contacts),
          fixed(r.factorize_seconds, 3), fixed(r.assemble_seconds, 3), fixed(r.contact_seconds, 3),
          std::to_string(r.factorizations), std::to_string(r.cg_iterations), std::to_string(r.folded_through),
          r.penetrated_bone, std::to_string(r.penetrating_vertex)};
}

// The checkpoint: magic, key, next frame, the rows so far (CSV text), then X (#V by 3 doubles).
struct Checkpoint {
  int next = 0;
  std::vector<std::vector<std::string>> rows;
  Eigen::MatrixXd X;
};

void save_checkpoint(const std::string& path, std::uint64_t key, const Checkpoint& c) {
  std::ostringstream text;
  io::CsvTable t;
  t.header = frames_csv_header();
  t.rows = c.rows;
  const fs::path tmp = fs::path(path).string() + ".csv";
  io::write_csv(tmp.string(), t);
  const std::string csv = io::read_text_file(tmp.string());
  fs::remove(tmp);
  std::string bytes(kMagic, 8);
  auto put = [&](const void* p, std::size_t n) { bytes.append(static_cast<const char*>(p), n); };
  const std::int64_t next = c.next, rows = c.X.rows(), size = static_cast<std::int64_t>(csv.size());
  put(&key, 8);
  put(&next, 8);
  put(&rows, 8);
  put(&size, 8);
  bytes += csv;
  put(c.X.data(), sizeof(double) * static_cast<std::size_t>(c.X.size()));
  io::StagedFile f(path);
  io::write_bytes(f.temp(), bytes, path);
  f.commit();
}

// False when there is no checkpoint of this run (another key or a damaged file: start over).
bool load_checkpoint(const std::string& path, std::uint64_t key, Eigen::Index num_vertices, Checkpoint& c) {
  if (!fs::exists(path)) return false;
  const std::string b = io::read_text_file(path);
  if (b.size() < 40 || std::memcmp(b.data(), kMagic, 8)) return false;
  std::uint64_t k;
  std::int64_t next, rows, size;
  std::memcpy(&k, b.data() + 8, 8);
  std::memcpy(&next, b.data() + 16, 8);
  std::memcpy(&rows, b.data() + 24, 8);
  std::memcpy(&size, b.data() + 32, 8);
  if (k != key || rows != num_vertices || size < 0 ||
      b.size() != 40 + static_cast<std::size_t>(size) + sizeof(double) * 3 * static_cast<std::size_t>(rows))
    return false;
  const fs::path tmp = path + ".read.csv";
  io::write_text_file(tmp.string(), b.substr(40, static_cast<std::size_t>(size)));
  c.rows = io::read_csv(tmp.string()).rows;
  fs::remove(tmp);
  c.next = static_cast<int>(next);
  c.X.resize(rows, 3);
  std::memcpy(c.X.data(), b.data() + 40 + size, sizeof(double) * 3 * static_cast<std::size_t>(rows));
  return c.X.allFinite();
}

// The bones' surfaces of inner.ply, one mesh per bone (compact vertices).
std::vector<std::pair<int, TriMesh>> bone_meshes(const TriMesh& inner) {
  std::map<int, std::vector<int>> faces;
  for (int f = 0; f < inner.F.rows(); ++f) faces[inner.face_labels[f]].push_back(f);
  std::vector<std::pair<int, TriMesh>> out;
  for (const auto& [b, list] : faces) {
    std::map<int, int> index;
    TriMesh m;
    m.F.resize(static_cast<Eigen::Index>(list.size()), 3);
    for (std::size_t i = 0; i < list.size(); ++i)
      for (int k = 0; k < 3; ++k) {
        auto [it, added] = index.insert({inner.F(list[i], k), static_cast<int>(index.size())});
        m.F(static_cast<Eigen::Index>(i), k) = it->second;
      }
    m.V.resize(static_cast<Eigen::Index>(index.size()), 3);
    for (const auto& [v, i] : index) m.V.row(i) = inner.V.row(v);
    out.push_back({b, m});
  }
  return out;
}

struct FrameWriter {
  const SimInputs& in;
  const Simulator& sim;
  const Embedding& embedding;
  const TriMesh& surface;
  const RunOptions& o;
  std::vector<std::pair<int, TriMesh>> bones;

  // Writes the frame's files; returns the enclosed volume of the embedded surface (mm³).
  double write(const fs::path& dir, const std::string& name, const rig::Angles& angles, const Eigen::MatrixXd& X) const {
    const Eigen::MatrixXd P = deform_embedded(embedding, in.mesh.T, X);
    io::write_mesh((dir / (name + ".obj")).string(), P, surface.F);
    const double volume = mesh::mesh_stats(P, surface.F).volume;
    if (o.vtu) {
      TetMesh m;
      m.V = X;
      m.T = in.mesh.T;
      m.point_data["displacement"] = {X - in.mesh.V, false};
      Eigen::VectorXd J, psi;
      sim.tet_fields(X, J, psi);
      m.cell_data["J"] = {J, false};
      m.cell_data["energy_density"] = {psi, false};
      if (in.mesh.cell_data.count("material")) m.cell_data["material"] = in.mesh.cell_data.at("material");
      m.materials = in.mesh.materials;
      io::write_tet_mesh((dir / (name + ".vtu")).string(), m);
    }
    if (!o.bones) return volume;
    const std::vector<rig::Rigid> B = sim.bones(angles);
    for (const auto& [b, mesh] : bones) {
      const rig::Rigid& M = B[static_cast<std::size_t>(b)];
      const Eigen::MatrixXd P = ((M.linear() * mesh.V.transpose()).colwise() + M.translation()).transpose();
      io::write_mesh((dir / "bones" / name / (in.skeleton.bones[static_cast<std::size_t>(b)].name + ".obj")).string(), P,
                     mesh.F);
    }
    return volume;
  }
};

void write_pvd_of_folder(const fs::path& out, const rig::Animation& anim, const std::vector<std::string>& all_names) {
  io::PvdEntries entries;
  for (std::size_t f = 0; f < all_names.size(); ++f)
    if (fs::exists(out / (all_names[f] + ".vtu")))
      entries.push_back({anim.times.empty() ? static_cast<double>(f) : anim.times[f], all_names[f] + ".vtu"});
  if (!entries.empty()) io::write_pvd((out / "hand.pvd").string(), entries);
}

// Moves everything in `from` into the staged folder's temporary.
void move_contents(const fs::path& from, const io::StagedFolder& to) {
  for (const auto& e : fs::directory_iterator(from)) fs::rename(e.path(), fs::path(to.temp()) / e.path().filename());
}

}  // namespace

std::vector<std::string> frames_csv_header() {
  return {"frame", "newton_iterations", "gradient_norm", "energy", "min_J", "inverted", "max_penetration_mm",
          "self_contacts", "seconds", "name", "status", "relative_gradient", "continuation_steps",
          "max_self_penetration_mm", "active_penalties", "factorize_seconds", "assemble_seconds", "contact_seconds", "factorizations", "cg_iterations", "folded_through",
          "penetrated_bone", "penetrating_vertex", "volume_mm3",
          "volume_change_percent"};
}

RunReport run_animation(const SimInputs& in, const rig::Animation& anim, const std::string& anim_path,
                        const TriMesh& surface, const std::string& out, const RunOptions& o) {
  Timer total;
  const int n = static_cast<int>(anim.frames.size());
  const int end = o.end < 0 ? n : o.end;
  if (o.first < 0 || end > n || o.first >= end)
    throw Error("--frames " + std::to_string(o.first) + ":" + std::to_string(end) + " is not a range of the " +
                std::to_string(n) + " frames of " + anim_path);
  const bool whole = o.first == 0 && end == n;
  const std::vector<std::string> all_names = frame_names(anim);
  RunReport report;
  report.names.assign(all_names.begin() + o.first, all_names.begin() + end);
  report.embedding = embed_points(in.mesh.V, in.mesh.T, surface.V);
  if (report.embedding.max_outside_mm > 1.0)
    log::warn("the output surface has points up to " + fixed(report.embedding.max_outside_mm, 2) +
              " mm outside the tets; they follow their closest tets");
  const Simulator sim(in, o.sim);
  const double neutral_volume = mesh::mesh_stats(surface.V, surface.F).volume;
  FrameWriter writer{in, sim, report.embedding, surface, o, o.bones ? bone_meshes(in.inner) : decltype(FrameWriter::bones){}};

  // With --checkpoint the frames go to the partial folder, which a killed run leaves behind,
  // and are staged only at the end; without, straight into the staged temporary.
  const auto mode = o.replace ? io::StagedFolder::Mode::Replace : io::StagedFolder::Mode::Merge;
  std::optional<io::StagedFolder> staged;
  if (!o.checkpoint) staged.emplace(out, mode);
  const fs::path outp(out);
  // One partial folder per frame range: chunks of one animation may share an output folder.
  const std::string range = whole ? "" : "." + std::to_string(o.first) + "-" + std::to_string(end);
  const fs::path partial = outp.parent_path() / ("." + outp.filename().string() + range + ".hsim-partial");
  const fs::path work = o.checkpoint ? partial : fs::path(staged->temp());
  const std::uint64_t key = run_key(in, anim_path, o);
  Checkpoint state;
  state.next = o.first;
  state.X = in.mesh.V;
  if (o.checkpoint) {
    if (load_checkpoint((partial / "checkpoint.bin").string(), key, in.mesh.V.rows(), state)) {
      report.resumed_frames = state.next - o.first;
      log::info("resuming " + out + " at frame " + std::to_string(state.next) + " from " + partial.string());
    } else {
      fs::remove_all(partial);
      state = Checkpoint{o.first, {}, in.mesh.V};
    }
    fs::create_directories(partial);
  }
  Progress progress("hsim frames", static_cast<std::size_t>(end - o.first));
  progress.advance(static_cast<std::size_t>(report.resumed_frames));
  rig::Angles from = state.next == o.first ? rig::Angles{} : anim.frames[static_cast<std::size_t>(state.next - 1)];
  for (int f = state.next; f < end; ++f) {
    const rig::Angles& to = anim.frames[static_cast<std::size_t>(f)];
    const FrameResult r = sim.solve(from, to, state.X);
    report.solved.push_back(r);
    if (!r.converged)
      log::warn("frame " + std::to_string(f) + " (" + all_names[f] + "): " + to_string(r.solve.status) + ", " +
                r.solve.message);
    const double volume = writer.write(work, all_names[static_cast<std::size_t>(f)], to, state.X);
    state.rows.push_back(row_of(f, all_names[static_cast<std::size_t>(f)], r));
    state.rows.back().push_back(fixed(volume, 1));
    state.rows.back().push_back(fixed(100 * (volume / neutral_volume - 1), 3));
    state.next = f + 1;
    if (o.checkpoint) save_checkpoint((partial / "checkpoint.bin").string(), key, state);
    from = to;
    progress.advance();
  }
  progress.finish();
  for (const auto& row : state.rows) report.unconverged += row[10] != "converged";
  report.rows = state.rows;
  io::CsvTable table;
  table.header = frames_csv_header();
  table.rows = state.rows;
  const std::string csv = whole ? "frames.csv" : "frames-" + std::to_string(o.first) + "-" + std::to_string(end) + ".csv";
  if (o.checkpoint) {
    staged.emplace(out, mode);
    fs::remove(partial / "checkpoint.bin");
    move_contents(partial, *staged);
  }
  io::write_csv(staged->file(csv), table);
  staged->commit();
  if (o.checkpoint) fs::remove_all(partial);
  if (o.vtu) write_pvd_of_folder(outp, anim, all_names);
  report.seconds = total.seconds();
  return report;
}

}  // namespace hand::sim
