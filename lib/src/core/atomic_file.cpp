#include "osteoscale/core/atomic_file.h"

#include "osteoscale/core/error.h"

#include <fmt/format.h>

#include <array>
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
  const auto tag = temporaryNamePrefix(path.filename().string()) + fmt::format("{}-{:08x}", ::getpid(), entropy());
  return path.parent_path() / tag;
}

}  // namespace

std::string temporaryNamePrefix(const std::string& filename) { return "." + filename + ".tmp-"; }

fs::path resolveOutputFile(const fs::path& path) {
  std::error_code ec;
  fs::path target = path;
  // A chain of links is followed to its end; a dangling link names the file to create.
  for (int hops = 0; fs::is_symlink(fs::symlink_status(target, ec)); ++hops) {
    if (hops == 40) throw IoError(fmt::format("cannot write '{}': too many levels of symbolic links", path.string()));
    const fs::path link = fs::read_symlink(target, ec);
    if (ec) throw IoError(fmt::format("cannot write '{}': {}", path.string(), ec.message()));
    target = link.is_absolute() ? link : target.parent_path() / link;
  }
  const fs::file_status status = fs::status(target, ec);
  if (fs::exists(status)) {
    if (fs::is_directory(status)) throw IoError(fmt::format("cannot write '{}': it is a folder", path.string()));
    if (!fs::is_regular_file(status)) {
      const char* kind = fs::is_fifo(status) ? "a FIFO"
                         : fs::is_socket(status) ? "a socket"
                         : (fs::is_block_file(status) || fs::is_character_file(status)) ? "a device node"
                                                                                      : "not a regular file";
      throw IoError(fmt::format("cannot write '{}': it is {}; osteoscale writes only regular files", path.string(), kind));
    }
  }
  return target;
}

namespace {

/// The content written and flushed to a new temporary sibling of @p destination.
fs::path writeTemporary(const fs::path& shown, const fs::path& destination, std::string_view content) {
  const fs::path parent = destination.parent_path().empty() ? fs::path(".") : destination.parent_path();
  std::error_code ec;
  if (!fs::is_directory(parent, ec)) {
    throw IoError(fmt::format("cannot write '{}': folder '{}' does not exist", shown.string(), parent.string()));
  }
  const fs::path temporary = temporarySibling(destination);
  const int fd = ::open(temporary.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (fd < 0) throw IoError(fmt::format("cannot write '{}': {}", shown.string(), systemReason()));
  auto fail = [&](const std::string& reason) {
    ::close(fd);
    ::unlink(temporary.c_str());
    throw IoError(fmt::format("cannot write '{}': {}", shown.string(), reason));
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
    throw IoError(fmt::format("cannot write '{}': {}", shown.string(), systemReason()));
  }
  return temporary;
}

}  // namespace

void writeFileAtomically(const fs::path& path, std::string_view content) {
  const fs::path destination = resolveOutputFile(path);
  const fs::path temporary = writeTemporary(path, destination, content);
  if (::rename(temporary.c_str(), destination.c_str()) != 0) {
    const std::string reason = systemReason();
    ::unlink(temporary.c_str());
    throw IoError(fmt::format("cannot write '{}': {}", path.string(), reason));
  }
}

void writeFilesAtomically(const std::vector<std::pair<fs::path, std::string>>& files) {
  struct Staged {
    fs::path shown, destination, temporary, backup;
  };
  std::vector<Staged> staged;
  const auto discard = [&] {
    for (const Staged& s : staged) {
      if (!s.temporary.empty()) ::unlink(s.temporary.c_str());
      if (!s.backup.empty()) ::unlink(s.backup.c_str());
    }
  };
  try {
    for (const auto& [path, content] : files) {
      Staged s;
      s.shown = path;
      s.destination = resolveOutputFile(path);
      s.temporary = writeTemporary(path, s.destination, content);
      staged.push_back(s);
    }
  } catch (...) {
    discard();
    throw;
  }
  // Every temporary is complete: now the renames, with a hard link to each old file so
  // that a rename failing half-way can put the earlier ones back.
  for (Staged& s : staged) {
    std::error_code ec;
    if (!fs::exists(s.destination, ec)) continue;
    s.backup = temporarySibling(s.destination).string() + ".old";
    if (::link(s.destination.c_str(), s.backup.c_str()) != 0) {
      const std::string reason = systemReason();
      s.backup.clear();
      discard();
      throw IoError(fmt::format("cannot write '{}': {} (making a backup of the old file)", s.shown.string(), reason));
    }
  }
  for (std::size_t i = 0; i < staged.size(); ++i) {
    if (::rename(staged[i].temporary.c_str(), staged[i].destination.c_str()) == 0) {
      staged[i].temporary.clear();
      continue;
    }
    const std::string reason = systemReason();
    for (std::size_t j = 0; j < i; ++j) {
      if (!staged[j].backup.empty()) {
        ::rename(staged[j].backup.c_str(), staged[j].destination.c_str());
        staged[j].backup.clear();
      } else {
        ::unlink(staged[j].destination.c_str());  // it did not exist before
      }
    }
    discard();
    throw IoError(fmt::format("cannot write '{}': {}; the other outputs were left as they were", staged[i].shown.string(),
                              reason));
  }
  discard();  // the backups
}

void checkFileNameComponent(std::string_view name, std::string_view what) {
  const auto refuse = [&](std::string_view rule) {
    const std::string shown = text::printable(name);
    throw InvalidArgumentError(fmt::format("{} '{}' {}; it names output files, so it must be a plain name", what, shown, rule));
  };
  if (name.empty()) refuse("is empty");
  if (name.size() > text::kMaxNameBytes) refuse(fmt::format("is {} bytes long (the limit is {})", name.size(), text::kMaxNameBytes));
  if (name == "." || name == "..") refuse("is a folder reference");
  for (const unsigned char c : name) {
    if (c == '/' || c == '\\') refuse("holds a path separator");
    if (c < 0x20 || c == 0x7f) refuse("holds a control character");
  }
}

namespace {

/// @p path opened for reading. @throws IoError for a folder or a file that cannot be opened
std::ifstream openForReading(const fs::path& path) {
  std::error_code ec;
  if (fs::is_directory(path, ec)) {
    throw IoError(fmt::format("cannot read '{}': it is a folder", path.string()));
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    throw IoError(fmt::format("cannot read '{}': {}", path.string(), systemReason()));
  }
  return in;
}

}  // namespace

std::uintmax_t checkReadable(const fs::path& path) {
  openForReading(path);
  std::error_code ec;
  const std::uintmax_t size = fs::file_size(path, ec);
  return ec ? 0 : size;
}

std::string readFile(const fs::path& path) {
  std::ifstream in = openForReading(path);
  std::string content;
  // Sized once from the file's size, a hint only (the file may grow, a pipe has none), so
  // that a table of 10^6 rows is read without the copies of a growing stream buffer.
  std::error_code ec;
  const std::uintmax_t size = fs::file_size(path, ec);
  if (!ec) content.reserve(static_cast<std::size_t>(size));
  std::array<char, 1 << 16> block;
  while (in.read(block.data(), static_cast<std::streamsize>(block.size())) || in.gcount() > 0) {
    content.append(block.data(), static_cast<std::size_t>(in.gcount()));
  }
  if (in.bad()) {
    throw IoError(fmt::format("cannot read '{}': read failed", path.string()));
  }
  return content;
}

bool samePath(const fs::path& a, const fs::path& b) {
  if (a.empty() || b.empty()) return false;  // "not given" names no file
  std::error_code ec;
  if (fs::exists(a, ec) && fs::exists(b, ec)) return fs::equivalent(a, b, ec);
  // A path the system cannot resolve (a name too long, say) is compared as written.
  std::error_code ec_a, ec_b;
  const fs::path ca = fs::weakly_canonical(a, ec_a), cb = fs::weakly_canonical(b, ec_b);
  if (ec_a || ec_b) return fs::absolute(a, ec_a).lexically_normal() == fs::absolute(b, ec_b).lexically_normal();
  return ca == cb;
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
