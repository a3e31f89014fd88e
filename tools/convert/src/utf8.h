#pragma once

#include <string>

namespace lasernet::convert {

// Whether `s` is well-formed UTF-8 (shortest forms, no surrogates, at most U+10FFFF): what
// nlohmann::json accepts when it writes a string. Text from ONNX's protobuf and from a pickle is not
// checked by its format, and a configuration made of it is written as JSON.
bool valid_utf8(const std::string& s);

}  // namespace lasernet::convert
