// Output folders that can never destroy a user's files (docs/outputs.md): only a folder
// osteoscale wrote is replaced, the old results go only once the new ones are in place,
// and staging folders of killed runs are cleaned up by the next run into the same place.

#include "folder_swap.h"

#include "osteoscale/core/atomic_file.h"
#include "osteoscale/core/error.h"
#include "osteoscale/pipeline/pipeline.h"

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <fcntl.h>
#include <random>
#include <set>
#include <string>
#include <sys/syscall.h>
#include <unistd.h>

namespace osteoscale {

namespace fs = std::filesystem;

namespace detail {

namespace {

constexpr const char* kStagingMarker = ".osteoscale-staging";

std::string stagingPrefix(const fs::path& destination) { return temporaryNamePrefix(destination.filename().string()); }

/// True when some process @p pid exists (it may be another user's).
bool processAlive(long pid) { return pid > 0 && (::kill(static_cast<pid_t>(pid), 0) == 0 || errno == EPERM); }

/// True for a folder that holds nothing but the staging marker, or the temporary file it
/// is written through: a run killed between creating its staging folder and finishing
/// the marker leaves such a folder, empty or nearly.
bool holdsOnlyTheMarker(const fs::path& folder) {
  std::error_code ec;
  const std::string temporary = temporaryNamePrefix(kStagingMarker);  // writeFileAtomically's name for it
  for (const fs::directory_entry& entry : fs::directory_iterator(folder, ec)) {
    const std::string name = entry.path().filename().string();
    if (name != kStagingMarker && name.rfind(temporary, 0) != 0) return false;
  }
  return !ec;
}

/// Removes the staging siblings of @p destination whose owner is gone: folders named as
/// StagingFolder names them (".NAME.tmp-PID-TAG") whose process is dead and that are
/// osteoscale's, holding the staging marker (or only its temporary file) or, when a run
/// died between swapping and cleaning up, the old results' run.json.
void removeAbandonedStaging(const fs::path& destination) {
  const fs::path parent = destination.parent_path().empty() ? fs::path(".") : destination.parent_path();
  const std::string prefix = stagingPrefix(destination);
  std::error_code ec;
  for (const fs::directory_entry& entry : fs::directory_iterator(parent, ec)) {
    const std::string name = entry.path().filename().string();
    if (name.rfind(prefix, 0) != 0 || entry.is_symlink(ec) || !entry.is_directory(ec)) continue;
    const char* digits = name.c_str() + prefix.size();
    char* end = nullptr;
    const long pid = std::strtol(digits, &end, 10);
    if (end == digits || *end != '-' || processAlive(pid)) continue;
    if (!fs::exists(entry.path() / kStagingMarker, ec) && !holdsOnlyTheMarker(entry.path()) &&
        !isOsteoscaleOutput(entry.path())) {
      continue;
    }
    fs::remove_all(entry.path(), ec);
  }
}

}  // namespace

fs::path normalisedOutputFolder(const fs::path& destination) {
  fs::path normal = destination.lexically_normal();
  if (!normal.empty() && normal.filename().empty()) normal = normal.parent_path();  // "out/" -> "out"
  const std::string name = normal.filename().string();
  if (normal.empty() || name.empty() || name == "." || name == ".." || normal == normal.root_path()) {
    throw InvalidArgumentError(fmt::format("output folder '{}' names no folder of its own; give a path such as "
                                           "'out/study'",
                                           destination.string()));
  }
  return normal;
}

bool isOsteoscaleOutput(const fs::path& folder) {
  // Results written before run.json existed hold exactly the layout `run` writes and
  // nothing else; such a folder can only lose osteoscale's own results.
  static const std::set<std::string> kEarlierLayout{"report.html", "report.md", "summary.txt", "fits",
                                                    "crossval",    "atlas",     "images",      "meshes"};
  std::error_code ec;
  if (!fs::exists(folder / kRunMarker, ec) && fs::exists(folder / "report.html", ec) &&
      fs::exists(folder / "summary.txt", ec) && fs::is_directory(folder / "fits", ec)) {
    bool only_ours = true;
    for (const fs::directory_entry& entry : fs::directory_iterator(folder, ec)) {
      only_ours = only_ours && kEarlierLayout.count(entry.path().filename().string()) != 0 && !entry.is_symlink(ec);
    }
    if (only_ours && !ec) return true;
  }
  try {
    const nlohmann::json marker = nlohmann::json::parse(readFile(folder / kRunMarker));
    return marker.is_object() && marker.value("tool", "") == "osteoscale";
  } catch (const std::exception&) {
    return false;
  }
}

void checkOutputFolder(const fs::path& destination, const std::vector<fs::path>& inputs) {
  const fs::path target = fs::weakly_canonical(fs::absolute(destination));
  for (const fs::path& input : inputs) {
    if (input.empty()) continue;
    const fs::path in = fs::weakly_canonical(fs::absolute(input));
    auto t = target.begin();
    auto i = in.begin();
    while (t != target.end() && i != in.end() && *t == *i) ++t, ++i;
    if (t == target.end()) {
      throw InvalidArgumentError(fmt::format("output folder '{}' holds the input '{}'; refusing to replace it",
                                             destination.string(), input.string()));
    }
  }
  std::error_code ec;
  const fs::file_status link_status = fs::symlink_status(destination, ec);
  if (fs::is_symlink(link_status)) {
    throw InvalidArgumentError(fmt::format("output folder '{}' is a symbolic link; osteoscale replaces only real "
                                           "folders it wrote. Give the folder the link points to, or a new path",
                                           destination.string()));
  }
  if (fs::exists(link_status)) {
    if (!fs::is_directory(link_status)) {
      throw InvalidArgumentError(fmt::format("output folder '{}' exists and is not a folder; refusing to replace it",
                                             destination.string()));
    }
    if (!fs::is_empty(destination, ec) && !isOsteoscaleOutput(destination)) {
      throw InvalidArgumentError(fmt::format(
          "output folder '{}' is not empty and was not written by osteoscale (it has no {} of osteoscale's); "
          "refusing to replace it, which would delete what it holds. Give a new or empty folder",
          destination.string(), kRunMarker));
    }
  }
  removeAbandonedStaging(destination);
}

StagingFolder::StagingFolder(const fs::path& destination) {
  std::random_device entropy;
  path_ = destination.parent_path() / fmt::format("{}{}-{:08x}", stagingPrefix(destination), ::getpid(), entropy());
  if (!fs::create_directories(path_)) {
    throw IoError(fmt::format("cannot create the staging folder '{}'", path_.string()));
  }
  writeFileAtomically(path_ / kStagingMarker, std::to_string(::getpid()));
}

StagingFolder::~StagingFolder() {
  std::error_code ec;
  if (!path_.empty()) fs::remove_all(path_, ec);
}

}  // namespace detail

void replaceFolder(const fs::path& staged, const fs::path& destination) {
  std::error_code ec;
  fs::remove(staged / detail::kStagingMarker, ec);
  if (!fs::exists(fs::symlink_status(destination, ec))) {
    if (std::rename(staged.c_str(), destination.c_str()) != 0) {
      throw IoError(fmt::format("cannot move the results into '{}': {}", destination.string(), std::strerror(errno)));
    }
    return;
  }
  if (!fs::is_directory(fs::symlink_status(destination, ec))) {
    throw IoError(fmt::format("cannot write the results to '{}': it exists and is not a folder", destination.string()));
  }
  // Swap the two folders in one step: readers see the old results or the new, never a mix.
  // RENAME_EXCHANGE is 2 in <linux/fs.h>; the raw system call avoids needing a new glibc.
  constexpr unsigned kRenameExchange = 2;
  if (::syscall(SYS_renameat2, AT_FDCWD, staged.c_str(), AT_FDCWD, destination.c_str(), kRenameExchange) == 0) {
    fs::remove_all(staged, ec);  // it now holds the old results, which were osteoscale's
    return;
  }
  // No atomic exchange on this file system: the old folder aside, the new one in, and the
  // old one back if that fails; it is deleted only once the new one is in place.
  const fs::path aside = staged.string() + ".old";
  if (std::rename(destination.c_str(), aside.c_str()) != 0) {
    throw IoError(fmt::format("cannot replace '{}': {}", destination.string(), std::strerror(errno)));
  }
  if (std::rename(staged.c_str(), destination.c_str()) != 0) {
    const std::string reason = std::strerror(errno);
    std::rename(aside.c_str(), destination.c_str());
    throw IoError(fmt::format("cannot replace '{}': {}; the earlier results were left in place", destination.string(),
                              reason));
  }
  fs::remove_all(aside, ec);
}

}  // namespace osteoscale
