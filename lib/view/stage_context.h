#pragma once
// Private to lib/view: what the stage pictures share (stages.cpp, stage_sim.cpp).
#include <filesystem>
#include <memory>
#include <string>

#include "hand/rig/rig.h"
#include "hand/rig/skeleton.h"
#include "hand/view/stages.h"

namespace hand::view::detail {

using Path = std::filesystem::path;

struct Context {
  Path dir, out;
  const StageOptions& o;
  rig::Skeleton skeleton;
  std::unique_ptr<rig::Rig> rig;  ///< when rig/rig.json exists
  StageReport& report;
};

/// The options' render settings with the rig's hand frame.
RenderOptions render_options(const Context& c);
/// Each panel's view (--camera PRESET, else its own, else `fallback`), rendered to OUT/name.
void write(Context& c, Figure fig, View fallback, const std::string& name);
/// The bone meshes of a folder as a panel; a missing folder names the tool that makes it.
Panel bones_panel(const Context& c, const Path& folder, const std::string& caption);

/// The sim stage: frames, strip and comparison of every animation (stage_sim.cpp).
void sim_stage(Context& c);

}  // namespace hand::view::detail
