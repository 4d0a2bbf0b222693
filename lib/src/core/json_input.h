#pragma once
/// @file json_input.h
/// Reading JSON input files (Slicer markups, fit files, study files) strictly: a parse
/// error names the file and line, a number out of range is an error rather than a library
/// exception, and a key given twice in one object is refused, since the JSON standard
/// leaves its meaning open and a silently kept second value hides a user's typo.
/// Header-only and internal to the library (not installed): included as
/// "core/json_input.h" by the modules that read JSON (docs/architecture.md, "Public headers").

#include "osteoscale/core/error.h"
#include "osteoscale/core/text_fields.h"

#include <nlohmann/json.hpp>

#include <set>
#include <string>
#include <string_view>
#include <vector>

namespace osteoscale {

/// Parses @p text (from @p origin, for messages). @p comments allows // and /* */ comments.
/// @throws ParseError naming origin, the line where known, and a duplicate key
inline nlohmann::json parseJsonInput(std::string_view text, const std::string& origin, bool comments = false) {
  // The keys seen so far in each open object: a set, so that an object of many keys costs
  // O(k log k), not O(k^2).
  std::vector<std::set<std::string>> keys;
  std::string duplicate;
  const nlohmann::json::parser_callback_t check = [&](int, nlohmann::json::parse_event_t event, nlohmann::json& parsed) {
    if (event == nlohmann::json::parse_event_t::object_start) keys.emplace_back();
    if (event == nlohmann::json::parse_event_t::object_end && !keys.empty()) keys.pop_back();
    if (event == nlohmann::json::parse_event_t::key && !keys.empty() && duplicate.empty() &&
        !keys.back().insert(parsed.get<std::string>()).second) {
      duplicate = parsed.get<std::string>();
    }
    return true;
  };
  nlohmann::json root;
  try {
    root = nlohmann::json::parse(text.begin(), text.end(), check, true, comments);
  } catch (const nlohmann::json::exception& e) {  // parse_error, and out_of_range for huge numbers
    const auto* located = dynamic_cast<const nlohmann::json::parse_error*>(&e);
    const std::size_t byte = located != nullptr && located->byte > 0 ? located->byte - 1 : 0;
    throw ParseError(origin, located != nullptr ? text::lineOfOffset(text, byte) : 0,
                     std::string("not valid JSON: ") + e.what());
  }
  if (!duplicate.empty()) {
    throw ParseError(origin, 0, "the key '" + text::printable(duplicate, 80) +
                                    "' appears twice in one object; JSON leaves its meaning open, so remove one");
  }
  return root;
}

}  // namespace osteoscale
