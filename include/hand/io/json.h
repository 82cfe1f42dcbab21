#pragma once
#include <nlohmann/json.hpp>
#include <string>

namespace hand::io {

/// Parses a JSON file; throws hand::Error("FILE: ...") with the parser's position on error.
nlohmann::json read_json(const std::string& path);

/// Writes pretty-printed JSON (2 spaces, trailing newline) through a staged temporary file.
void write_json(const std::string& path, const nlohmann::json& value);

}  // namespace hand::io
