// libFuzzer target: the Slicer .mrk.json parser
// osteoscale's own errors are the expected answer to bad input; anything else escaping
// (another exception, a crash, a sanitizer report) is a bug.

#include "osteoscale/error.h"
#include "osteoscale/landmarks.h"

#include <cstddef>
#include <cstdint>
#include <string_view>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  try {
    (void)osteoscale::parseSlicerJson(text, "fuzz.mrk.json");
  } catch (const osteoscale::Error&) {
  }
  return 0;
}
