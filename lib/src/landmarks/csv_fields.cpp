#include "csv_fields.h"

#include "osteoscale/error.h"

#include <fmt/format.h>

namespace osteoscale::landmarks_detail {

void appendUnique(LandmarkSet& set, Landmark landmark, const std::string& origin, std::size_t line,
                  std::unordered_map<std::string, std::size_t>& seen) {
  if (landmark.name.empty()) throw ParseError(origin, line, "empty landmark name");
  if (!isValidUtf8(landmark.name)) throw ParseError(origin, line, "landmark name is not valid UTF-8");
  if (const auto found = seen.find(landmark.name); found != seen.end()) {
    throw ParseError(origin, line,
                     fmt::format("duplicate landmark name '{}' (first on line {})", landmark.name, found->second));
  }
  seen.emplace(landmark.name, line);
  set.landmarks.push_back(std::move(landmark));
}

}  // namespace osteoscale::landmarks_detail
