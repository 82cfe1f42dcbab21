#pragma once
// hsim's run over the frames of an animation: warm-started solves, the per-frame outputs,
// frames.csv, hand.pvd, and checkpoints that let a killed run resume where it stopped.
#include <string>
#include <vector>

#include "hand/io/mesh_io.h"
#include "hand/rig/anim.h"
#include "hand/sim/embed.h"
#include "hand/sim/simulate.h"

namespace hand::sim {

struct RunOptions {
  SimOptions sim;
  int first = 0;       ///< first frame (0-based)
  int end = -1;        ///< one past the last frame; -1: the animation's end
  /// Keep finished frames and the state in OUT's sibling .NAME.hsim-partial/ (.NAME.A-B.hsim-partial/
  /// for a frame range A:B of the animation) after every frame,
  /// and resume from there when it holds a run of the same inputs and options.
  bool checkpoint = false;
  bool vtu = true;     ///< fNNNN.vtu per frame and hand.pvd
  bool bones = false;  ///< bones/NAME/<bone>.obj per frame
  /// Replace the output folder (a folder the stage owns) or merge into it (--out, chunks).
  bool replace = false;
  /// Joins the checkpoint's key: what else decides the result (the command's options).
  std::string options_key;
};

struct RunReport {
  std::vector<std::string> names;   ///< of the frames run
  std::vector<std::vector<std::string>> rows;  ///< frames.csv's rows (restored ones included)
  std::vector<FrameResult> solved;  ///< the frames solved by this run (not those restored)
  int resumed_frames = 0;           ///< taken from a checkpoint
  int unconverged = 0;
  Embedding embedding;              ///< of the output surface
  double seconds = 0;
};

/// Runs frames [first, end) of `anim` and writes into `out`: NAME.obj (the surface embedded in
/// the tets), NAME.vtu (positions, point field displacement, cell fields J, energy_density and
/// material) and hand.pvd listing every frame's .vtu now in `out`, bones/NAME/<bone>.obj on
/// request, and frames.csv (frames-A-B.csv for a part of the animation). Frame `first` is
/// reached from the rest shape by load continuation, each later one from the one before.
/// Throws hand::Error for bad options; frames that do not converge are counted, not thrown.
RunReport run_animation(const SimInputs& in, const rig::Animation& anim, const std::string& anim_path,
                        const TriMesh& surface, const std::string& out, const RunOptions& o);

/// frames.csv's header, the columns first.
std::vector<std::string> frames_csv_header();

}  // namespace hand::sim
