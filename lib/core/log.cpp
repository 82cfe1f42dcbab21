#include "hand/core/log.h"

#include <atomic>
#include <cstdio>
#include <mutex>

namespace hand::log {
namespace {
std::atomic<Level> g_level{Level::Normal};
std::mutex g_mutex;

void emit(const char* prefix, const std::string& message) {
  std::lock_guard<std::mutex> lock(g_mutex);
  std::fprintf(stderr, "%s%s\n", prefix, message.c_str());
  std::fflush(stderr);
}
}  // namespace

void set_level(Level level) { g_level = level; }
Level level() { return g_level; }

void info(const std::string& message) {
  if (g_level >= Level::Normal) emit("", message);
}
void verbose(const std::string& message) {
  if (g_level >= Level::Verbose) emit("", message);
}
void warn(const std::string& message) { emit("warning: ", message); }
void error(const std::string& message) { emit("error: ", message); }

}  // namespace hand::log
