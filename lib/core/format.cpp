#include "hand/core/format.h"

#include <cstdio>

namespace hand {

std::string fixed(double x, int digits) {
  char b[64];
  std::snprintf(b, sizeof b, "%.*f", digits, x);
  return b;
}

}  // namespace hand
