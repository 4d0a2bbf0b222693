#include "commands.h"

#include "osteoscale/cohort/batch.h"
#include "osteoscale/core/error.h"

#include <fmt/format.h>

#include <iostream>
#include <memory>
#include <unistd.h>

namespace osteoscale::cli {

namespace {

/// "3:04" for 184 seconds.
std::string minutes(double seconds) {
  const auto s = static_cast<long>(seconds + 0.5);
  return fmt::format("{}:{:02}", s / 60, s % 60);
}

struct BatchCommand {
  std::string study_template;
  std::string manifest;
  std::string output;
  unsigned jobs = 1;
  std::string shard = "1/1";
  bool no_render = false;
  bool force = false;
  std::vector<std::string> subjects;
  bool no_summary = false;
  bool summary_only = false;
  bool timings = false;
  std::vector<std::string> argv;

  void run() const {
    BatchOptions options;
    options.output = output;
    options.jobs = jobs;
    options.render = !no_render;
    options.force = force;
    options.subjects = subjects;
    options.summary = !no_summary;
    options.command = argv;
    std::size_t index = 0, count = 0;
    char slash = 0;
    if (std::sscanf(shard.c_str(), "%zu%c%zu", &index, &slash, &count) != 3 || slash != '/' || index < 1 || index > count) {
      throw InvalidArgumentError(fmt::format("--shard '{}' must be I/N with 1 <= I <= N, e.g. 2/8", shard));
    }
    options.shard_index = index - 1;
    options.shard_count = count;
    // A progress bar on a terminal, one line rewritten; nothing when stderr is a file.
    const bool terminal = ::isatty(STDERR_FILENO) != 0;
    options.progress = [terminal](const BatchProgress& p) {
      if (!terminal) return;
      const std::size_t finished = p.done + p.skipped + p.failed;
      const double per = finished > 0 ? p.elapsed_seconds / static_cast<double>(finished) : 0.0;
      const int width = 30;
      const int filled = p.total > 0 ? static_cast<int>(width * finished / p.total) : width;
      std::cerr << fmt::format("\r[{}{}] {}/{}  done {}  skipped {}  failed {}  ETA {}   ", std::string(filled, '#'),
                               std::string(width - filled, '.'), finished, p.total, p.done, p.skipped, p.failed,
                               minutes(per * static_cast<double>(p.total - finished)))
                << std::flush;
      if (finished == p.total) std::cerr << "\n";
    };
    const StudyTemplate templ(study_template);
    const Manifest rows = readManifest(manifest);
    if (summary_only) {
      templ.check(rows);
      writeCohortSummary(rows, output);
      std::cout << fmt::format("wrote {}/cohort.csv, cohort.json, cohort.html from {} subjects' folders\n", output,
                               rows.rows.size());
      return;
    }
    const BatchResult result = runBatch(templ, rows, options);
    std::size_t done = 0, skipped = 0;
    for (const SubjectOutcome& s : result.subjects) {
      done += s.status == SubjectOutcome::Status::Done;
      skipped += s.status == SubjectOutcome::Status::Skipped;
    }
    std::cout << fmt::format("{} subjects: {} done, {} skipped (unchanged), {} failed; {}\n", result.subjects.size(), done,
                             skipped, result.failed(),
                             no_summary ? "the cohort summary is left to --summary-only"
                                        : fmt::format("wrote {}/cohort.csv, cohort.json, cohort.html", output));
    if (timings) std::cout << batchTimingsText(result);
    for (const SubjectOutcome& s : result.subjects) {  // a weak handedness, an inconsistent landmark, ...
      for (const Warning& warning : s.warnings) std::cout << fmt::format("warning: {}: {}\n", s.subject, warning.message);
    }
    if (result.failed() > 0) {
      for (const SubjectOutcome& s : result.subjects) {
        if (s.status == SubjectOutcome::Status::Failed) std::cerr << fmt::format("failed: {}: {}\n", s.subject, s.error);
      }
      throw Error(fmt::format("{} of {} subjects failed (each has <output>/<subject>.failed.json)", result.failed(),
                              result.subjects.size()));
    }
  }
};

}  // namespace

Action addBatchCommand(CLI::App& app) {
  auto command = std::make_shared<BatchCommand>();
  CLI::App* sub = app.add_subcommand(
      "batch", "Run a study template once per manifest row (a cohort), resumably, and summarise the cohort");
  sub->add_option("TEMPLATE", command->study_template, "Study file (.toml) whose strings may hold {column} placeholders")
      ->required()
      ->check(CLI::ExistingFile);
  sub->add_option("MANIFEST", command->manifest, "CSV with a unique 'subject' column and the template's columns")
      ->required()
      ->check(CLI::ExistingFile);
  sub->add_option("-o,--output", command->output, "Output folder: one folder per subject, and cohort.csv/json/html")
      ->required();
  sub->add_option("-j,--jobs", command->jobs, "Subjects run at once")->check(CLI::Range(1u, 256u));
  sub->add_option("--shard", command->shard, "I/N: every N-th subject from the I-th, for a job array");
  sub->add_flag("--no-render", command->no_render, "Skip the images and the reports' 3D views");
  sub->add_flag("--force", command->force, "Recompute every subject, also those whose inputs are unchanged");
  sub->add_option("--subject", command->subjects, "Run only this subject (repeatable): one job of a workflow engine");
  sub->add_flag("--no-summary", command->no_summary, "Do not rebuild cohort.csv/json/html (a workflow's last job does)");
  sub->add_flag("--summary-only", command->summary_only, "Only rebuild cohort.csv/json/html from the subject folders");
  sub->add_flag("--timings", command->timings, "Print the wall time of each stage, summed over the subjects");
  return [sub, command]() {
    if (!sub->parsed()) return;
    command->argv = {"osteoscale", "batch", command->study_template, command->manifest, "--output", command->output};
    if (command->no_render) command->argv.push_back("--no-render");
    command->run();
  };
}

}  // namespace osteoscale::cli
