#include "osteoscale/units.h"

#include "osteoscale/text_fields.h"

#include "osteoscale/error.h"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>

namespace osteoscale {

double millimetresPer(LengthUnit unit) noexcept {
  switch (unit) {
    case LengthUnit::Millimetre: return 1.0;
    case LengthUnit::Centimetre: return 10.0;
    case LengthUnit::Metre: return 1000.0;
  }
  return 1.0;
}

std::string_view unitName(LengthUnit unit) noexcept {
  switch (unit) {
    case LengthUnit::Millimetre: return "mm";
    case LengthUnit::Centimetre: return "cm";
    case LengthUnit::Metre: return "m";
  }
  return "mm";
}

LengthUnit parseLengthUnit(std::string_view text) {
  const std::string lower = text::lowercase(text);
  if (lower == "mm" || lower == "millimeter" || lower == "millimeters" || lower == "millimetre" ||
      lower == "millimetres")
    return LengthUnit::Millimetre;
  if (lower == "cm" || lower == "centimeter" || lower == "centimeters" || lower == "centimetre" ||
      lower == "centimetres")
    return LengthUnit::Centimetre;
  if (lower == "m" || lower == "meter" || lower == "meters" || lower == "metre" || lower == "metres")
    return LengthUnit::Metre;
  throw InvalidArgumentError(fmt::format("unknown length unit '{}' (use mm, cm or m)", text));
}

}  // namespace osteoscale
