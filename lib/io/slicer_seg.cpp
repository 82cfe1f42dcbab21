// 3D Slicer's segmentation files (.seg.nrrd): the label layers of a NRRD file and the segments
// its key/value pairs describe. Slicer 4.11 and later write
//   SegmentN_ID:=Segment_1   SegmentN_Name:=mc1   SegmentN_Layer:=0   SegmentN_LabelValue:=1
// (plus colour, extent and tags, not used here), with N = 0, 1, ... and a 4D file (a list axis
// first) when segments overlap; earlier versions wrote one binary layer per segment.
#include <string>

#include "hand/core/error.h"
#include "hand/io/output.h"
#include "hand/io/volume_io.h"
#include "volume_formats.h"

namespace hand::io {

namespace {

/// SegmentN_FIELD, or nullptr.
const std::string* segment_field(const std::map<std::string, std::string>& kv, int n, const char* field) {
  auto it = kv.find("Segment" + std::to_string(n) + "_" + field);
  return it == kv.end() ? nullptr : &it->second;
}

int integer_field(const std::string& path, const std::string& text, const std::string& what, long long lo) {
  long long v = 0;
  if (!detail::parse_int64(detail::trim(text), v) || v < lo || v > (1 << 24))
    throw Error(path, what + " is '" + text + "', not an integer of at least " + std::to_string(lo));
  return static_cast<int>(v);
}

}  // namespace

bool is_slicer_segmentation(const std::string& path) {
  const std::string ext = extension(path);
  if (ext != ".nrrd" && ext != ".nhdr") return false;
  const std::map<std::string, std::string> kv = detail::read_nrrd_key_values(path);
  return segment_field(kv, 0, "Name") || segment_field(kv, 0, "ID");
}

SlicerSegmentation read_slicer_segmentation(const std::string& path) {
  detail::NrrdLayers n = detail::read_nrrd_layers(path);
  SlicerSegmentation out;
  const bool old_style = !segment_field(n.key_values, 0, "LabelValue") && n.layers.size() > 1;
  for (int k = 0;; ++k) {
    const std::string* name = segment_field(n.key_values, k, "Name");
    const std::string* id = segment_field(n.key_values, k, "ID");
    if (!name && !id) break;
    SlicerSegmentation::Segment s;
    const std::string tag = "Segment" + std::to_string(k);
    s.id = id ? *id : tag;
    s.name = name ? *name : s.id;
    s.layer = old_style ? k : 0;
    if (const std::string* layer = segment_field(n.key_values, k, "Layer"))
      s.layer = integer_field(path, *layer, tag + "_Layer", 0);
    if (const std::string* label = segment_field(n.key_values, k, "LabelValue"))
      s.label = integer_field(path, *label, tag + "_LabelValue", 1);
    if (s.layer >= static_cast<int>(n.layers.size()))
      throw Error(path, tag + " ('" + s.name + "') is in layer " + std::to_string(s.layer) + " of " +
                            std::to_string(n.layers.size()));
    out.segments.push_back(std::move(s));
  }
  if (out.segments.empty())
    throw Error(path, "no segments (no Segment0_Name:= or Segment0_ID:= pairs): not a 3D Slicer segmentation");
  out.layers = std::move(n.layers);
  return out;
}

}  // namespace hand::io
