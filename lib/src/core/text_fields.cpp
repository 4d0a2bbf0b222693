// Field-level helpers shared by the line-oriented text formats (CSV, .fcsv, atlases):
// RFC 4180 record splitting, trimming, and strict, locale-independent numbers.

#include "osteoscale/core/text_fields.h"

#include "osteoscale/core/error.h"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdint>

namespace osteoscale::text {

std::string joinLimited(const std::vector<std::string>& names, std::size_t limit) {
  std::string out;
  for (std::size_t i = 0; i < names.size() && i < limit; ++i) out += (i == 0 ? "" : ", ") + names[i];
  if (names.size() > limit) out += " and " + std::to_string(names.size() - limit) + " more";
  return out;
}

std::string_view trim(std::string_view text) {
  const auto is_space = [](char c) { return c == ' ' || c == '\t'; };
  while (!text.empty() && is_space(text.front())) text.remove_prefix(1);
  while (!text.empty() && is_space(text.back())) text.remove_suffix(1);
  return text;
}

std::string lowercase(std::string_view text) {
  std::string out(text);
  std::transform(out.begin(), out.end(), out.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return out;
}

/// Splits one CSV record into fields (unquoted, outer white space trimmed).
std::vector<std::string> splitRecord(std::string_view line, const std::string& origin, std::size_t line_number) {
  std::vector<std::string> fields;
  std::string field;
  std::size_t i = 0;
  while (true) {
    field.clear();
    // Skip leading blanks before a possible opening quote.
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
    if (i < line.size() && line[i] == '"') {
      ++i;
      bool closed = false;
      while (i < line.size()) {
        if (line[i] == '"') {
          if (i + 1 < line.size() && line[i + 1] == '"') {
            field.push_back('"');
            i += 2;
            continue;
          }
          closed = true;
          ++i;
          break;
        }
        field.push_back(line[i++]);
      }
      if (!closed) throw ParseError(origin, line_number, "unterminated quoted field");
      while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
      if (i < line.size() && line[i] != ',') {
        throw ParseError(origin, line_number, fmt::format("unexpected character '{}' after a quoted field", line[i]));
      }
      fields.push_back(field);
    } else {
      const std::size_t end = std::min(line.find(',', i), line.size());
      fields.emplace_back(trim(line.substr(i, end - i)));
      i = end;
    }
    if (i >= line.size()) break;
    ++i;  // the comma
  }
  return fields;
}

/// A finite double from the whole of @p text (locale-independent).
namespace {

/// from_chars over the whole of @p text, blanks at the ends and a leading '+' allowed.
struct NumberScan {
  double value = 0.0;
  std::errc error = std::errc();
  bool whole = false;  ///< a non-empty text, all of it read
};

NumberScan scanNumber(std::string_view text) {
  const std::string_view body = trim(text);
  NumberScan scan;
  const char* first = body.data();
  const char* last = body.data() + body.size();
  if (!body.empty() && *first == '+') ++first;  // from_chars rejects a leading '+'
  const auto [end, error] = std::from_chars(first, last, scan.value);
  scan.error = error;
  scan.whole = !body.empty() && end == last;
  return scan;
}

}  // namespace

std::optional<double> tryParseNumber(std::string_view text) {
  const NumberScan scan = scanNumber(text);
  if (!scan.whole || scan.error != std::errc() || !std::isfinite(scan.value)) return std::nullopt;
  return scan.value;
}

double parseNumber(const std::string& text, std::string_view column, const std::string& item,
                   const std::string& origin, std::size_t line_number) {
  const NumberScan scan = scanNumber(text);
  if (scan.whole && scan.error == std::errc() && std::isfinite(scan.value)) return scan.value;
  // Not a finite number: which fault it is.
  const char* fault = scan.whole && scan.error == std::errc::result_out_of_range ? "is out of range"
                      : !scan.whole || scan.error != std::errc()                 ? "is not a number"
                                                                                 : "is not finite";
  throw ParseError(origin, line_number, fmt::format("{}: {} {}: '{}'", item, column, fault, text));
}

std::vector<std::string_view> splitLines(std::string_view text) {
  constexpr std::string_view kBom = "\xEF\xBB\xBF";
  if (text.substr(0, kBom.size()) == kBom) text.remove_prefix(kBom.size());
  std::vector<std::string_view> lines;
  std::size_t position = 0;
  while (position <= text.size()) {
    const std::size_t newline = text.find('\n', position);
    std::string_view line =
        text.substr(position, newline == std::string_view::npos ? std::string_view::npos : newline - position);
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    lines.push_back(line);
    if (newline == std::string_view::npos) break;
    position = newline + 1;
  }
  return lines;
}

std::size_t lineOfOffset(std::string_view text, std::size_t offset) {
  offset = std::min(offset, text.size());
  return 1 + static_cast<std::size_t>(std::count(text.begin(), text.begin() + static_cast<std::ptrdiff_t>(offset), '\n'));
}

std::string quoteIfNeeded(const std::string& field) {
  if (field.find_first_of(",\"\r\n#") == std::string::npos && trim(field) == field) return field;
  std::string quoted = "\"";
  for (char c : field) {
    if (c == '"') quoted += "\"\"";
    else quoted += c;
  }
  return quoted + "\"";
}

}  // namespace osteoscale::text

namespace osteoscale::text {

namespace {

/// The length of the valid UTF-8 sequence that starts at @p i of @p text (1 for ASCII),
/// or 0 where none does: a stray continuation byte, a truncated or overlong sequence, a
/// surrogate, or a code point beyond U+10FFFF.
std::size_t utf8SequenceLength(std::string_view text, std::size_t i) {
  const auto c = static_cast<unsigned char>(text[i]);
  if (c < 0x80) return 1;
  std::size_t length = 0;
  std::uint32_t code = 0;
  if ((c & 0xE0) == 0xC0) length = 2, code = c & 0x1F;
  else if ((c & 0xF0) == 0xE0) length = 3, code = c & 0x0F;
  else if ((c & 0xF8) == 0xF0) length = 4, code = c & 0x07;
  else return 0;
  if (i + length > text.size()) return 0;
  for (std::size_t k = 1; k < length; ++k) {
    const auto next = static_cast<unsigned char>(text[i + k]);
    if ((next & 0xC0) != 0x80) return 0;
    code = (code << 6) | (next & 0x3F);
  }
  const std::uint32_t smallest[5] = {0, 0, 0x80, 0x800, 0x10000};
  if (code < smallest[length] || code > 0x10FFFF || (code >= 0xD800 && code <= 0xDFFF)) return 0;
  return length;
}

}  // namespace

bool isValidUtf8(std::string_view text) {
  for (std::size_t i = 0; i < text.size();) {
    const std::size_t length = utf8SequenceLength(text, i);
    if (length == 0) return false;
    i += length;
  }
  return true;
}

LengthUnit resolveUnit(std::optional<LengthUnit> stated, std::optional<LengthUnit> declared, const std::string& origin,
                       std::size_t line) {
  if (stated && declared && *stated != *declared) {
    throw ParseError(origin, line,
                     fmt::format("the file says its unit is {} but {} was declared", unitName(*stated),
                                 unitName(*declared)));
  }
  return stated ? *stated : declared.value_or(LengthUnit::Millimetre);
}

}  // namespace osteoscale::text

namespace osteoscale::text {

std::optional<LengthUnit> unitDirective(std::string_view comment, const std::string& origin, std::size_t line_number) {
  std::string_view body = trim(comment.substr(1));
  const std::string lower = lowercase(body.substr(0, std::min<std::size_t>(body.size(), 5)));
  std::size_t keyword = 0;
  if (lower.rfind("units", 0) == 0) keyword = 5;
  else if (lower.rfind("unit", 0) == 0) keyword = 4;
  else return std::nullopt;
  body = trim(body.substr(keyword));
  if (body.empty() || (body.front() != ':' && body.front() != '=')) return std::nullopt;
  const std::string_view value = trim(body.substr(1));
  try {
    return parseLengthUnit(value);
  } catch (const InvalidArgumentError&) {
    throw ParseError(origin, line_number, fmt::format("unknown unit '{}' (use mm, cm or m)", value));
  }
}

std::string printable(std::string_view text, std::size_t limit) {
  const std::string_view shown = text.substr(0, limit);
  std::string out;
  for (std::size_t i = 0; i < shown.size();) {
    const auto c = static_cast<unsigned char>(shown[i]);
    const std::size_t length = utf8SequenceLength(shown, i);
    // A C1 control (U+0080 to U+009F, such as U+009B, a terminal's CSI) is escaped too.
    const bool c1_control = length == 2 && c == 0xC2 && static_cast<unsigned char>(shown[i + 1]) < 0xA0;
    if (c1_control) {
      out += fmt::format("\\x{:02x}\\x{:02x}", c, static_cast<unsigned char>(shown[i + 1]));
      i += 2;
    } else if (length == 0 || c < 0x20 || c == 0x7f) {
      out += fmt::format("\\x{:02x}", c);  // a control character, or a byte of no valid UTF-8
      ++i;
    } else {
      out.append(shown.substr(i, length));
      i += length;
    }
  }
  if (text.size() > limit) out += "...";
  return out;
}

void checkPlainName(std::string_view name, std::string_view what, const std::string& origin, std::size_t line) {
  if (name.size() > kMaxNameBytes) {
    throw ParseError(origin, line, fmt::format("{} '{}' is {} bytes long; the limit is {} bytes", what,
                                               printable(name, 40), name.size(), kMaxNameBytes));
  }
  for (const unsigned char c : name) {
    if (c < 0x20 || c == 0x7f) {
      throw ParseError(origin, line, fmt::format("{} '{}' holds a control character; names are printed, drawn and "
                                                 "written to files, so they must be plain text",
                                                 what, printable(name)));
    }
  }
}

std::size_t editDistance(std::string_view a, std::string_view b) {
  const std::string x = lowercase(a), y = lowercase(b);
  std::vector<std::size_t> row(y.size() + 1);
  for (std::size_t j = 0; j <= y.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= x.size(); ++i) {
    std::size_t diagonal = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= y.size(); ++j) {
      const std::size_t above = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (x[i - 1] == y[j - 1] ? 0 : 1)});
      diagonal = above;
    }
  }
  return row[y.size()];
}

std::vector<std::string> nearestNames(std::string_view name, const std::vector<std::string>& candidates,
                                      std::size_t count) {
  std::vector<std::pair<std::size_t, std::string>> scored;
  for (const std::string& candidate : candidates) {
    const std::size_t distance = editDistance(name, candidate);
    if (2 * distance <= std::max<std::size_t>(name.size(), 2)) scored.emplace_back(distance, candidate);
  }
  std::sort(scored.begin(), scored.end());
  std::vector<std::string> nearest;
  for (std::size_t k = 0; k < scored.size() && k < count; ++k) nearest.push_back(scored[k].second);
  return nearest;
}

}  // namespace osteoscale::text
