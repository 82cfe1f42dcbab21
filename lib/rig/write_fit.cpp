#include "hand/rig/write_fit.h"

#include <filesystem>
#include <memory>
#include <vector>

#include "hand/io/output.h"
#include "hand/rig/anim.h"

namespace fs = std::filesystem;

namespace hand::rig {

void write_fit(const std::string& folder, const Skeleton& sk, const Rig& rig, const FitSummary& s,
               bool naive, bool leave_one_out) {
  const fs::path out(folder);
  const std::string prefix = naive ? "naive-" : "";
  std::vector<std::unique_ptr<io::StagedFile>> files;
  auto stage = [&](const std::string& name) -> const std::string& {
    files.push_back(std::make_unique<io::StagedFile>((out / name).string()));
    return files.back()->temp();
  };
  save_rig(stage(naive ? "naive.json" : "rig.json"), rig);
  io::write_bytes(stage(prefix + "report.csv"), report_csv(s), (out / (prefix + "report.csv")).string());
  if (leave_one_out) io::write_bytes(stage("loo.csv"), report_csv(s, true), (out / "loo.csv").string());
  Animation angles;
  for (const auto& [pose, q] : s.angles) {
    angles.labels.push_back(pose);
    angles.frames.push_back(q);
  }
  write_animation(stage(prefix + "angles.csv"), sk, angles);
  for (auto& f : files) f->commit();
}

}  // namespace hand::rig
