#include <cstdio>
#include "hand/cli/tool.h"

#include <exception>
#include <new>

#include "hand/core/config.h"
#include "hand/core/error.h"
#include "hand/core/log.h"
#include "hand/core/progress.h"
#include "hand/io/json.h"

namespace hand::cli {

void Summary::time(const std::string& step, double seconds) {
  double before = timings_.contains(step) ? timings_[step].get<double>() : 0.0;
  timings_[step] = before + seconds;
}

Tool::Tool(std::string name, std::string description)
    : name_(std::move(name)), app_(std::move(description), name_) {
  app_.set_version_flag("--version", name_ + " (mrihand) " + HAND_VERSION);
  app_.add_flag("-v,--verbose", verbose_, "More detail on stderr");
  app_.add_flag("-q,--quiet", quiet_, "Only warnings and errors on stderr");
  app_.add_option("--summary", summary_path_, "Write timings and figures of the run as JSON");
  app_.get_formatter()->column_width(32);
}

int Tool::run(int argc, char** argv, const std::function<int()>& body) {
  try {
    app_.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    int code = app_.exit(e);  // prints help/version or the usage error
    return code == 0 ? kExitOk : kExitUsage;
  }
  log::set_level(quiet_ ? log::Level::Quiet : verbose_ ? log::Level::Verbose : log::Level::Normal);

  std::string command;
  for (int i = 0; i < argc; ++i) command += (i ? " " : "") + std::string(argv[i]);
  Timer timer;
  int code = kExitInternal;
  std::string status;
  try {
    code = body();
    status = code == kExitOk ? "ok" : code == kExitNotConverged ? "not converged" : "failed";
  } catch (const Error& e) {
    log::error(e.what());
    return kExitBadInput;
  } catch (const QualityError& e) {
    log::error(e.what());
    code = kExitNotConverged;
    status = std::string("quality check failed: ") + e.what();
  } catch (const CLI::Error& e) {  // a usage problem found after parsing
    log::error(e.what());
    return kExitUsage;
  } catch (const std::bad_alloc&) {
    log::error("out of memory");
    return kExitInternal;
  } catch (const std::exception& e) {
    log::error(std::string("internal error: ") + e.what());
    return kExitInternal;
  }
  double seconds = timer.seconds();
  if (!summary_path_.empty() && (code == kExitOk || code == kExitNotConverged)) {
    nlohmann::json s = {{"tool", name_},     {"version", HAND_VERSION},
                        {"command", command}, {"status", status},
                        {"exit_code", code},  {"seconds", seconds},
                        {"timings", summary_.timings()}, {"figures", summary_.figures()}};
    try {
      io::write_json(summary_path_, s);
    } catch (const Error& e) {
      log::error(e.what());
      return kExitBadInput;
    }
  }
  std::fflush(stdout);  // results before the closing line when both go to one terminal
  if (code == kExitOk) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.2f s", seconds);
    log::info(result_line_.empty() ? name_ + ": done in " + buf : result_line_);
  }
  return code;
}

}  // namespace hand::cli
