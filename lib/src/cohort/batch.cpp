// `osteoscale batch`: a study template filled from a manifest row per subject, each run
// into its own folder, resumably (docs/batch.md).

#include "osteoscale/cohort/batch.h"

#include "osteoscale/core/atomic_file.h"
#include "osteoscale/core/error.h"
#include "osteoscale/pipeline/pipeline.h"
#include "osteoscale/core/text_fields.h"
#include "osteoscale/core/version.h"

#include "osteoscale/pipeline/provenance.h"
#include "report/json_documents.h"

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <toml++/toml.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <mutex>
#include <regex>
#include <set>
#include <sstream>
#include <thread>

namespace osteoscale {

namespace fs = std::filesystem;

namespace {

const std::regex& placeholderPattern() {
  static const std::regex pattern(R"(\{([A-Za-z_][A-Za-z0-9_]*)\})");
  return pattern;
}

/// Calls @p visit(value, line) for every string value of @p node, arrays and tables
/// included, with a pointer through which it may be replaced.
template <typename Visit>
void forEachString(toml::node& node, Visit& visit) {
  if (auto* table = node.as_table()) {
    for (auto&& [key, child] : *table) forEachString(child, visit);
  } else if (auto* array = node.as_array()) {
    for (toml::node& child : *array) forEachString(child, visit);
  } else if (auto* text = node.as_string()) {
    visit(*text, node.source().begin.line);
  }
}

toml::table parseTemplate(const std::string& text, const fs::path& path) {
  try {
    return toml::parse(text, path.string());
  } catch (const toml::parse_error& e) {
    throw ParseError(path.string(), e.source().begin.line, std::string(e.description()));
  }
}

fs::path failureRecord(const fs::path& output, const std::string& subject) {
  return output / (subject + ".failed.json");
}

/// Whether the folder of @p subject holds a run of exactly this row, template and render
/// choice, every input of which still has the SHA-256 it had then.
bool upToDate(const fs::path& folder, const nlohmann::json& batch_record) {
  std::error_code ec;
  if (!fs::is_regular_file(folder / "run.json", ec)) return false;
  nlohmann::json record;
  try {
    record = nlohmann::json::parse(readFile(folder / "run.json"));
  } catch (const std::exception&) {
    return false;  // unreadable: recompute
  }
  if (!record.contains("batch") || record["batch"] != batch_record || !record.contains("inputs")) return false;
  for (const nlohmann::json& input : record["inputs"]) {
    const fs::path path = input.value("path", "");
    if (!fs::is_regular_file(path, ec) || detail::sha256Hex(path) != input.value("sha256", "")) return false;
  }
  return true;
}

/// The manifest's row as {column: value}, as run.json records it.
nlohmann::json rowJson(const Manifest& manifest, std::size_t row) {
  nlohmann::json out = nlohmann::json::object();
  for (std::size_t c = 0; c < manifest.columns.size(); ++c) out[manifest.columns[c]] = manifest.rows[row][c];
  return out;
}

}  // namespace

const std::string& Manifest::subject(std::size_t row) const {
  const auto column = std::find(columns.begin(), columns.end(), "subject") - columns.begin();
  return rows[row][static_cast<std::size_t>(column)];
}

Manifest readManifest(const fs::path& path) {
  Manifest manifest;
  manifest.origin = path;
  const std::string text = readFile(path);
  const std::string origin = path.string();
  text::forEachLine(
      text, [](std::string_view, std::size_t) {},
      [&](std::string_view line, std::size_t number) {
        std::vector<std::string> fields = text::splitRecord(line, origin, number);
        for (std::string& field : fields) field = std::string(text::trim(field));
        if (manifest.columns.empty()) {
          manifest.columns = fields;
          std::set<std::string> seen;
          for (const std::string& column : manifest.columns) {
            if (column.empty()) throw ParseError(origin, number, "a column of the header has no name");
            if (!seen.insert(column).second) throw ParseError(origin, number, fmt::format("column '{}' appears twice", column));
          }
          if (seen.count("subject") == 0) {
            throw ParseError(origin, number,
                             fmt::format("the header has no 'subject' column (it has: {})", fmt::join(manifest.columns, ", ")));
          }
          return;
        }
        if (fields.size() != manifest.columns.size()) {
          throw ParseError(origin, number, fmt::format("the row has {} fields for the header's {} columns", fields.size(),
                                                       manifest.columns.size()));
        }
        manifest.rows.push_back(std::move(fields));
        manifest.lines.push_back(number);
      });
  if (manifest.columns.empty()) throw ParseError(origin, 0, "the manifest is empty: it needs a header with a 'subject' column");
  std::set<std::string> subjects;
  for (std::size_t r = 0; r < manifest.rows.size(); ++r) {
    const std::string& subject = manifest.subject(r);
    // The subject names its folder: a plain name, and one folder per subject.
    try {
      checkFileNameComponent(subject, "subject");
    } catch (const Error& e) {
      throw ParseError(origin, manifest.lines[r], e.what());
    }
    if (!subjects.insert(subject).second) {
      throw ParseError(origin, manifest.lines[r], fmt::format("subject '{}' appears twice", subject));
    }
  }
  return manifest;
}

StudyTemplate::StudyTemplate(const fs::path& path) : path_(path), text_(readFile(path)) {
  if (path.extension() == ".json") {
    throw ParseError(path.string(), 0, "a batch template is a TOML study file (.toml)");
  }
  parseTemplate(text_, path_);
}

void StudyTemplate::check(const Manifest& manifest) const {
  toml::table table = parseTemplate(text_, path_);
  const std::set<std::string> columns(manifest.columns.begin(), manifest.columns.end());
  auto visit = [&](toml::value<std::string>& value, std::size_t line) {
    const std::string& text = value.get();
    for (auto it = std::sregex_iterator(text.begin(), text.end(), placeholderPattern()); it != std::sregex_iterator(); ++it) {
      const std::string name = (*it)[1];
      if (columns.count(name) == 0) {
        throw ParseError(path_.string(), line,
                         fmt::format("placeholder {{{}}} names no column of manifest '{}' (its columns: {})", name,
                                     manifest.origin.string(), fmt::join(manifest.columns, ", ")));
      }
    }
  };
  forEachString(table, visit);
}

Study StudyTemplate::studyFor(const Manifest& manifest, std::size_t row) const {
  toml::table table = parseTemplate(text_, path_);
  auto visit = [&](toml::value<std::string>& value, std::size_t) {
    std::string filled;
    const std::string& text = value.get();
    std::size_t last = 0;
    for (auto it = std::sregex_iterator(text.begin(), text.end(), placeholderPattern()); it != std::sregex_iterator(); ++it) {
      const std::string name = (*it)[1];
      const auto column = std::find(manifest.columns.begin(), manifest.columns.end(), name) - manifest.columns.begin();
      filled += text.substr(last, static_cast<std::size_t>(it->position()) - last);
      filled += manifest.rows[row][static_cast<std::size_t>(column)];
      last = static_cast<std::size_t>(it->position() + it->length());
    }
    value = filled + text.substr(last);
  };
  forEachString(table, visit);
  // A template need not name an output folder: batch gives each subject its own.
  if (!table.contains("output")) table.insert("output", "batch-subject");
  std::ostringstream filled;
  filled << table;
  Study study = parseStudy(filled.str(), path_);
  loadDerivations(study);
  return study;
}

std::size_t BatchResult::failed() const {
  return static_cast<std::size_t>(std::count_if(subjects.begin(), subjects.end(), [](const SubjectOutcome& s) {
    return s.status == SubjectOutcome::Status::Failed;
  }));
}

const char* subjectStatusName(SubjectOutcome::Status status) {
  switch (status) {
    case SubjectOutcome::Status::Done: return "done";
    case SubjectOutcome::Status::Skipped: return "skipped";
    case SubjectOutcome::Status::Failed: return "failed";
  }
  return "?";
}

namespace {

double secondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

/// The manifest rows this run takes: its shard's, of the subjects asked for (all when none).
/// @throws InvalidArgumentError for a subject not in the manifest
std::vector<std::size_t> rowsToRun(const Manifest& manifest, const BatchOptions& options) {
  for (const std::string& subject : options.subjects) {
    bool found = false;
    for (std::size_t r = 0; r < manifest.rows.size() && !found; ++r) found = manifest.subject(r) == subject;
    if (!found) {
      throw InvalidArgumentError(fmt::format("subject '{}' is not in manifest '{}'", subject, manifest.origin.string()));
    }
  }
  std::vector<std::size_t> rows;
  for (std::size_t r = options.shard_index; r < manifest.rows.size(); r += options.shard_count) {
    if (options.subjects.empty() ||
        std::find(options.subjects.begin(), options.subjects.end(), manifest.subject(r)) != options.subjects.end()) {
      rows.push_back(r);
    }
  }
  return rows;
}

/// Each bone's fit warnings, from the fit JSON the run wrote into @p folder.
std::vector<Warning> fitWarnings(const Study& study, const fs::path& folder) {
  std::vector<Warning> warnings;
  for (const StudyBone& bone : study.bones) {
    const fs::path file = folder / "fits" / (bone.body + ".json");
    std::error_code ec;
    if (!fs::is_regular_file(file, ec)) continue;
    const nlohmann::json fit = nlohmann::json::parse(readFile(file), nullptr, false);  // a bad file: no warnings
    appendWarnings(warnings, fitDocumentWarnings(fit, file.string()), bone.body);
  }
  return warnings;
}

/// One subject: skipped when its folder is up to date, else run; a failure is recorded
/// in <output>/<subject>.failed.json and the others go on.
void runSubject(const StudyTemplate& study_template, const Manifest& manifest, std::size_t row,
                const BatchOptions& options, const std::string& template_sha, SubjectOutcome& outcome) {
  outcome.subject = manifest.subject(row);
  const fs::path folder = options.output / outcome.subject;
  const nlohmann::json batch_record = {{"template", {{"path", study_template.path().string()}, {"sha256", template_sha}}},
                                       {"row", rowJson(manifest, row)},
                                       {"render", options.render}};
  const auto subject_started = std::chrono::steady_clock::now();
  std::error_code ec;
  if (!options.force && upToDate(folder, batch_record)) {
    outcome.status = SubjectOutcome::Status::Skipped;
    fs::remove(failureRecord(options.output, outcome.subject), ec);
  } else {
    try {
      RunOptions run;
      run.output = folder;
      run.render = options.render;
      run.command = options.command;
      run.batch_json = batch_record.dump();
      const auto filling = std::chrono::steady_clock::now();
      const Study study = study_template.studyFor(manifest, row);
      const double filled = secondsSince(filling);
      outcome.timings = runStudy(study, run).timings;
      outcome.warnings = fitWarnings(study, folder);
      // The template's filling is part of preparing the subject's study (runStudy's first stage).
      if (!outcome.timings.empty() && outcome.timings.front().first == "prepare") outcome.timings.front().second += filled;
      fs::remove(failureRecord(options.output, outcome.subject), ec);
      outcome.status = SubjectOutcome::Status::Done;
    } catch (const std::exception& e) {
      outcome.status = SubjectOutcome::Status::Failed;
      outcome.error = e.what();
      const nlohmann::json failure = {{"subject", outcome.subject},
                                      {"error", outcome.error},
                                      {"row", rowJson(manifest, row)},
                                      {"manifest_line", manifest.lines[row]},
                                      {"version", version()}};
      writeFileAtomically(failureRecord(options.output, outcome.subject), failure.dump(2) + "\n");
    }
  }
  outcome.seconds = secondsSince(subject_started);
}

}  // namespace

BatchResult runBatch(const StudyTemplate& study_template, const Manifest& manifest, const BatchOptions& options) {
  if (options.shard_count == 0 || options.shard_index >= options.shard_count) {
    throw InvalidArgumentError(fmt::format("shard {} of {} does not exist: shards are 1/N to N/N", options.shard_index + 1,
                                           options.shard_count));
  }
  study_template.check(manifest);
  fs::create_directories(options.output);
  const std::vector<std::size_t> rows = rowsToRun(manifest, options);
  const std::string template_sha = detail::sha256Hex(study_template.path());
  BatchResult result;
  result.subjects.resize(rows.size());
  BatchProgress progress;
  progress.total = rows.size();
  std::mutex progress_mutex;
  const auto started = std::chrono::steady_clock::now();
  std::atomic<std::size_t> next{0};
  const auto work = [&] {
    for (std::size_t k = next++; k < rows.size(); k = next++) {
      SubjectOutcome& outcome = result.subjects[k];
      runSubject(study_template, manifest, rows[k], options, template_sha, outcome);
      const std::lock_guard<std::mutex> lock(progress_mutex);
      ++(outcome.status == SubjectOutcome::Status::Done      ? progress.done
         : outcome.status == SubjectOutcome::Status::Skipped ? progress.skipped
                                                             : progress.failed);
      progress.elapsed_seconds = secondsSince(started);
      if (options.progress) options.progress(progress);
    }
  };
  std::vector<std::thread> workers;
  const unsigned jobs = std::max(1u, std::min<unsigned>(options.jobs, static_cast<unsigned>(std::max<std::size_t>(1, rows.size()))));
  for (unsigned j = 1; j < jobs; ++j) workers.emplace_back(work);
  work();
  for (std::thread& worker : workers) worker.join();
  result.jobs = jobs;
  const auto summary_started = std::chrono::steady_clock::now();
  if (options.summary) writeCohortSummary(manifest, options.output);
  result.summary_seconds = secondsSince(summary_started);
  result.seconds = secondsSince(started);
  return result;
}

std::string batchTimingsText(const BatchResult& result) {
  // The stages in the order the runs report them; each summed over the subjects run.
  std::vector<std::pair<std::string, double>> stages;
  double subjects_seconds = 0.0;
  std::size_t run = 0;
  for (const SubjectOutcome& s : result.subjects) {
    subjects_seconds += s.seconds;
    run += !s.timings.empty();
    for (const auto& timing : s.timings) {  // a pair, not a structured binding: a lambda may not capture one in C++17
      const std::string& stage = timing.first;
      auto found = std::find_if(stages.begin(), stages.end(), [&](const auto& entry) { return entry.first == stage; });
      if (found == stages.end()) found = stages.insert(stages.end(), {stage, 0.0});
      found->second += timing.second;
    }
  }
  double staged = 0.0;
  for (const auto& entry : stages) staged += entry.second;
  const auto share = [&](double seconds) { return subjects_seconds > 0.0 ? 100.0 * seconds / subjects_seconds : 0.0; };
  const auto per_subject = [&](double seconds) { return run > 0 ? seconds / static_cast<double>(run) : 0.0; };
  std::string text = fmt::format(
      "timings: {} subjects ({} run, {} skipped or failed before their stages), {} job{}\n"
      "  {:<28} {:>10} {:>12} {:>8}\n",
      result.subjects.size(), run, result.subjects.size() - run, result.jobs, result.jobs == 1 ? "" : "s", "stage",
      "total s", "per run s", "share");
  for (const auto& [stage, seconds] : stages) {
    text += fmt::format("  {:<28} {:>10.3f} {:>12.3f} {:>7.1f}%\n", stage, seconds, per_subject(seconds), share(seconds));
  }
  const double rest = std::max(0.0, subjects_seconds - staged);
  text += fmt::format("  {:<28} {:>10.3f} {:>12} {:>7.1f}%\n", "up-to-date checks", rest, "", share(rest));
  text += fmt::format("  {:<28} {:>10.3f}\n", "subjects' time (all jobs)", subjects_seconds);
  text += fmt::format("  {:<28} {:>10.3f}\n", "cohort summary", result.summary_seconds);
  text += fmt::format("  {:<28} {:>10.3f}   {:.1f} subjects/s\n", "wall", result.seconds,
                      result.seconds > 0.0 ? static_cast<double>(result.subjects.size()) / result.seconds : 0.0);
  return text;
}

}  // namespace osteoscale
