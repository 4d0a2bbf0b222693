#pragma once
// The output folder of `run` (and of each subject of `batch`): built in a staging sibling,
// swapped in whole, and never allowed to replace a folder that osteoscale did not write
// (docs/outputs.md). Private to the pipeline module.

#include <filesystem>
#include <string>
#include <vector>

namespace osteoscale::detail {

/// The marker that makes a folder osteoscale's own: `run` writes it last, and only a
/// folder holding it (or an empty one) is ever replaced.
inline constexpr const char* kRunMarker = "run.json";

/// @p destination without trailing separators or "." and ".." detours, so that its file
/// name is the folder's name. @throws InvalidArgumentError for a path with no name ("/", "..").
std::filesystem::path normalisedOutputFolder(const std::filesystem::path& destination);

/// Refuses a destination that osteoscale may not replace: a file, a link, or a non-empty
/// folder without a run.json of osteoscale's; and one that would hold any of @p inputs.
/// Removes the staging folders that a killed run left beside it.
/// @throws InvalidArgumentError naming the folder and what to do instead
void checkOutputFolder(const std::filesystem::path& destination, const std::vector<std::filesystem::path>& inputs);

/// A staging folder beside the destination, marked with the owner's process id so that a
/// later run can tell it was abandoned. Removed on destruction unless released.
class StagingFolder {
 public:
  explicit StagingFolder(const std::filesystem::path& destination);
  ~StagingFolder();
  StagingFolder(const StagingFolder&) = delete;
  StagingFolder& operator=(const StagingFolder&) = delete;
  const std::filesystem::path& path() const { return path_; }
  /// The folder was moved into place: nothing to remove.
  void release() { path_.clear(); }

 private:
  std::filesystem::path path_;
};

/// True when @p folder holds a run.json written by osteoscale.
bool isOsteoscaleOutput(const std::filesystem::path& folder);

}  // namespace osteoscale::detail
