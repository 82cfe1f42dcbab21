// ParaView collections (.pvd): <VTKFile type="Collection"><Collection><DataSet timestep=".."
// group="" part="0" file=".."/>...</Collection></VTKFile>. Read with a small XML tag scanner
// (xml_scan.h), so that errors name the file and the line.
#include <cmath>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "hand/core/error.h"
#include "hand/core/log.h"
#include "hand/io/output.h"
#include "hand/io/tet_io.h"
#include "text_scan.h"
#include "xml_scan.h"

namespace hand::io {

void write_pvd(const std::string& path, const PvdEntries& entries) {
  std::string s =
      "<?xml version=\"1.0\"?>\n"
      "<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n"
      "  <Collection>\n";
  for (const auto& [time, file] : entries) {
    if (!std::isfinite(time)) throw Error(path, log::str("time step ", time, " is not finite"));
    if (file.empty()) throw Error(path, "a data set has an empty file name");
    s += "    <DataSet timestep=\"";
    text::append_number(s, time);
    s += "\" group=\"\" part=\"0\" file=\"" + xml::escape(file) + "\"/>\n";
  }
  s += "  </Collection>\n</VTKFile>\n";
  write_text_file(path, s);
}

PvdEntries read_pvd(const std::string& path) {
  const std::string data = read_text_file(path);
  const std::vector<xml::Tag> tags = xml::scan_tags(path, data);
  std::size_t i = 0;
  while (i < tags.size() && tags[i].name != "VTKFile") ++i;
  if (i == tags.size()) throw Error(path, "not a ParaView .pvd file (no <VTKFile> element)");
  const std::string* type = tags[i].get("type");
  if (!type || *type != "Collection")
    throw Error(path, "not a ParaView collection (VTKFile type is '" + (type ? *type : "") + "')");
  while (i < tags.size() && tags[i].name != "Collection") ++i;
  if (i == tags.size()) throw Error(path, "no <Collection> element (truncated?)");
  PvdEntries entries;
  bool closed = false;
  for (++i; i < tags.size(); ++i) {
    const xml::Tag& t = tags[i];
    if (t.name == "/Collection") {
      closed = true;
      break;
    }
    if (t.name != "DataSet") continue;
    const std::string* ts = t.get("timestep");
    const std::string* file = t.get("file");
    double time = 0;
    if (!file || file->empty())
      throw Error(path, text::at_line(t.line) + "<DataSet> without a file attribute");
    if (ts && !text::to_double(*ts, time))
      throw Error(path, text::at_line(t.line) + "timestep " + text::quoted(*ts) +
                            " is not a finite number");
    entries.emplace_back(time, *file);
  }
  if (!closed) throw Error(path, "truncated: no </Collection>");
  return entries;
}

}  // namespace hand::io
