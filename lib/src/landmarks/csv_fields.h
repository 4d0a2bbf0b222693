#pragma once
// Helpers private to the landmarks module's parsers.

#include "osteoscale/landmarks.h"
#include "osteoscale/text_fields.h"

#include <cstddef>
#include <string>
#include <unordered_map>

namespace osteoscale::landmarks_detail {

using namespace osteoscale::text;

/// Appends @p landmark to @p set, refusing an empty or repeated name.
/// @param seen  name -> line (or index) where it was first seen
void appendUnique(LandmarkSet& set, Landmark landmark, const std::string& origin, std::size_t line,
                  std::unordered_map<std::string, std::size_t>& seen);

}  // namespace osteoscale::landmarks_detail
