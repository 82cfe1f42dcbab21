// ParaView collections (.pvd): <VTKFile type="Collection"><Collection><DataSet timestep=".."
// group="" part="0" file=".."/>...</Collection></VTKFile>. Read with a small XML tag scanner
// (no DTDs, CDATA or namespaces, none of which .pvd files use), so that errors name the file.
#include <charconv>
#include <cmath>
#include <string>
#include <string_view>
#include <system_error>
#include <utility>
#include <vector>

#include "hand/core/error.h"
#include "hand/core/log.h"
#include "hand/io/output.h"
#include "hand/io/tet_io.h"
#include "text_scan.h"

namespace hand::io {
namespace {

struct Tag {
  std::string name;  // "/Collection" for a closing tag
  std::vector<std::pair<std::string, std::string>> attributes;
  int line = 0;
  const std::string* get(const std::string& key) const {
    for (const auto& kv : attributes)
      if (kv.first == key) return &kv.second;
    return nullptr;
  }
};

std::string xml_escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      case '\'': out += "&apos;"; break;
      default: out += c;
    }
  }
  return out;
}

std::string xml_unescape(std::string_view s, const std::string& path, int line) {
  std::string out;
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (s[i] != '&') {
      out += s[i];
      continue;
    }
    const auto semi = s.find(';', i);
    if (semi == std::string_view::npos)
      throw Error(path, text::at_line(line) + "unterminated '&' entity in an attribute");
    const std::string_view ent = s.substr(i + 1, semi - i - 1);
    if (ent == "amp") out += '&';
    else if (ent == "lt") out += '<';
    else if (ent == "gt") out += '>';
    else if (ent == "quot") out += '"';
    else if (ent == "apos") out += '\'';
    else if (!ent.empty() && ent[0] == '#') {
      int code = 0;
      const bool hex = ent.size() > 1 && (ent[1] == 'x' || ent[1] == 'X');
      std::string_view digits = ent.substr(hex ? 2 : 1);
      auto r = std::from_chars(digits.data(), digits.data() + digits.size(), code, hex ? 16 : 10);
      if (r.ec != std::errc() || code <= 0 || code > 127)
        throw Error(path, text::at_line(line) + "unsupported character reference &" +
                              std::string(ent) + ";");
      out += static_cast<char>(code);
    } else {
      throw Error(path, text::at_line(line) + "unknown entity &" + std::string(ent) + ";");
    }
    i = semi;
  }
  return out;
}

std::vector<Tag> scan_tags(const std::string& path, const std::string& data) {
  std::vector<Tag> tags;
  std::size_t p = 0;
  int line = 1;
  auto advance_to = [&](std::size_t q) {
    for (; p < q && p < data.size(); ++p)
      if (data[p] == '\n') ++line;
  };
  auto skip_past = [&](const char* end, const char* what) {
    const auto q = data.find(end, p);
    if (q == std::string::npos) throw Error(path, text::at_line(line) + "unterminated " + what);
    advance_to(q + std::string_view(end).size());
  };
  for (;;) {
    const auto lt = data.find('<', p);
    if (lt == std::string::npos) break;
    advance_to(lt);
    if (data.compare(p, 4, "<!--") == 0) {
      skip_past("-->", "comment");
      continue;
    }
    if (data.compare(p, 2, "<?") == 0 || data.compare(p, 2, "<!") == 0) {
      skip_past(">", "declaration");
      continue;
    }
    Tag tag;
    tag.line = line;
    std::size_t q = p + 1;
    while (q < data.size() && !text::is_space(data[q]) && data[q] != '\n' && data[q] != '>' &&
           data[q] != '/')
      ++q;
    if (q < data.size() && data[q] == '/' && q == p + 1) {  // closing tag
      ++q;
      while (q < data.size() && !text::is_space(data[q]) && data[q] != '\n' && data[q] != '>') ++q;
    }
    tag.name = data.substr(p + 1, q - p - 1);
    for (;;) {
      while (q < data.size() && (text::is_space(data[q]) || data[q] == '\n')) ++q;
      if (q >= data.size()) throw Error(path, text::at_line(line) + "truncated: tag <" + tag.name +
                                                  " is not closed");
      if (data[q] == '>') break;
      if (data[q] == '/' && q + 1 < data.size() && data[q + 1] == '>') {
        ++q;
        break;
      }
      const std::size_t k = q;
      while (q < data.size() && data[q] != '=' && !text::is_space(data[q]) && data[q] != '\n' &&
             data[q] != '>')
        ++q;
      const std::string key = data.substr(k, q - k);
      while (q < data.size() && (text::is_space(data[q]) || data[q] == '\n')) ++q;
      if (q >= data.size() || data[q] != '=' || key.empty())
        throw Error(path, text::at_line(line) + "malformed attribute in <" + tag.name + ">");
      ++q;
      while (q < data.size() && (text::is_space(data[q]) || data[q] == '\n')) ++q;
      if (q >= data.size() || (data[q] != '"' && data[q] != '\''))
        throw Error(path, text::at_line(line) + "attribute " + key + " has no quoted value");
      const char quote = data[q++];
      const auto end = data.find(quote, q);
      if (end == std::string::npos)
        throw Error(path, text::at_line(line) + "truncated: attribute " + key + " is not closed");
      tag.attributes.emplace_back(key, xml_unescape(std::string_view(data).substr(q, end - q),
                                                    path, line));
      q = end + 1;
    }
    advance_to(q + 1);
    tags.push_back(std::move(tag));
  }
  return tags;
}

}  // namespace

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
    s += "\" group=\"\" part=\"0\" file=\"" + xml_escape(file) + "\"/>\n";
  }
  s += "  </Collection>\n</VTKFile>\n";
  write_text_file(path, s);
}

PvdEntries read_pvd(const std::string& path) {
  const std::string data = read_text_file(path);
  const std::vector<Tag> tags = scan_tags(path, data);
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
    const Tag& t = tags[i];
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
