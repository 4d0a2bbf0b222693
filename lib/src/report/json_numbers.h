#pragma once
// JSON helpers shared by the report writers: JSON has no NaN or infinity, so a
// non-finite number is written as null.

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstddef>
#include <functional>
#include <memory>
#include <string>
#include <string_view>

namespace osteoscale::report_detail {

inline nlohmann::json number(double value) {
  return std::isfinite(value) ? nlohmann::json(value) : nlohmann::json(nullptr);
}

inline nlohmann::json vector3(const Eigen::Vector3d& v) { return {number(v.x()), number(v.y()), number(v.z())}; }

inline nlohmann::json matrix3(const Eigen::Matrix3d& m) {
  nlohmann::json rows = nlohmann::json::array();
  for (int r = 0; r < 3; ++r) rows.push_back({number(m(r, 0)), number(m(r, 1)), number(m(r, 2))});
  return rows;
}

/// @p json indented by 2 spaces a level, as formatJson() writes it, without the final
/// newline; text that is not valid UTF-8 gets replacement characters.
inline std::string dumpJson(const nlohmann::json& json) {
  return json.dump(2, ' ', false, nlohmann::json::error_handler_t::replace);
}

/// Appends JSON text to a string as nlohmann's dump writes it, a value at a time, with
/// nlohmann's own formatting of numbers and strings: for an array too large to hold as
/// a DOM, whose elements the caller lays out (formatJsonWithArray()).
class JsonTextWriter {
 public:
  explicit JsonTextWriter(std::string& out);
  ~JsonTextWriter();
  JsonTextWriter(const JsonTextWriter&) = delete;
  JsonTextWriter& operator=(const JsonTextWriter&) = delete;
  /// As number(value) dumps: null where it is not finite.
  void number(double value);
  /// Quoted and escaped, invalid UTF-8 replaced, as formatJson() writes strings.
  void string(const std::string& text);
  void raw(std::string_view text) { out_.append(text); }

 private:
  struct Serializer;
  std::string& out_;
  std::unique_ptr<Serializer> serializer_;
};

/// dumpJson() of the object @p json with the array @p key added, whose @p count elements
/// @p element writes one at a time, each at 4 spaces' indent as the document nests it
/// (its first line's indent is written for it): the same text, without holding the
/// array. Sized for a fit's 10^6 landmarks (docs/performance.md).
std::string formatJsonWithArray(const nlohmann::json& json, const std::string& key, std::size_t count,
                                const std::function<void(std::size_t, JsonTextWriter&)>& element);

}  // namespace osteoscale::report_detail
