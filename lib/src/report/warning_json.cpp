#include "report/json_documents.h"

#include "osteoscale/core/error.h"

#include <fmt/format.h>

namespace osteoscale {

nlohmann::json warningsToJson(const std::vector<Warning>& warnings) {
  nlohmann::json out = nlohmann::json::array();
  for (const Warning& w : warnings) {
    out.push_back({{"code", w.code}, {"severity", std::string(severityName(w.severity))}, {"message", w.message}});
  }
  return out;
}

std::vector<Warning> warningsFromJson(const nlohmann::json& warnings, const std::string& origin) {
  std::vector<Warning> out;
  if (!warnings.is_array()) throw ParseError(origin, 0, "`warnings` is not an array");
  for (const nlohmann::json& w : warnings) {
    // A document from before warnings had codes holds the sentence alone: kept, unclassified,
    // so that a cohort of older subject folders loses none (docs/warnings.md).
    if (w.is_string()) {
      out.emplace_back(std::string(kUnclassifiedWarning), Severity::Medium, w.get<std::string>());
      continue;
    }
    const auto text = [&](const char* key) -> std::string {
      const auto it = w.is_object() ? w.find(key) : w.end();
      if (it == w.end() || !it->is_string()) {
        throw ParseError(origin, 0, fmt::format("a warning without a string `{}`: {}", key, w.dump()));
      }
      return it->get<std::string>();
    };
    try {
      out.emplace_back(text("code"), parseSeverity(text("severity")), text("message"));
    } catch (const InvalidArgumentError& e) {
      throw ParseError(origin, 0, e.what());
    }
  }
  return out;
}

std::vector<Warning> fitDocumentWarnings(const nlohmann::json& fit, const std::string& origin) {
  if (!fit.is_object()) return {};
  try {
    return warningsFromJson(fit.value("warnings", nlohmann::json::array()), origin);
  } catch (const ParseError&) {
    return {};
  }
}

}  // namespace osteoscale
