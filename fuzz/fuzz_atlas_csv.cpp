// libFuzzer target: the atlas table parser
// osteoscale's own errors are the expected answer to bad input; anything else escaping
// (another exception, a crash, a sanitizer report) is a bug.

#include "osteoscale/error.h"
#include "osteoscale/scaling.h"

#include <cstddef>
#include <cstdint>
#include <string_view>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  try {
    (void)osteoscale::parseAtlasCsv(text, "fuzz.csv");
  } catch (const osteoscale::Error&) {
  }
  return 0;
}
