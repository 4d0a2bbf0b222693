#pragma once
/// @file text_fields.h
/// Field-level helpers for osteoscale's line-oriented text formats (landmark CSV, .fcsv,
/// atlas tables): RFC 4180 record splitting, trimming, strict locale-independent numbers,
/// and the unit rule shared by every format.

#include "osteoscale/core/units.h"

#include <cstddef>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace osteoscale::text {

/// The longest name (landmark, bone, muscle) osteoscale accepts, in bytes: names end up
/// in file names, terminals and image labels, none of which has room for more.
constexpr std::size_t kMaxNameBytes = 256;

/// @p text with control characters and bytes that are not valid UTF-8 escaped as \xNN,
/// cut to @p limit bytes ("..."), for quoting untrusted text in a message: a message is
/// then always plain UTF-8 of a bounded length.
std::string printable(std::string_view text, std::size_t limit = 80);

/// Refuses a @p what (e.g. "landmark name") longer than kMaxNameBytes or holding a control
/// character: names are printed, drawn and written into files.
/// @throws ParseError naming origin, line, the name (escaped) and the rule
void checkPlainName(std::string_view name, std::string_view what, const std::string& origin, std::size_t line);

/// Strips blanks and tabs at both ends.
std::string_view trim(std::string_view text);

/// The first @p limit of @p names joined by ", ", and "and N more" for the rest.
std::string joinLimited(const std::vector<std::string>& names, std::size_t limit);

std::string lowercase(std::string_view text);

/// The edit distance (insertions, deletions, substitutions) between @p a and @p b,
/// ignoring case.
std::size_t editDistance(std::string_view a, std::string_view b);

/// Of @p candidates, the (at most @p count) nearest to @p name by edit distance, nearest
/// first, and only those within half of @p name's length: what "did you mean" offers.
std::vector<std::string> nearestNames(std::string_view name, const std::vector<std::string>& candidates,
                                      std::size_t count = 3);

/// Splits one RFC 4180 record into unquoted, trimmed fields. A quoted field may not
/// span lines. @throws ParseError naming origin and line.
std::vector<std::string> splitRecord(std::string_view line, const std::string& origin, std::size_t line_number);

/// A finite double from the whole of @p text (blanks at the ends and a leading '+'
/// allowed), or std::nullopt where parseNumber() would throw.
std::optional<double> tryParseNumber(std::string_view text);

/// A finite double from the whole of @p text. @throws ParseError naming the item (such as
/// "landmark 'knee'") and the column.
double parseNumber(const std::string& text, std::string_view column, const std::string& item,
                   const std::string& origin, std::size_t line_number);

/// The lines of @p text without a UTF-8 BOM or CR line ends; line k is element k - 1.
std::vector<std::string_view> splitLines(std::string_view text);

/// The reading loop shared by the line-oriented formats (landmark CSV, .fcsv, atlas
/// tables): the lines of @p text without a BOM or CR ends, blank ones skipped;
/// @p on_comment(content, line_number) for a line whose trimmed content starts with '#',
/// @p on_record(line, line_number) for every other (the untrimmed line, for splitRecord()).
template <typename OnComment, typename OnRecord>
void forEachLine(std::string_view text, OnComment on_comment, OnRecord on_record) {
  const std::vector<std::string_view> lines = splitLines(text);
  for (std::size_t index = 0; index < lines.size(); ++index) {
    const std::string_view content = trim(lines[index]);
    if (content.empty()) continue;
    if (content.front() == '#') {
      on_comment(content, index + 1);
    } else {
      on_record(lines[index], index + 1);
    }
  }
}

/// The 1-based line number of byte @p offset.
std::size_t lineOfOffset(std::string_view text, std::size_t offset);

/// Quotes a field for CSV when it holds a comma, quote, line break, '#' or outer blanks.
std::string quoteIfNeeded(const std::string& field);

/// True when @p text is well-formed UTF-8 (RFC 3629: no overlong forms, no surrogates,
/// nothing above U+10FFFF). Names end up in JSON, which must be UTF-8.
bool isValidUtf8(std::string_view text);

/// The unit of a file: the one it states, else the declared one, else mm.
/// @throws ParseError when the file states a unit other than the declared one.
LengthUnit resolveUnit(std::optional<LengthUnit> stated, std::optional<LengthUnit> declared, const std::string& origin,
                       std::size_t line);

/// The unit named by a comment line `# unit: m` (or `# units = m`), if it is one.
/// @throws ParseError for an unknown unit name.
std::optional<LengthUnit> unitDirective(std::string_view comment, const std::string& origin, std::size_t line_number);

}  // namespace osteoscale::text
