#pragma once
// Private: a small scanner for the markup of VTK XML files (.pvd, and the header part of
// .vtu): tags with their attributes and line numbers. No DTDs, CDATA or namespaces, which
// these files do not use. Throws hand::Error naming the file on malformed markup.
#include <charconv>
#include <string>
#include <string_view>
#include <system_error>
#include <utility>
#include <vector>

#include "hand/core/error.h"
#include "text_scan.h"

namespace hand::io::xml {

struct Tag {
  std::string name;  // "/Collection" for a closing tag
  std::vector<std::pair<std::string, std::string>> attributes;
  int line = 0;
  std::size_t end = 0;  // byte offset just past the tag's '>'
  const std::string* get(const std::string& key) const {
    for (const auto& kv : attributes)
      if (kv.first == key) return &kv.second;
    return nullptr;
  }
};

inline std::string escape(const std::string& s) {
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

inline std::string unescape(std::string_view s, const std::string& path, int line) {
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
    if (ent == "amp") {
      out += '&';
    } else if (ent == "lt") {
      out += '<';
    } else if (ent == "gt") {
      out += '>';
    } else if (ent == "quot") {
      out += '"';
    } else if (ent == "apos") {
      out += '\'';
    } else if (!ent.empty() && ent[0] == '#') {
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

/// All tags up to and including the first one named `stop_at` (e.g. "AppendedData", after
/// which binary data follows), or to the end.
inline std::vector<Tag> scan_tags(const std::string& path, std::string_view data,
                                  const std::string& stop_at = "") {
  std::vector<Tag> tags;
  std::size_t p = 0;
  int line = 1;
  auto blank = [](char c) { return text::is_space(c) || c == '\n'; };
  auto advance_to = [&](std::size_t q) {
    for (; p < q && p < data.size(); ++p)
      if (data[p] == '\n') ++line;
  };
  auto skip_past = [&](std::string_view end, const char* what) {
    const auto q = data.find(end, p);
    if (q == std::string_view::npos)
      throw Error(path, text::at_line(line) + "truncated: unterminated " + what);
    advance_to(q + end.size());
  };
  for (;;) {
    const auto lt = data.find('<', p);
    if (lt == std::string_view::npos) break;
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
    if (q < data.size() && data[q] == '/') ++q;
    while (q < data.size() && !blank(data[q]) && data[q] != '>' && data[q] != '/') ++q;
    tag.name = std::string(data.substr(p + 1, q - p - 1));
    if (tag.name.empty() || tag.name == "/")
      throw Error(path, text::at_line(line) + "malformed tag");
    for (;;) {
      while (q < data.size() && blank(data[q])) ++q;
      if (q >= data.size())
        throw Error(path, text::at_line(line) + "truncated: tag <" + tag.name + " is not closed");
      if (data[q] == '>') break;
      if (data[q] == '/' && q + 1 < data.size() && data[q + 1] == '>') {
        ++q;
        break;
      }
      const std::size_t k = q;
      while (q < data.size() && data[q] != '=' && !blank(data[q]) && data[q] != '>') ++q;
      const std::string key(data.substr(k, q - k));
      while (q < data.size() && blank(data[q])) ++q;
      if (q >= data.size() || data[q] != '=' || key.empty())
        throw Error(path, text::at_line(line) + "malformed attribute in <" + tag.name + ">");
      ++q;
      while (q < data.size() && blank(data[q])) ++q;
      if (q >= data.size() || (data[q] != '"' && data[q] != '\''))
        throw Error(path, text::at_line(line) + "attribute " + key + " has no quoted value");
      const char quote = data[q++];
      const auto end = data.find(quote, q);
      if (end == std::string_view::npos)
        throw Error(path, text::at_line(line) + "truncated: attribute " + key + " is not closed");
      tag.attributes.emplace_back(key, unescape(data.substr(q, end - q), path, line));
      q = end + 1;
    }
    tag.end = q + 1;
    advance_to(q + 1);
    const bool stop = !stop_at.empty() && tag.name == stop_at;
    tags.push_back(std::move(tag));
    if (stop) break;
  }
  return tags;
}

}  // namespace hand::io::xml
