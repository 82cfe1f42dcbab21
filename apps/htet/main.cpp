// htet: the soft-tissue tet mesh of a hand (PAPER.md section 4, issue 13).
//   htet --subject DIR
//   htet --skin SKIN --bones BONES_DIR --rig RIG.json --out TET_DIR
#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

#include "hand/cli/tool.h"
#include "hand/core/error.h"
#include "hand/core/log.h"
#include "hand/core/progress.h"
#include "hand/io/volume_io.h"
#include "hand/subject/subject.h"
#include "hand/tet/hand_tets.h"

namespace fs = std::filesystem;
using namespace hand;
using hand::cli::fixed;

int main(int argc, char** argv) {
  cli::Tool tool("htet", "Soft-tissue tet mesh between the skin and the bones, with bone constraints and materials");
  std::string subject, skin, bones, rig, out, skeleton, materials, mri, formats = "vtu,node";
  tet::HandTetOptions o;
  auto& app = tool.app();
  app.add_option("--subject", subject,
                 "Subject folder: skin/neutral.ply (or .obj), bones/p00/full/, rig/rig.json -> tet/");
  app.add_option("--skin", skin, "Explicit mode: the neutral skin (.ply keeps crease labels)");
  app.add_option("--bones", bones, "Explicit mode: folder of the neutral full bone meshes <bone>.obj");
  app.add_option("--rig", rig, "Explicit mode: rig.json");
  app.add_option("--skeleton", skeleton, "Explicit mode: skeleton.json (default: share/skeleton.json)");
  app.add_option("--out", out, "Explicit mode: output folder");
  app.add_flag("--align", o.align,
               "Fit the skin rigidly to the MRI's skin surface first (subject mode: mri/p00.nii.gz)");
  app.add_option("--mri", mri, "Explicit mode: the neutral scan for --align");
  app.add_option("--coarse", o.skin.coarse_mm, "Skin edge length away from the creases, mm")
      ->capture_default_str()
      ->check(CLI::Range(0.05, 50.0));
  app.add_option("--crease", o.skin.fine_mm, "Skin edge length on the creases, mm")
      ->capture_default_str()
      ->check(CLI::Range(0.05, 50.0));
  app.add_option("--grading", o.skin.grading,
                 "Size ratio of the transition bands between crease and coarse skin (0: none, the paper's two "
                 "stages)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 10.0));
  app.add_option("--max-hole", o.repair.max_hole_mm,
                 "Skin repair: holes with a shorter border are filled, mm (longer ones exit 2)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 1e4));
  app.add_option("--bone-size", o.bone_mm, "Bone edge length, mm")->capture_default_str()->check(CLI::Range(0.05, 50.0));
  app.add_flag("--auto-creases", o.auto_creases,
               "Creases from the rig even when the skin has labels (the default without labels)");
  app.add_option("--crease-depth", o.crease_depth_mm, "Tets this close to a crease are crease tissue, mm")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 50.0));
  app.add_option("--flexion-release", o.flexion_release_mm,
                 "Bone vertices this close to a flexing joint's centre, on the side its flexion closes, slide "
                 "free instead of being attached, mm (0: the paper's constraints)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 50.0));
  app.add_option("--sweep-step", o.sweep_step_deg, "Range-of-motion sweep step, degrees")
      ->capture_default_str()
      ->check(CLI::Range(0.05, 30.0));
  app.add_option("--radius-edge", o.tetgen.radius_edge, "TetGen quality bound (circumradius / shortest edge)")
      ->capture_default_str()
      ->check(CLI::Range(1.0, 10.0));
  app.add_option("--min-dihedral", o.tetgen.min_dihedral_deg, "TetGen dihedral angle bound, degrees")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 18.0));
  app.add_flag("--size-field", o.size_field,
               "TetGen with the surfaces' edge lengths as its size field (finer under the creases; about twice "
               "the tets)");
  app.add_option("--materials", materials, "Materials JSON: {\"default\"|\"dorsal\"|\"crease\"|\"crease:JOINT\": "
                                           "{\"E_Pa\", \"nu\", \"density\"}}");
  app.add_option("--formats", formats, "Tet mesh formats besides vtu and node: veg, msh (comma-separated)")
      ->capture_default_str();

  return tool.run(argc, argv, [&]() -> int {
    const bool explicit_mode = !skin.empty() || !bones.empty() || !rig.empty() || !out.empty();
    if (subject.empty() == !explicit_mode || (explicit_mode && (skin.empty() || bones.empty() || rig.empty() || out.empty()))) {
      log::error("give --subject DIR, or all of --skin, --bones, --rig and --out (see --help)");
      return kExitUsage;
    }
    std::vector<std::string> format_list;
    std::stringstream ss(formats);
    for (std::string f; std::getline(ss, f, ',');)
      if (!f.empty()) {
        if (f != "vtu" && f != "node" && f != "veg" && f != "msh") {
          log::error("--formats: unknown format '" + f + "' (vtu, node, veg, msh)");
          return kExitUsage;
        }
        format_list.push_back(f);
      }
    if (!subject.empty()) {
      const subject::Path dir(subject);
      if (!fs::is_directory(dir)) throw Error(subject, "no such subject folder");
      const subject::Path ply = subject::labelled_skin(dir);
      skin = (fs::exists(ply) ? ply : subject::skin(dir)).string();
      bones = subject::bone_meshes(dir, subject::kNeutral, subject::Mode::Full).string();
      rig = subject::rig(dir).string();
      skeleton = subject::skeleton(dir).string();
      out = subject::tet_dir(dir).string();
      for (const std::string& p : {skin, skeleton, bones, rig}) subject::require(dir, p);
      if (o.align) {
        mri = subject::mri(dir, subject::kNeutral).string();
        subject::require(dir, mri);
      }
    }
    Timer total;
    if (o.align && mri.empty()) {
      log::error("--align needs --mri SCAN in explicit mode (see --help)");
      return kExitUsage;
    }
    tet::HandTetInputs in = tet::read_hand_tet_inputs(skin, bones, rig, skeleton);
    if (o.align) {
      in.mri = io::read_volume(mri);
      in.mri_path = mri;
    }
    if (!materials.empty()) o.materials = tet::load_materials(materials, in.skeleton);
    log::info("htet: meshing " + in.skin_path);
    const tet::HandTets r = tet::build_hand_tets(in, o);
    tet::write_hand_tets(out, r, in.skeleton, format_list);
    for (const auto& [step, s] : r.seconds) tool.summary().time(step, s);
    for (const auto& [key, v] : r.figures.items()) tool.summary().set(key, v);
    const auto& q = r.figures["quality"];
    tool.set_result_line("htet: " + std::to_string(r.mesh.T.rows()) + " tets, " + std::to_string(r.mesh.V.rows()) +
                         " vertices, min dihedral " + fixed(q["min_dihedral_deg"].get<double>(), 1) +
                         " deg, " + std::to_string(r.constraints.size()) + " constrained vertices, in " +
                         fixed(total.seconds(), 1) + " s; wrote " + out);
    return 0;
  });
}
