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

/// Two lengths that should be alike differ by @p ratio (either way round): the unit
/// pair whose factor explains it, "m and mm" (1000), "m and cm" (100), "cm and mm" (10)
/// or "inches and mm" (25.4), or empty when none lies within a factor of @p tolerance
/// of it. 1.6 keeps all four apart; sizes that only roughly follow the unit (the spread
/// of a cluster of points against a bone's) need more, and 3 still keeps m/mm and m/cm
/// apart (the factors between cm/mm and inches/mm then overlap, and the first is named).
std::string unitMixUp(double ratio, double tolerance = 1.6);

}  // namespace osteoscale
