#pragma once
/// @file atomic_file.h
/// Writing output files so that nothing is ever half-written: the content goes to a
/// temporary file in the same folder, is flushed to disk, and is then renamed over
/// the destination. A reader sees either the old file or the complete new one.

#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace osteoscale {

/// Writes @p content to @p path atomically (temporary file + rename).
/// @throws IoError naming the path and the system's reason on any failure; the
///         destination is then untouched and the temporary file removed.
void writeFileAtomically(const std::filesystem::path& path, std::string_view content);

/// Reads a whole file.
/// @throws IoError naming the path when it cannot be opened or read.
std::string readFile(const std::filesystem::path& path);

/// True when @p a and @p b name the same existing file (after resolving links), or the
/// same path when neither exists. Used to refuse an output that would overwrite an input.
bool samePath(const std::filesystem::path& a, const std::filesystem::path& b);

/// Refuses outputs that would overwrite an input, or that name one file twice.
/// Empty paths (an output not asked for) are ignored.
/// @throws InvalidArgumentError naming the path.
void checkOutputsAreNotInputs(const std::vector<std::filesystem::path>& outputs,
                              const std::vector<std::filesystem::path>& inputs);

}  // namespace osteoscale
