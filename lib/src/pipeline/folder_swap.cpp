#include "osteoscale/error.h"
#include "osteoscale/pipeline.h"

#include <fmt/format.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fcntl.h>
#include <sys/syscall.h>
#include <unistd.h>

namespace osteoscale {

namespace fs = std::filesystem;

void replaceFolder(const fs::path& staged, const fs::path& destination) {
  std::error_code ec;
  if (!fs::exists(destination, ec)) {
    if (std::rename(staged.c_str(), destination.c_str()) != 0) {
      throw IoError(fmt::format("cannot move the results into '{}': {}", destination.string(), std::strerror(errno)));
    }
    return;
  }
  if (!fs::is_directory(destination, ec)) {
    throw IoError(fmt::format("cannot write the results to '{}': it exists and is not a folder", destination.string()));
  }
  // Swap the two folders in one step: readers see the old results or the new, never a mix.
  // RENAME_EXCHANGE is 2 in <linux/fs.h>; the raw system call avoids needing a new glibc.
  constexpr unsigned kRenameExchange = 2;
  if (::syscall(SYS_renameat2, AT_FDCWD, staged.c_str(), AT_FDCWD, destination.c_str(), kRenameExchange) != 0) {
    // No atomic exchange on this file system: move the old folder aside, then the new in.
    const fs::path aside = staged.string() + ".old";
    if (std::rename(destination.c_str(), aside.c_str()) != 0 || std::rename(staged.c_str(), destination.c_str()) != 0) {
      throw IoError(fmt::format("cannot replace '{}': {}", destination.string(), std::strerror(errno)));
    }
    fs::remove_all(aside, ec);
    return;
  }
  fs::remove_all(staged, ec);  // now holds the old results
}

}  // namespace osteoscale
