#pragma once
#include <sstream>
#include <string>

namespace hand::log {

enum class Level { Quiet = 0, Normal = 1, Verbose = 2 };

/// The process-wide verbosity (set once by the tool helper from -v / --quiet).
void set_level(Level level);
Level level();

/// Messages go to stderr, one line each, thread-safe; stdout is kept for results.
void info(const std::string& message);     ///< shown unless --quiet
void verbose(const std::string& message);  ///< shown with -v
void warn(const std::string& message);     ///< always shown, prefixed "warning: "
void error(const std::string& message);    ///< always shown, prefixed "error: "

/// Concatenates its arguments with operator<< into one string.
template <typename... Args>
std::string str(const Args&... args) {
  std::ostringstream s;
  (s << ... << args);
  return s.str();
}

}  // namespace hand::log
