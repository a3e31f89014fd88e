#pragma once

#include <nlohmann/json.hpp>

#include "lasernet/detector/box.h"

namespace lasernet::tools {

// A box as docs/sequence-format.md writes it: {"center": [x, y], "heading", "length", "width"}.
inline detector::Box box_from_json(const nlohmann::json& j) {
  return {j.at("center")[0].get<float>(), j.at("center")[1].get<float>(), j.at("heading").get<float>(),
          j.at("length").get<float>(), j.at("width").get<float>()};
}

}  // namespace lasernet::tools
