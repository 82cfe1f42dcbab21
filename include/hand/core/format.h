#pragma once
#include <string>

namespace hand {

/// x with `digits` digits after the point ("%.*f"), for result lines, messages and tables.
std::string fixed(double x, int digits);

}  // namespace hand
