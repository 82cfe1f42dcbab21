#include "hand/io/csv.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <sstream>

#include "hand/core/error.h"
#include "hand/io/output.h"

namespace hand::io {
namespace {

// Splits one logical record starting at `pos`; quoted cells may hold commas, quotes and
// newlines. Returns false at end of input.
bool next_record(const std::string& text, std::size_t& pos, std::vector<std::string>& cells,
                 const std::string& path, int line) {
  cells.clear();
  if (pos >= text.size()) return false;
  std::string cell;
  bool quoted = false, was_quoted = false;
  while (pos < text.size()) {
    char c = text[pos++];
    if (quoted) {
      if (c == '"') {
        if (pos < text.size() && text[pos] == '"') {
          cell += '"';
          ++pos;
        } else {
          quoted = false;
        }
      } else {
        cell += c;
      }
    } else if (c == '"' && cell.empty() && !was_quoted) {
      quoted = was_quoted = true;
    } else if (c == ',') {
      cells.push_back(cell);
      cell.clear();
      was_quoted = false;
    } else if (c == '\n') {
      break;
    } else if (c != '\r') {
      cell += c;
    }
  }
  if (quoted) throw Error(path, "line " + std::to_string(line) + ": unterminated quote");
  cells.push_back(cell);
  return true;
}

std::string quote(const std::string& cell) {
  if (cell.find_first_of(",\"\n\r") == std::string::npos) return cell;
  std::string q = "\"";
  for (char c : cell) q += (c == '"') ? std::string("\"\"") : std::string(1, c);
  return q + "\"";
}

std::string trim(const std::string& s) {
  auto b = s.find_first_not_of(" \t");
  if (b == std::string::npos) return "";
  auto e = s.find_last_not_of(" \t");
  return s.substr(b, e - b + 1);
}

}  // namespace

int CsvTable::column(const std::string& name, const std::string& what) const {
  for (std::size_t i = 0; i < header.size(); ++i)
    if (header[i] == name) return static_cast<int>(i);
  throw Error(what, "no column named '" + name + "'");
}

CsvTable read_csv(const std::string& path) {
  std::string text = read_text_file(path);
  CsvTable table;
  std::size_t pos = 0;
  std::vector<std::string> cells;
  int line = 0;
  bool have_header = false;
  while (next_record(text, pos, cells, path, ++line)) {
    if (cells.size() == 1 && trim(cells[0]).empty()) continue;
    if (!cells.empty() && !cells[0].empty() && cells[0][0] == '#') continue;
    for (auto& c : cells) c = trim(c);
    if (!have_header) {
      table.header = cells;
      have_header = true;
      continue;
    }
    if (cells.size() != table.header.size())
      throw Error(path, "line " + std::to_string(line) + ": " + std::to_string(cells.size()) +
                            " cells, the header has " + std::to_string(table.header.size()));
    table.rows.push_back(cells);
  }
  if (!have_header) throw Error(path, "no header row");
  return table;
}

void write_csv(const std::string& path, const CsvTable& table) {
  std::ostringstream s;
  auto row_out = [&](const std::vector<std::string>& row) {
    for (std::size_t i = 0; i < row.size(); ++i) s << (i ? "," : "") << quote(row[i]);
    s << "\n";
  };
  row_out(table.header);
  for (const auto& r : table.rows) {
    if (r.size() != table.header.size())
      throw Error(path, "internal: row with " + std::to_string(r.size()) + " cells for " +
                            std::to_string(table.header.size()) + " columns");
    row_out(r);
  }
  write_text_file(path, s.str());
}

double parse_number(const std::string& cell, const std::string& what) {
  std::size_t b = cell.find_first_not_of(" \t"), e = cell.find_last_not_of(" \t");
  const std::string t = b == std::string::npos ? std::string() : cell.substr(b, e - b + 1);
  char* end = nullptr;
  const double v = std::strtod(t.c_str(), &end);
  if (t.empty() || end != t.c_str() + t.size() || !std::isfinite(v))
    throw Error(what, "'" + cell + "' is not a finite number");
  return v;
}

Eigen::MatrixXd csv_numbers(const CsvTable& table, const std::string& what) {
  Eigen::MatrixXd M(table.rows.size(), table.header.size());
  for (std::size_t r = 0; r < table.rows.size(); ++r)
    for (std::size_t c = 0; c < table.header.size(); ++c) {
      M(r, c) = parse_number(table.rows[r][c],
                             what + ": row " + std::to_string(r + 1) + ", column '" + table.header[c] + "'");
    }
  return M;
}

std::string format_number(double value) {
  char buf[32];
  for (int prec = 6; prec <= 17; ++prec) {
    std::snprintf(buf, sizeof buf, "%.*g", prec, value);
    if (std::strtod(buf, nullptr) == value) break;
  }
  return buf;
}

}  // namespace hand::io
