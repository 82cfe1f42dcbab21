#include "hand/io/json.h"

#include "hand/core/error.h"
#include "hand/io/output.h"

namespace hand::io {

nlohmann::json read_json(const std::string& path) {
  std::string text = read_text_file(path);
  try {
    return nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    // parse_error, and out_of_range for numbers beyond double (1e999).
    throw Error(path, std::string("not valid JSON: ") + e.what());
  }
}

void write_json(const std::string& path, const nlohmann::json& value) {
  write_text_file(path, value.dump(2) + "\n");
}

}  // namespace hand::io
