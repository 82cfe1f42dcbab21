#pragma once
// Private helpers for the line-oriented text mesh formats (OBJ, OFF, ASCII PLY/STL, TetGen,
// Gmsh, Vega): a line cursor that counts lines for error messages, whitespace tokens, and
// strict, locale-independent number parsing (std::from_chars) that rejects trailing junk.
#include <charconv>
#include <cmath>
#include <cstddef>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

namespace hand::io::text {

inline bool is_space(char c) {
  return c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v';
}

/// Walks a text one line at a time; line() is the 1-based number of the last line returned.
class Lines {
 public:
  explicit Lines(std::string_view text) : text_(text) {}
  bool next(std::string_view& out) {
    if (pos_ >= text_.size()) return false;
    std::size_t end = text_.find('\n', pos_);
    if (end == std::string_view::npos) end = text_.size();
    out = text_.substr(pos_, end - pos_);
    while (!out.empty() && out.back() == '\r') out.remove_suffix(1);
    pos_ = end + 1;
    ++line_;
    return true;
  }
  int line() const { return line_; }
  std::size_t offset() const { return pos_; }

  static std::string_view trim(std::string_view s) {
    while (!s.empty() && is_space(s.front())) s.remove_prefix(1);
    while (!s.empty() && is_space(s.back())) s.remove_suffix(1);
    return s;
  }

 private:
  std::string_view text_;
  std::size_t pos_ = 0;
  int line_ = 0;
};

/// Next line with the part from `comment` on removed, trimmed, and not empty.
inline bool next_data_line(Lines& lines, std::string_view& out, char comment = '#') {
  std::string_view l;
  while (lines.next(l)) {
    l = Lines::trim(l.substr(0, l.find(comment)));
    if (!l.empty()) {
      out = l;
      return true;
    }
  }
  return false;
}

/// Splits at blanks (and at any character in `extra_separators`), skipping empty tokens.
inline void split(std::string_view s, std::vector<std::string_view>& out,
                  std::string_view extra_separators = {}) {
  out.clear();
  std::size_t i = 0;
  auto sep = [&](char c) {
    return is_space(c) || extra_separators.find(c) != std::string_view::npos;
  };
  while (i < s.size()) {
    while (i < s.size() && sep(s[i])) ++i;
    std::size_t b = i;
    while (i < s.size() && !sep(s[i])) ++i;
    if (i > b) out.push_back(s.substr(b, i - b));
  }
}

/// The whole token as a finite double ("nan", "inf", "1e999" and "1.5x" are rejected).
inline bool to_double(std::string_view t, double& v) {
  if (!t.empty() && t.front() == '+') t.remove_prefix(1);
  if (t.empty()) return false;
  auto r = std::from_chars(t.data(), t.data() + t.size(), v);
  return r.ec == std::errc() && r.ptr == t.data() + t.size() && std::isfinite(v);
}

/// The whole token as an int.
inline bool to_int(std::string_view t, int& v) {
  if (!t.empty() && t.front() == '+') t.remove_prefix(1);
  if (t.empty()) return false;
  auto r = std::from_chars(t.data(), t.data() + t.size(), v);
  return r.ec == std::errc() && r.ptr == t.data() + t.size();
}

/// Shortest decimal text that reads back to the same double.
inline void append_number(std::string& out, double v) {
  char buf[32];
  auto r = std::to_chars(buf, buf + sizeof buf, v);
  out.append(buf, r.ptr);
}
inline void append_number(std::string& out, long long v) {
  char buf[24];
  auto r = std::to_chars(buf, buf + sizeof buf, v);
  out.append(buf, r.ptr);
}
inline void append_number(std::string& out, int v) {
  append_number(out, static_cast<long long>(v));
}

/// One line per row of `M`: its 1-based index, then its values, space separated (the node
/// blocks of Gmsh and Vega files).
template <typename Matrix>
void append_numbered_rows(std::string& out, const Matrix& M, long long value_offset = 0) {
  for (long long i = 0; i < static_cast<long long>(M.rows()); ++i) {
    append_number(out, i + 1);
    for (long long k = 0; k < static_cast<long long>(M.cols()); ++k) {
      out += ' ';
      append_number(out, M(i, k) + static_cast<typename Matrix::Scalar>(value_offset));
    }
    out += '\n';
  }
}

/// Quotes a token for an error message, shortened when long.
inline std::string quoted(std::string_view t) {
  if (t.size() > 40) return "'" + std::string(t.substr(0, 37)) + "...'";
  return "'" + std::string(t) + "'";
}

/// "line 12: " prefix for messages.
inline std::string at_line(int line) { return "line " + std::to_string(line) + ": "; }

}  // namespace hand::io::text
