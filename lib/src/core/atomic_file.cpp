#include "osteoscale/atomic_file.h"

#include "osteoscale/error.h"

#include <fmt/format.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fcntl.h>
#include <fstream>
#include <iterator>
#include <random>
#include <sstream>
#include <unistd.h>

namespace fs = std::filesystem;

namespace osteoscale {

namespace {

std::string systemReason() { return std::strerror(errno); }

// A name beside the destination, so that the final rename stays within one file
// system and is therefore atomic (POSIX rename(2)).
fs::path temporarySibling(const fs::path& path) {
  std::random_device entropy;
  const auto tag = fmt::format(".{}.tmp-{}-{:08x}", path.filename().string(), ::getpid(), entropy());
  return path.parent_path() / tag;
}

}  // namespace

void writeFileAtomically(const fs::path& path, std::string_view content) {
  const fs::path parent = path.parent_path().empty() ? fs::path(".") : path.parent_path();
  std::error_code ec;
  if (!fs::is_directory(parent, ec)) {
    throw IoError(fmt::format("cannot write '{}': folder '{}' does not exist", path.string(), parent.string()));
  }
  if (fs::is_directory(path, ec)) {
    throw IoError(fmt::format("cannot write '{}': it is a folder", path.string()));
  }
  const fs::path temporary = temporarySibling(path);
  const int fd = ::open(temporary.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (fd < 0) {
    throw IoError(fmt::format("cannot write '{}': {}", path.string(), systemReason()));
  }
  auto fail = [&](const std::string& reason) {
    ::close(fd);
    ::unlink(temporary.c_str());
    throw IoError(fmt::format("cannot write '{}': {}", path.string(), reason));
  };
  const char* data = content.data();
  std::size_t remaining = content.size();
  while (remaining > 0) {
    const ssize_t written = ::write(fd, data, remaining);
    if (written < 0) {
      if (errno == EINTR) continue;
      fail(systemReason());
    }
    data += written;
    remaining -= static_cast<std::size_t>(written);
  }
  // Flush before the rename: otherwise a crash could leave a complete name with
  // incomplete content.
  if (::fsync(fd) != 0) fail(systemReason());
  if (::close(fd) != 0) {
    ::unlink(temporary.c_str());
    throw IoError(fmt::format("cannot write '{}': {}", path.string(), systemReason()));
  }
  if (::rename(temporary.c_str(), path.c_str()) != 0) {
    const std::string reason = systemReason();
    ::unlink(temporary.c_str());
    throw IoError(fmt::format("cannot write '{}': {}", path.string(), reason));
  }
}

std::string readFile(const fs::path& path) {
  std::error_code ec;
  if (fs::is_directory(path, ec)) {
    throw IoError(fmt::format("cannot read '{}': it is a folder", path.string()));
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    throw IoError(fmt::format("cannot read '{}': {}", path.string(), systemReason()));
  }
  std::ostringstream buffer;
  buffer << in.rdbuf();
  if (in.bad()) {
    throw IoError(fmt::format("cannot read '{}': read failed", path.string()));
  }
  return buffer.str();
}

bool samePath(const fs::path& a, const fs::path& b) {
  std::error_code ec;
  if (fs::exists(a, ec) && fs::exists(b, ec)) return fs::equivalent(a, b, ec);
  return fs::weakly_canonical(a, ec) == fs::weakly_canonical(b, ec);
}

void checkOutputsAreNotInputs(const std::vector<fs::path>& outputs, const std::vector<fs::path>& inputs) {
  for (std::size_t i = 0; i < outputs.size(); ++i) {
    if (outputs[i].empty()) continue;
    for (const fs::path& input : inputs) {
      if (samePath(outputs[i], input)) {
        throw InvalidArgumentError(
            fmt::format("output '{}' is one of the inputs; refusing to overwrite it", outputs[i].string()));
      }
    }
    for (std::size_t j = 0; j < i; ++j) {
      if (!outputs[j].empty() && samePath(outputs[i], outputs[j])) {
        throw InvalidArgumentError(fmt::format("output '{}' is named twice", outputs[i].string()));
      }
    }
  }
}

}  // namespace osteoscale
