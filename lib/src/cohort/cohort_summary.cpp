// The cohort summary of `osteoscale batch` (docs/batch.md): cohort.csv, cohort.json and a
// self-contained cohort.html, rebuilt from the subject folders alone, so that a resumed or
// sharded run gives the same table.

#include "osteoscale/cohort/batch.h"
#include "osteoscale/core/statistics.h"

#include "osteoscale/core/atomic_file.h"
#include "osteoscale/report/study_report.h"
#include "osteoscale/core/text_fields.h"
#include "osteoscale/core/version.h"
#include "osteoscale/core/warning.h"
#include "report/json_documents.h"

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <fmt/ranges.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <optional>

namespace osteoscale {

namespace fs = std::filesystem;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

struct CohortRow {
  std::string subject, bone, status, model, error;
  double scale = kNaN, det_r = kNaN, rms = kNaN, loo_median = kNaN, loo_max = kNaN, surface_mean = kNaN;
  int flagged = -1, inconsistent = -1;
  bool report = false;
  std::vector<Warning> fit_warnings;  ///< the fit's own: a weak handedness, a scale out of range
};

double number(const nlohmann::json& j, std::initializer_list<const char*> path) {
  const nlohmann::json* at = &j;
  for (const char* key : path) {
    if (!at->is_object() || !at->contains(key)) return kNaN;
    at = &(*at)[key];
  }
  return at->is_number() ? at->get<double>() : kNaN;
}

std::optional<nlohmann::json> readJson(const fs::path& path) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) return std::nullopt;
  try {
    return nlohmann::json::parse(readFile(path));
  } catch (const std::exception&) {
    return std::nullopt;
  }
}

std::vector<CohortRow> collect(const Manifest& manifest, const fs::path& output) {
  std::vector<CohortRow> rows;
  for (std::size_t r = 0; r < manifest.rows.size(); ++r) {
    const std::string& subject = manifest.subject(r);
    const fs::path folder = output / subject;
    if (const auto failure = readJson(output / (subject + ".failed.json"))) {
      CohortRow row;
      row.subject = subject;
      row.status = "failed";
      row.error = failure->value("error", "");
      rows.push_back(row);
      continue;
    }
    const auto run = readJson(folder / "run.json");
    if (!run || !run->contains("bones")) {
      rows.push_back({subject, "", "missing", "", "", kNaN, kNaN, kNaN, kNaN, kNaN, kNaN, -1, -1, false, {}});
      continue;
    }
    std::error_code ec;
    for (const auto& [bone, options] : (*run)["bones"].items()) {
      CohortRow row;
      row.subject = subject;
      row.bone = bone;
      row.status = "done";
      row.report = fs::is_regular_file(folder / "report.html", ec);
      if (const auto fit = readJson(folder / "fits" / (bone + ".json"))) {
        row.model = fit->value("model", "similarity");
        row.scale = number(*fit, {"scale"});
        row.det_r = number(*fit, {"determinant"});
        row.rms = number(*fit, {"rms"});
        row.surface_mean = number(*fit, {"surface", "after", "mean"});
        row.fit_warnings = bySeverity(fitDocumentWarnings(*fit, (folder / "fits" / (bone + ".json")).string()));
        if (fit->contains("landmarks")) {
          row.inconsistent = static_cast<int>(std::count_if((*fit)["landmarks"].begin(), (*fit)["landmarks"].end(),
                                                            [](const nlohmann::json& l) { return l.value("inconsistent", false); }));
        }
      }
      if (const auto cv = readJson(folder / "crossval" / (bone + ".json"))) {
        row.loo_median = number(*cv, {"summary", "median", "distance"});
        row.loo_max = number(*cv, {"summary", "max", "distance"});
        const double flagged = number(*cv, {"summary", "flagged_folds"});
        row.flagged = std::isfinite(flagged) ? static_cast<int>(flagged) : -1;
      }
      rows.push_back(row);
    }
  }
  return rows;
}

std::string cell(double value) { return std::isfinite(value) ? fmt::format("{:.6g}", value) : std::string(); }
std::string cell(int value) { return value >= 0 ? std::to_string(value) : std::string(); }

nlohmann::json jsonNumber(double value) { return std::isfinite(value) ? nlohmann::json(value) : nlohmann::json(nullptr); }
nlohmann::json jsonCount(int value) { return value >= 0 ? nlohmann::json(value) : nlohmann::json(nullptr); }

/// The metrics the page plots and screens, by what a row holds.
struct Metric {
  const char* key;
  const char* title;
  double CohortRow::*value;
};
const Metric kMetrics[] = {{"scale", "scale s", &CohortRow::scale},
                           {"rms_mm", "RMS residual (mm)", &CohortRow::rms},
                           {"loo_median_mm", "leave-one-out median (mm)", &CohortRow::loo_median}};

/// A metric of one bone over the cohort: its median, its MAD (scaled to a normal SD) and
/// the outlier threshold for its count (NaN below kFewestForOutliers).
struct MetricSpread {
  double median = kNaN, mad = kNaN, threshold = kNaN;
};

/// Median and MAD (scaled to a normal SD, 1.4826) of the finite values.
std::pair<double, double> medianAndMad(std::vector<double> values) {
  values.erase(std::remove_if(values.begin(), values.end(), [](double v) { return !std::isfinite(v); }), values.end());
  if (values.empty()) return {kNaN, kNaN};
  const double m = median(values);
  for (double& v : values) v = std::abs(v - m);
  return {m, 1.4826 * median(values)};
}

/// One metric of one bone as a strip of dots on an axis, the median marked and the
/// values beyond 3 MADs in red: an inline SVG, so that the page needs nothing else.
/// About five round values (1, 2 or 5 times a power of ten apart) across [low, high].
std::vector<double> roundTicks(double low, double high) {
  const double raw = (high - low) / 5.0;
  const double magnitude = std::pow(10.0, std::floor(std::log10(raw)));
  double step = magnitude;
  for (const double m : {1.0, 2.0, 5.0, 10.0}) {
    step = m * magnitude;
    if (step >= raw) break;
  }
  std::vector<double> ticks;
  for (double v = std::ceil(low / step) * step; v <= high + 1e-9 * step; v += step) ticks.push_back(v);
  return ticks;
}

/// Whether @p v is an outlier of its metric: beyond threshold (outlierThreshold()) robust
/// standard deviations of the median.
bool isOutlier(double v, const MetricSpread& s) {
  return std::isfinite(v) && std::isfinite(s.threshold) && s.mad > 0.0 && std::abs(v - s.median) > s.threshold * s.mad;
}

std::string stripPlot(const std::string& title, const std::vector<std::pair<std::string, double>>& points,
                      const MetricSpread& spread) {
  const double median = spread.median;
  double low = std::numeric_limits<double>::infinity(), high = -low;
  for (const auto& [subject, v] : points) {
    low = std::min(low, v);
    high = std::max(high, v);
  }
  if (!std::isfinite(low)) return {};
  if (high - low < 1e-12) {
    low -= 0.5;
    high += 0.5;
  }
  const double width = 520, left = 10, right = 510, y = 36;
  const auto x = [&](double v) { return left + (v - low) / (high - low) * (right - left); };
  std::string svg = fmt::format(
      "<figure class=\"strip\"><figcaption>{}</figcaption><svg width=\"{}\" height=\"64\" role=\"img\" "
      "aria-label=\"{}\"><line x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"#888\"/>",
      escapeHtml(title), width, escapeHtml(title), left, y, right, y);
  if (std::isfinite(median)) {
    svg += fmt::format("<line x1=\"{0:.1f}\" y1=\"22\" x2=\"{0:.1f}\" y2=\"50\" stroke=\"#222\" stroke-dasharray=\"3,2\"/>",
                       x(median));
  }
  for (std::size_t i = 0; i < points.size(); ++i) {
    const auto& [subject, v] = points[i];
    const bool outlier = isOutlier(v, spread);
    svg += fmt::format("<circle cx=\"{:.1f}\" cy=\"{:.1f}\" r=\"4\" fill=\"{}\" fill-opacity=\"0.7\"><title>{}: {:.4g}</title></circle>",
                       x(v), y + (static_cast<double>(i % 5) - 2.0) * 3.0, outlier ? "#c0392b" : "#2c6fbb",
                       escapeHtml(subject), v);
  }
  for (const double tick : roundTicks(low, high)) {
    svg += fmt::format("<line x1=\"{0:.1f}\" y1=\"{1}\" x2=\"{0:.1f}\" y2=\"{2}\" stroke=\"#888\"/><text x=\"{0:.1f}\" "
                       "y=\"62\" font-size=\"11\" text-anchor=\"middle\">{3:.4g}</text>",
                       x(tick), y, y + 5, tick);
  }
  return svg + "</svg></figure>\n";
}

using SpreadByBoneMetric = std::map<std::pair<std::string, std::string>, MetricSpread>;

/// Per bone, a strip plot of each metric; @p spread gets each bone's and metric's median and MAD.
std::string boneSections(const std::map<std::string, std::vector<const CohortRow*>>& by_bone, SpreadByBoneMetric& spread) {
  std::string body;
  for (const auto& [bone, members] : by_bone) {
    body += fmt::format("<h2>{}</h2>\n", escapeHtml(bone));
    if (members.size() < kFewestForOutliers) {
      body += fmt::format("<p>{} subjects: too few to call any of them an outlier.</p>\n", members.size());
    }
    body += "<div class=\"plots\">";
    for (const Metric& metric : kMetrics) {
      std::vector<std::pair<std::string, double>> points;
      std::vector<double> values;
      for (const CohortRow* row : members) {
        const double v = row->*metric.value;
        if (std::isfinite(v)) {
          points.emplace_back(row->subject, v);
          values.push_back(v);
        }
      }
      const auto [median, mad] = medianAndMad(values);
      const MetricSpread s{median, mad, outlierThreshold(values.size())};
      spread[{bone, metric.key}] = s;
      body += stripPlot(metric.title, points, s);
    }
    body += "</div>\n";
  }
  return body;
}

/// One row of the subjects' table, its outliers red and its fit warnings counted.
std::string subjectRow(const CohortRow& row, const SpreadByBoneMetric& spread) {
  const auto metricCell = [&](const char* key, double value) {
    const auto it = spread.find({row.bone, key});
    const bool outlier = it != spread.end() && isOutlier(value, it->second);
    return fmt::format("<td{}>{}</td>", outlier ? " class=\"outlier\"" : "", cell(value));
  };
  const std::string subject = row.report ? fmt::format("<a href=\"{0}/report.html\">{0}</a>", escapeHtml(row.subject))
                                         : escapeHtml(row.subject);
  // The fit's own warnings (a weak handedness): counted with the most severe, each in
  // full on pointing, the ones to act on first.
  const std::string warnings =
      row.fit_warnings.empty()
          ? std::string("<td></td>")
          : fmt::format("<td class=\"warned {0}\" title=\"{1}\">{2} ({0})</td>",
                        severityName(row.fit_warnings.front().severity),
                        escapeHtml(fmt::format("{}", fmt::join(warningLines(row.fit_warnings), "\n"))),
                        row.fit_warnings.size());
  return fmt::format("<tr class=\"{}\"><td>{}</td><td>{}</td><td>{}</td><td>{}</td>{}<td>{}</td>{}{}<td>{}</td><td>{}</td>"
                     "<td>{}</td><td>{}</td>{}<td class=\"error\">{}</td></tr>\n",
                     escapeHtml(row.status), subject, escapeHtml(row.bone), escapeHtml(row.status), escapeHtml(row.model),
                     metricCell("scale", row.scale), cell(row.det_r), metricCell("rms_mm", row.rms),
                     metricCell("loo_median_mm", row.loo_median), cell(row.loo_max), cell(row.flagged),
                     cell(row.inconsistent), cell(row.surface_mean), warnings, escapeHtml(row.error));
}

constexpr const char* kCohortStyle =
    "body { font-family: sans-serif; max-width: 1400px; margin: 2em auto; color: #222; }\n"
    "table { border-collapse: collapse; font-size: 0.85em; }\n"
    "th, td { border: 1px solid #bbb; padding: 0.2em 0.5em; text-align: right; }\n"
    "td:nth-child(-n+4), th:nth-child(-n+4), td.error { text-align: left; }\n"
    "td.outlier { background: #f6c6c0; font-weight: bold; }\n"
    "td.warned { background: #fff0c2; cursor: help; }\n"
    "td.warned.high { background: #f6c6c0; font-weight: bold; }\n"
    "tr.failed td { background: #fde2e2; }\n"
    ".plots { display: flex; flex-wrap: wrap; gap: 1em; }\n"
    "figure.strip { margin: 0; } figcaption { font-size: 0.9em; color: #444; }\n";

std::string cohortHtml(const std::vector<CohortRow>& rows) {
  std::map<std::string, std::vector<const CohortRow*>> by_bone;
  std::map<std::string, std::size_t> status_counts;
  for (const CohortRow& row : rows) {
    if (!row.bone.empty()) by_bone[row.bone].push_back(&row);
    ++status_counts[row.status];
  }
  std::string body = "<h1>Cohort</h1>\n<p>";
  for (const auto& [status, count] : status_counts) body += fmt::format("{} {} &nbsp; ", count, escapeHtml(status));
  body += fmt::format(
      "(rows of subject and bone). Red: an outlier, farther from the bone's median than a cohort of this size "
      "without outliers would put any of its values in 19 cases of 20 (in robust SDs, the MAD scaled to a normal "
      "SD: 4.96 for 8 subjects, 3.84 for 30, 3.75 for 100; docs/batch.md). With fewer than {} subjects no outlier "
      "is called: a median and a MAD of so few say too little. Made by osteoscale {}.</p>\n",
      kFewestForOutliers, escapeHtml(version()));
  SpreadByBoneMetric spread;  // per bone and metric: the median, the MAD
  body += boneSections(by_bone, spread);
  body += "<h2>Subjects</h2>\n<table>\n<tr><th>subject</th><th>bone</th><th>status</th><th>model</th><th>scale</th>"
          "<th>det R</th><th>RMS (mm)</th><th>LOO median (mm)</th><th>LOO max (mm)</th><th>flagged</th>"
          "<th>inconsistent</th><th>surface mean (mm)</th><th>fit warnings</th><th>error</th></tr>\n";
  for (const CohortRow& row : rows) body += subjectRow(row, spread);
  body += "</table>\n";
  return std::string("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>Cohort</title>\n<style>\n") +
         kCohortStyle + "</style>\n</head>\n<body>\n" + body + "</body>\n</html>\n";
}

}  // namespace

void writeCohortSummary(const Manifest& manifest, const fs::path& output) {
  const std::vector<CohortRow> rows = collect(manifest, output);
  std::string csv =
      "subject,bone,status,model,scale,det_r,rms_mm,loo_median_mm,loo_max_mm,flagged_landmarks,inconsistent_landmarks,"
      "surface_mean_mm,fit_warnings,error\n";
  nlohmann::json json_rows = nlohmann::json::array();
  for (const CohortRow& row : rows) {
    csv += fmt::format("{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n", text::quoteIfNeeded(row.subject),
                       text::quoteIfNeeded(row.bone), row.status, text::quoteIfNeeded(row.model), cell(row.scale),
                       cell(row.det_r), cell(row.rms), cell(row.loo_median), cell(row.loo_max), cell(row.flagged),
                       cell(row.inconsistent), cell(row.surface_mean),
                       text::quoteIfNeeded(fmt::format("{}", fmt::join(warningLines(row.fit_warnings), "; "))),
                       text::quoteIfNeeded(row.error));
    json_rows.push_back({{"subject", row.subject},
                         {"bone", row.bone.empty() ? nlohmann::json(nullptr) : nlohmann::json(row.bone)},
                         {"status", row.status},
                         {"model", row.model.empty() ? nlohmann::json(nullptr) : nlohmann::json(row.model)},
                         {"scale", jsonNumber(row.scale)},
                         {"det_r", jsonNumber(row.det_r)},
                         {"rms_mm", jsonNumber(row.rms)},
                         {"loo_median_mm", jsonNumber(row.loo_median)},
                         {"loo_max_mm", jsonNumber(row.loo_max)},
                         {"flagged_landmarks", jsonCount(row.flagged)},
                         {"inconsistent_landmarks", jsonCount(row.inconsistent)},
                         {"surface_mean_mm", jsonNumber(row.surface_mean)},
                         {"fit_warnings", warningsToJson(row.fit_warnings)},
                         {"error", row.error.empty() ? nlohmann::json(nullptr) : nlohmann::json(row.error)}});
  }
  const nlohmann::json json = {{"version", version()},
                               {"manifest", manifest.origin.string()},
                               {"subjects", manifest.rows.size()},
                               {"rows", json_rows}};
  writeFilesAtomically({{output / "cohort.csv", csv},
                        {output / "cohort.json", json.dump(2) + "\n"},
                        {output / "cohort.html", cohortHtml(rows)}});
}

}  // namespace osteoscale
