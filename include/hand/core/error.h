#pragma once
#include <stdexcept>
#include <string>

namespace hand {

/// Process exit codes shared by every tool (DESIGN.md).
enum ExitCode : int {
  kExitOk = 0,           ///< success
  kExitUsage = 1,        ///< bad command line
  kExitBadInput = 2,     ///< unreadable, inconsistent or out-of-range input data
  kExitNotConverged = 3, ///< a computation did not converge or failed a quality check
  kExitInternal = 4,     ///< a bug: anything else
};

/// Bad input or I/O failure. The message names the file, the item and what is wrong;
/// tools catch it in main, print it and exit with kExitBadInput.
class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& message) : std::runtime_error(message) {}
  /// "FILE: what" — the usual form.
  Error(const std::string& file, const std::string& what)
      : std::runtime_error(file.empty() ? what : file + ": " + what) {}
};

/// A computation that ran but failed its quality check; tools exit with kExitNotConverged.
class QualityError : public std::runtime_error {
 public:
  explicit QualityError(const std::string& message) : std::runtime_error(message) {}
};

}  // namespace hand
