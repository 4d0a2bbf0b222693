#pragma once
/// @file atomic_file.h
/// Writing output files so that nothing is ever half-written: the content goes to a
/// temporary file in the same folder, is flushed to disk, and is then renamed over
/// the destination. A reader sees either the old file or the complete new one.

#include "osteoscale/core/text_fields.h"

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace osteoscale {

/// Writes @p content to @p path atomically (temporary file + rename).
/// Only regular files are written: a device node, FIFO or socket at @p path is refused.
/// A symbolic link is written through: its target is replaced atomically and the link
/// itself stays (docs/outputs.md).
/// @throws IoError naming the path and the system's reason on any failure; the
///         destination is then untouched and the temporary file removed.
void writeFileAtomically(const std::filesystem::path& path, std::string_view content);

/// Writes several files all or nothing: every content goes to a temporary file first,
/// and the temporaries are renamed over their destinations only when all were written.
/// If a rename still fails, the files already replaced are restored from hard-link
/// backups, so a failure leaves every destination as it was.
/// @throws IoError naming the path that failed and the system's reason.
void writeFilesAtomically(const std::vector<std::pair<std::filesystem::path, std::string>>& files);

/// How the name of a temporary sibling of a file or folder named @p filename begins:
/// ".NAME.tmp-", then the writing process's id and a random tag. The one naming scheme of
/// writeFileAtomically()'s temporaries and of `run`'s staging folders, by which their
/// leftovers are known.
std::string temporaryNamePrefix(const std::string& filename);

/// Where an output named @p path is really written: the target of a symbolic link
/// (links followed), else @p path. @throws IoError for a device node, FIFO, socket or
/// folder at that place.
std::filesystem::path resolveOutputFile(const std::filesystem::path& path);

/// Checks that @p name can be one component of a file name made from data (a bone or
/// a muscle name): non-empty, at most text::kMaxNameBytes bytes, no '/' or '\\', not "." or
/// "..", no control characters. @p what says where it came from ("study.toml: bone").
/// @throws InvalidArgumentError naming it (escaped) and the rule it breaks.
void checkFileNameComponent(std::string_view name, std::string_view what);

/// The size of a file that can be opened for reading, without reading it.
/// @throws IoError naming the path when it is a folder or cannot be opened.
std::uintmax_t checkReadable(const std::filesystem::path& path);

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
