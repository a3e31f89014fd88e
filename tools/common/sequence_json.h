#pragma once

#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>

#include "lasernet/detector/box.h"
#include "lasernet/model_io/file_bytes.h"

namespace lasernet::tools {

// A JSON file read through the bounded reader; a parse error names the file (nlohmann's own message
// says only "line 1, column 1").
inline nlohmann::json read_json_file(const std::string& path) {
  try {
    return nlohmann::json::parse(model_io::read_text_file(path));
  } catch (const nlohmann::json::exception& e) {  // parse_error, and out_of_range for a number like 1e605
    throw std::runtime_error(path + ": not valid JSON: " + e.what());
  }
}

// A box as docs/sequence-format.md writes it: {"center": [x, y], "heading", "length", "width"}.
inline detector::Box box_from_json(const nlohmann::json& j) {
  return {j.at("center")[0].get<float>(), j.at("center")[1].get<float>(), j.at("heading").get<float>(),
          j.at("length").get<float>(), j.at("width").get<float>()};
}

}  // namespace lasernet::tools
