#include "csv_fields.h"

#include "osteoscale/core/error.h"

#include <fmt/format.h>

#include <algorithm>
#include <functional>

namespace osteoscale::landmarks_detail {

void UniqueNames::add(std::string_view name, std::size_t line, std::size_t index) {
  entries_.push_back({std::hash<std::string_view>{}(name), line, index});
}

void UniqueNames::check(const LandmarkSet& set, const std::string& origin) {
  std::sort(entries_.begin(), entries_.end(),
            [](const Entry& a, const Entry& b) { return a.hash != b.hash ? a.hash < b.hash : a.line < b.line; });
  // Within each run of one hash, a name equal to an earlier one is a repeat; the repeat
  // reported is the one a reader meets first.
  const Entry* first_repeat = nullptr;
  const Entry* its_original = nullptr;
  for (std::size_t start = 0; start < entries_.size();) {
    std::size_t end = start + 1;
    while (end < entries_.size() && entries_[end].hash == entries_[start].hash) ++end;
    for (std::size_t j = start + 1; j < end; ++j) {
      for (std::size_t i = start; i < j; ++i) {
        if (set.landmarks[entries_[i].index].name != set.landmarks[entries_[j].index].name) continue;
        if (first_repeat == nullptr || entries_[j].line < first_repeat->line) {
          first_repeat = &entries_[j];
          its_original = &entries_[i];
        }
        break;
      }
    }
    start = end;
  }
  if (first_repeat != nullptr) {
    throw ParseError(origin, first_repeat->line,
                     fmt::format("duplicate landmark name '{}' (first on line {})",
                                 set.landmarks[first_repeat->index].name, its_original->line));
  }
}

void appendUnique(LandmarkSet& set, Landmark landmark, const std::string& origin, std::size_t line,
                  UniqueNames& names) {
  if (landmark.name.empty()) throw ParseError(origin, line, "empty landmark name");
  text::checkPlainName(landmark.name, "landmark name", origin, line);
  if (!isValidUtf8(landmark.name)) throw ParseError(origin, line, "landmark name is not valid UTF-8");
  names.add(landmark.name, line, set.landmarks.size());
  set.landmarks.push_back(std::move(landmark));
}

}  // namespace osteoscale::landmarks_detail
