#pragma once
// The conventions every mrihand tool shares (DESIGN.md): --help, --version, -v, --quiet,
// --summary FILE.json, one logger, a one-line summary at the end, and the exit codes.
// Only apps include this header (it brings CLI11).
#include <CLI/CLI.hpp>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>

#include "hand/core/format.h"

namespace hand::cli {

/// x with `digits` digits after the point (hand::fixed), for result lines and tables.
using ::hand::fixed;

/// Figures and timings of one run, written by --summary FILE.json as
/// {"tool", "version", "command", "status", "exit_code", "seconds", "timings": {...},
///  "figures": {...}}.
class Summary {
 public:
  /// A figure of the run (counts, accuracy, sizes); nested JSON allowed.
  void set(const std::string& key, nlohmann::json value) { figures_[key] = std::move(value); }
  /// Seconds spent in one named step (added up when called twice with the same name).
  void time(const std::string& step, double seconds);
  const nlohmann::json& figures() const { return figures_; }
  const nlohmann::json& timings() const { return timings_; }

 private:
  nlohmann::json figures_ = nlohmann::json::object();
  nlohmann::json timings_ = nlohmann::json::object();
};

/// One tool's command line and run loop.
///
///   int main(int argc, char** argv) {
///     hand::cli::Tool tool("hinfo", "Print what is in mrihand files");
///     std::vector<std::string> files;
///     tool.app().add_option("files", files)->required();
///     return tool.run(argc, argv, [&] { ...; return 0; });
///   }
///
/// run() parses, sets the log level, calls `body`, and maps outcomes to exit codes:
/// usage errors 1 (also CLI::Error thrown by the body), hand::Error 2, hand::QualityError 3, anything else 4. --summary is
/// written (staged) after the body returns, also for exit code 3, never for 1, 2 or 4.
class Tool {
 public:
  Tool(std::string name, std::string description);
  CLI::App& app() { return app_; }
  Summary& summary() { return summary_; }
  const std::string& name() const { return name_; }
  /// Replaces the default closing line "NAME: done in S s".
  void set_result_line(std::string line) { result_line_ = std::move(line); }
  int run(int argc, char** argv, const std::function<int()>& body);

 private:
  std::string name_;
  CLI::App app_;
  Summary summary_;
  std::string summary_path_;
  std::string result_line_;
  bool verbose_ = false;
  bool quiet_ = false;
};

}  // namespace hand::cli
