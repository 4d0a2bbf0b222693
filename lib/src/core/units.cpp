#include "osteoscale/core/units.h"

#include "osteoscale/core/text_fields.h"

#include "osteoscale/core/error.h"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <utility>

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

std::string unitMixUp(double ratio, double tolerance) {
  if (!(ratio > 0.0) || !std::isfinite(ratio)) return {};
  const double r = std::max(ratio, 1.0 / ratio);
  constexpr std::pair<double, const char*> kFactors[] = {
      {10.0, "cm and mm"}, {25.4, "inches and mm"}, {100.0, "m and cm"}, {1000.0, "m and mm"}};
  for (const auto& [factor, pair] : kFactors) {
    if (r > factor / tolerance && r < factor * tolerance) return pair;
  }
  return {};
}

}  // namespace osteoscale
