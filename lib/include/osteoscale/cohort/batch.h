#pragma once
/// @file batch.h
/// Cohorts: one study template, one manifest row per subject (`osteoscale batch`;
/// docs/batch.md). Every row fills the template's {column} placeholders into a study, run
/// into <output>/<subject>/ as `run` does; a rerun skips the subjects whose inputs and
/// row are unchanged, and the cohort summary is rebuilt from the subject folders.

#include "osteoscale/core/warning.h"
#include "osteoscale/pipeline/study.h"

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <utility>
#include <vector>

namespace osteoscale {

/// A cohort's manifest: a CSV table with a unique, plain `subject` column.
struct Manifest {
  std::filesystem::path origin;
  std::vector<std::string> columns;
  std::vector<std::vector<std::string>> rows;  ///< one value per column
  std::vector<std::size_t> lines;              ///< each row's line in the file
  const std::string& subject(std::size_t row) const;
};

/// @throws ParseError naming the file and line (no subject column, a repeated or empty
///         subject, a row of the wrong width); IoError
Manifest readManifest(const std::filesystem::path& path);

/// A study file whose string values may hold {column} placeholders.
class StudyTemplate {
 public:
  /// Reads a TOML study template. @throws ParseError; IoError
  explicit StudyTemplate(const std::filesystem::path& path);
  /// @throws ParseError naming the template's line for a placeholder that names no column
  ///         of @p manifest, before anything runs
  void check(const Manifest& manifest) const;
  /// The study of row @p row, its relative paths anchored at the template's folder.
  /// @throws ParseError for a study the filled template does not make
  Study studyFor(const Manifest& manifest, std::size_t row) const;
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
  std::string text_;
};

struct BatchProgress {
  std::size_t total = 0, done = 0, skipped = 0, failed = 0;
  double elapsed_seconds = 0.0;
};

struct BatchOptions {
  std::filesystem::path output;
  unsigned jobs = 1;
  /// Of the manifest's rows, those with index % shard_count == shard_index (0-based): the
  /// shards of a job array together are the whole cohort.
  std::size_t shard_index = 0, shard_count = 1;
  /// Only these subjects of the shard (all when empty): a workflow engine's one job.
  std::vector<std::string> subjects;
  bool render = true;
  bool force = false;  ///< recompute every subject, unchanged or not
  bool summary = true;  ///< rebuild the cohort summary at the end
  std::vector<std::string> command;
  /// Called after each subject (from one thread at a time).
  std::function<void(const BatchProgress&)> progress;
};

struct SubjectOutcome {
  enum class Status { Done, Skipped, Failed };
  std::string subject;
  Status status = Status::Done;
  std::string error;
  /// The run's stages and their wall times (RunResult::timings), for a subject run here.
  std::vector<std::pair<std::string, double>> timings;
  double seconds = 0.0;  ///< this subject's wall time: the up-to-date check, the run, the move into place
  /// Each fit's own warnings ("tibia_r: ..."; a weak handedness, a scale out of range),
  /// as its fits/<bone>.json holds them, for a subject run here.
  std::vector<Warning> warnings;
};

struct BatchResult {
  std::vector<SubjectOutcome> subjects;  ///< in manifest order
  unsigned jobs = 1;                     ///< subjects run at once
  double seconds = 0.0;                  ///< the whole batch's wall time, summary included
  double summary_seconds = 0.0;          ///< rebuilding cohort.csv, cohort.json, cohort.html
  std::size_t failed() const;
};

/// What `batch --timings` prints: per stage, the wall time summed over the subjects run,
/// per subject and as a share of the subjects' time; the rest of the subjects' time (the
/// up-to-date checks, which hash the inputs); the summary; and the batch's wall time and
/// subjects per second.
std::string batchTimingsText(const BatchResult& result);

/// Runs every subject of the shard. A subject that fails is recorded with its error in
/// <output>/<subject>.failed.json and the others go on. The cohort summary is rebuilt at
/// the end (writeCohortSummary()). @throws for a bad template or manifest, before anything
/// runs
BatchResult runBatch(const StudyTemplate& study_template, const Manifest& manifest, const BatchOptions& options);

/// <output>/cohort.csv, cohort.json and cohort.html, rebuilt from the subject folders of
/// @p manifest's subjects (and their .failed.json records), whichever run or shard wrote
/// them: one row per subject and bone.
void writeCohortSummary(const Manifest& manifest, const std::filesystem::path& output);

const char* subjectStatusName(SubjectOutcome::Status status);

/// A cohort with a known truth (`osteoscale simulate cohort`): gait2392's right tibia and
/// femur, from the bundled specimens, under a random similarity per subject (s in
/// [0.85, 1.15], up to 29 degrees, translations of 100 mm), every other subject's bones
/// also bent along their long axis, and Gaussian noise on the landmarks.
struct CohortSimulation {
  std::size_t subjects = 20;
  std::uint64_t seed = 1;
  double landmark_noise = 1.0;  ///< mm per axis
  double max_bow = 0.03;        ///< of a bone's length, at its middle (drawn uniformly up to it)
  std::filesystem::path specimens = "specimens";
  std::filesystem::path output;
};

/// Writes <output>/manifest.csv, template.toml (a batch template over it), truth.json, and
/// per subject subjects/<subject>/{tibia_r,femur_r}.stl and .landmarks.csv and truth.json:
/// the true map of each bone and the true position of each of its atlas attachments.
/// @throws IoError when the bundled bones are not found
void simulateCohort(const CohortSimulation& options);

}  // namespace osteoscale
