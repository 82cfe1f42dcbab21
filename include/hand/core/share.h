#pragma once
#include <string>

namespace hand {

/// The folder of shipped data (default skeleton, colour tables): $HAND_SHARE if set, else
/// ../share next to the executable (installed layout), else the source tree's share/.
std::string share_dir();

/// share_dir() + "/" + name; throws hand::Error when the file is not there.
std::string share_file(const std::string& name);

}  // namespace hand
