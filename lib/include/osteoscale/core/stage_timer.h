#pragma once
/// @file stage_timer.h
/// The wall time of each stage of a run, as `run --timings` and the report list them.

#include <chrono>
#include <string>
#include <utility>
#include <vector>

namespace osteoscale {

/// Stage name and seconds, in the order the stages ran.
using StageTimings = std::vector<std::pair<std::string, double>>;

/// Times one stage after another into a StageTimings: a stage runs from the timer's
/// construction, or the previous next(), to the following next() or the timer's end.
class StageTimer {
 public:
  StageTimer(StageTimings& timings, std::string stage) : timings_(timings), stage_(std::move(stage)) {}
  ~StageTimer() { finish(); }
  StageTimer(const StageTimer&) = delete;
  StageTimer& operator=(const StageTimer&) = delete;

  /// Ends the current stage and starts @p stage.
  void next(std::string stage) {
    finish();
    stage_ = std::move(stage);
    start_ = std::chrono::steady_clock::now();
  }

 private:
  void finish() {
    timings_.emplace_back(stage_, std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count());
  }

  StageTimings& timings_;
  std::string stage_;
  std::chrono::steady_clock::time_point start_ = std::chrono::steady_clock::now();
};

}  // namespace osteoscale
