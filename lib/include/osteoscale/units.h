#pragma once
/// @file units.h
/// Length units. Inside osteoscale every coordinate is in millimetres; files are
/// converted once, at load, and outputs state the unit they are written in.

#include <string>
#include <string_view>

namespace osteoscale {

/// A length unit a file may be written in.
enum class LengthUnit { Millimetre, Centimetre, Metre };

/// Millimetres per one @p unit (1, 10 or 1000).
double millimetresPer(LengthUnit unit) noexcept;

/// The short name used in files and messages: "mm", "cm" or "m".
std::string_view unitName(LengthUnit unit) noexcept;

/// Parses "mm", "cm", "m" (and the spelled-out forms such as "millimeters").
/// @throws InvalidArgumentError listing the accepted names.
LengthUnit parseLengthUnit(std::string_view text);

}  // namespace osteoscale
