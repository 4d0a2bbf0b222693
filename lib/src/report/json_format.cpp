// formatJsonWithArray (json_numbers.h): nlohmann's own layout, written around an array
// that is never held whole.

#include "json_numbers.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace osteoscale::report_detail {

namespace {

/// @p text, a dump at the outermost level, as it reads nested @p spaces deeper: every
/// line after its first indented further. A dump has no raw newline inside a string
/// (JSON escapes them), so each newline is the layout's own.
void appendIndented(std::string& out, const std::string& text, std::size_t spaces) {
  std::size_t from = 0;
  for (std::size_t line_end = text.find('\n'); line_end != std::string::npos; line_end = text.find('\n', from)) {
    out.append(text, from, line_end + 1 - from);
    out.append(spaces, ' ');
    from = line_end + 1;
  }
  out.append(text, from, std::string::npos);
}

}  // namespace

struct JsonTextWriter::Serializer {
  // nlohmann's own serializer, writing straight into the text: the same bytes as a dump of
  // the whole document. It is nlohmann's detail API, pinned by the Debian package this
  // builds against (3.11); FitJson's test holds the result to the whole document's dump.
  nlohmann::detail::serializer<nlohmann::json> dump;
};

JsonTextWriter::JsonTextWriter(std::string& out)
    : out_(out),
      serializer_(new Serializer{nlohmann::detail::serializer<nlohmann::json>(
          nlohmann::detail::output_adapter<char>(out), ' ', nlohmann::json::error_handler_t::replace)}) {}

JsonTextWriter::~JsonTextWriter() = default;

void JsonTextWriter::number(double value) {
  if (!std::isfinite(value)) {
    out_ += "null";
    return;
  }
  serializer_->dump.dump(nlohmann::json(value), false, false, 0);
}

void JsonTextWriter::string(const std::string& text) {
  // Printable ASCII other than a quote or a backslash is written as it stands, as
  // nlohmann does; anything else goes through its escaping.
  const bool plain = std::all_of(text.begin(), text.end(), [](char c) { return c >= 0x20 && c < 0x7f && c != '"' && c != '\\'; });
  if (plain) {
    out_ += '"';
    out_ += text;
    out_ += '"';
    return;
  }
  serializer_->dump.dump(nlohmann::json(text), false, false, 0);
}

std::string formatJsonWithArray(const nlohmann::json& json, const std::string& key, std::size_t count,
                                const std::function<void(std::size_t, JsonTextWriter&)>& element) {
  if (!json.is_object() || json.contains(key)) {
    throw std::invalid_argument("formatJsonWithArray: an object without '" + key + "' is needed");
  }
  // An object as nlohmann lays it out at indent 2: "{\n", then each member, in key
  // order, as '  "key": value' joined by ",\n", then "\n}".
  std::string out = "{\n";
  bool first = true;
  const auto member = [&](const std::string& name) {
    if (!first) out += ",\n";
    first = false;
    out += "  ";
    out += dumpJson(name);
    out += ": ";
  };
  const auto streamedArray = [&] {
    member(key);
    if (count == 0) {
      out += "[]";
      return;
    }
    out += "[\n";
    JsonTextWriter writer(out);
    for (std::size_t i = 0; i < count; ++i) {
      const std::size_t before = out.size();
      out += i > 0 ? ",\n    " : "    ";
      element(i, writer);
      // Room for all the elements at about the first one's size, so that the text is
      // not copied as it grows.
      if (i == 0) out.reserve(out.size() + (count - 1) * (out.size() - before + 8));
    }
    out += "\n  ]";
  };
  bool streamed = false;
  for (const auto& [name, value] : json.items()) {
    if (!streamed && key < name) {
      streamedArray();
      streamed = true;
    }
    member(name);
    appendIndented(out, dumpJson(value), 2);
  }
  if (!streamed) streamedArray();
  out += "\n}";
  return out;
}

}  // namespace osteoscale::report_detail
