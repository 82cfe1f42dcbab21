#pragma once
#include <Eigen/Core>
#include <string>
#include <vector>

namespace hand::io {

/// A CSV table: a header row and rows of cells (RFC 4180 quoting on read and write).
struct CsvTable {
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;

  /// Index of a column; throws hand::Error naming `what` when absent.
  int column(const std::string& name, const std::string& what = "csv") const;
};

/// Throws hand::Error naming the file for unreadable files and ragged rows. Blank lines and
/// lines starting with '#' are skipped.
CsvTable read_csv(const std::string& path);
void write_csv(const std::string& path, const CsvTable& table);

/// All cells as numbers (#rows by #columns); throws hand::Error naming file, row, column.
Eigen::MatrixXd csv_numbers(const CsvTable& table, const std::string& what);

/// A whole cell (surrounding blanks allowed) as a finite number; throws hand::Error
/// "WHAT: 'CELL' is not a finite number" otherwise.
double parse_number(const std::string& cell, const std::string& what);
/// Shortest text that reads back to the same double.
std::string format_number(double value);

}  // namespace hand::io
