#pragma once
/// @file error.h
/// The exception types of osteoscale. Every library error is a typed exception
/// whose message names what went wrong and where (file, line, landmark, numbers),
/// so that the command-line tool can print it as one line and exit non-zero.

#include <cstddef>
#include <stdexcept>
#include <string>

namespace osteoscale {

/// Base of every exception thrown by osteoscale.
class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& message) : std::runtime_error(message) {}
};

/// A malformed input file. The message starts with "file:line: ".
class ParseError : public Error {
 public:
  ParseError(std::string file, std::size_t line, const std::string& what);
  /// The file the error was found in.
  const std::string& file() const noexcept { return file_; }
  /// 1-based line number, or 0 when the error concerns the whole file.
  std::size_t line() const noexcept { return line_; }

 private:
  std::string file_;
  std::size_t line_;
};

/// A file that cannot be opened, read or written.
class IoError : public Error {
 public:
  using Error::Error;
};

/// An argument that is invalid whatever the data (e.g. an unknown unit name).
class InvalidArgumentError : public Error {
 public:
  using Error::Error;
};

}  // namespace osteoscale
