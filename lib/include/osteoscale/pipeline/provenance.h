#pragma once
// What run.json records of a file and of the machine (private to pipeline).

#include <filesystem>
#include <string>

namespace osteoscale::detail {

/// The SHA-256 of a file's bytes, as 64 hex digits (OpenSSL's EVP digest).
/// @throws IoError naming the file
std::string sha256Hex(const std::filesystem::path& file);

/// The operating system, its release and the machine, as uname reports them.
std::string hostSystem();

}  // namespace osteoscale::detail
