#pragma once

#include <string>
#include <vector>

namespace lasernet::model_io {

// Every configuration object is read strictly: a key that no reader knows is an error, since a
// misspelt setting ("score_treshold") would otherwise be dropped in silence and its default used.
// This is the message's tail: "is not a known field; did you mean 'score_threshold'? (known: ...)".
std::string unknown_field_problem(const std::string& key, const std::vector<std::string>& known);

// The known name with the fewest single-character edits from `key` (the first of equals).
std::string nearest_name(const std::string& key, const std::vector<std::string>& known);

}  // namespace lasernet::model_io
