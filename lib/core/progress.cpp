#include "hand/core/progress.h"

#include <unistd.h>

#include <cstdio>

#include "hand/core/log.h"

namespace hand {
namespace {
std::string format_duration(double s) {
  char buf[32];
  if (s < 0) s = 0;
  int h = static_cast<int>(s / 3600), m = static_cast<int>(s / 60) % 60,
      sec = static_cast<int>(s) % 60;
  if (h > 0)
    std::snprintf(buf, sizeof buf, "%dh%02dm", h, m);
  else
    std::snprintf(buf, sizeof buf, "%dm%02ds", m, sec);
  return buf;
}
}  // namespace

Progress::Progress(std::string label, std::size_t total)
    : label_(std::move(label)), total_(total), start_(std::chrono::steady_clock::now()),
      last_(start_) {
  tty_ = isatty(STDERR_FILENO) != 0;
  enabled_ = log::level() >= log::Level::Normal && total_ > 0;
}

Progress::~Progress() { finish(); }

void Progress::advance(std::size_t n) {
  done_ += n;
  if (!enabled_) return;
  auto now = std::chrono::steady_clock::now();
  // Terminal: redraw at most 10 times a second. Batch log: a line every 5 seconds.
  double interval = tty_ ? 0.1 : 5.0;
  std::unique_lock<std::mutex> lock(mutex_, std::try_to_lock);
  if (!lock.owns_lock() || finished_) return;
  if (std::chrono::duration<double>(now - last_).count() < interval) return;
  last_ = now;
  report(false);
}

void Progress::finish() {
  if (!enabled_) return;
  std::lock_guard<std::mutex> lock(mutex_);
  if (finished_) return;
  finished_ = true;
  // Only worth a final line when a report was shown, i.e. the work took a while.
  if (last_ != start_) report(true);
}

void Progress::report(bool final_line) {
  std::size_t done = std::min<std::size_t>(done_.load(), total_);
  double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  double frac = total_ ? static_cast<double>(done) / total_ : 1.0;
  double eta = frac > 0 ? elapsed * (1 - frac) / frac : 0;
  if (tty_) {
    const int width = 30;
    int filled = static_cast<int>(frac * width);
    std::string bar(filled, '#');
    bar.resize(width, '.');
    std::fprintf(stderr, "\r%s [%s] %3d%% %zu/%zu  %s %s%s", label_.c_str(), bar.c_str(),
                 static_cast<int>(frac * 100), done, total_,
                 final_line ? "took" : "eta",
                 format_duration(final_line ? elapsed : eta).c_str(), final_line ? "\n" : "");
  } else {
    std::fprintf(stderr, "%s: %zu/%zu (%d%%), %s elapsed%s%s\n", label_.c_str(), done, total_,
                 static_cast<int>(frac * 100), format_duration(elapsed).c_str(),
                 final_line ? "" : ", eta ", final_line ? "" : format_duration(eta).c_str());
  }
  std::fflush(stderr);
}

}  // namespace hand
