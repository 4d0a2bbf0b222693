#pragma once
// Helpers private to the landmarks module's parsers.

#include "osteoscale/landmarks/landmarks.h"
#include "osteoscale/core/text_fields.h"

#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

namespace osteoscale::landmarks_detail {

using namespace osteoscale::text;

/// The names of a set being parsed, checked for repeats once it is complete: hashes are
/// sorted rather than kept in a node-based map, which spares a million-row table a second
/// of cache misses.
class UniqueNames {
 public:
  /// Notes that landmark @p index of the set, on @p line, is called @p name.
  void add(std::string_view name, std::size_t line, std::size_t index);
  /// @throws ParseError at the first repeated name in file order, naming the line of its
  ///         first use
  void check(const LandmarkSet& set, const std::string& origin);

 private:
  struct Entry {
    std::size_t hash, line, index;
  };
  std::vector<Entry> entries_;
};

/// Appends @p landmark to @p set, refusing an empty, overlong or non-UTF-8 name, and notes
/// its name in @p names (repeats are found by UniqueNames::check()).
void appendUnique(LandmarkSet& set, Landmark landmark, const std::string& origin, std::size_t line,
                  UniqueNames& names);

}  // namespace osteoscale::landmarks_detail
