#include "osteoscale/core/error.h"

#include <fmt/format.h>

#include <utility>

namespace osteoscale {

namespace {
std::string locate(const std::string& file, std::size_t line, const std::string& what) {
  if (line == 0) return fmt::format("{}: {}", file, what);
  return fmt::format("{}:{}: {}", file, line, what);
}
}  // namespace

ParseError::ParseError(std::string file, std::size_t line, const std::string& what)
    : Error(locate(file, line, what)), file_(std::move(file)), line_(line) {}

}  // namespace osteoscale
