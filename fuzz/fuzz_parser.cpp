// libFuzzer target for one parser of user files, chosen at compile time by
// OSTEOSCALE_FUZZ_PARSER (see CMakeLists.txt). osteoscale's own errors are the expected
// answer to bad input; anything else escaping (another exception, a crash, a sanitizer
// report) is a bug.

#include "osteoscale/core/error.h"
#include "osteoscale/landmarks/landmarks.h"
#include "osteoscale/opensim/fitted_model.h"
#include "osteoscale/opensim/opensim.h"
#include "osteoscale/report/report.h"
#include "osteoscale/scaling/scaling.h"
#include "osteoscale/pipeline/study.h"

#include <cstddef>
#include <cstdint>
#include <map>
#include <string>
#include <string_view>

namespace {

void parse(std::string_view text) {
  using namespace osteoscale;
#if OSTEOSCALE_FUZZ_PARSER == 1
  (void)parseLandmarksCsv(text, "fuzz.csv");
#elif OSTEOSCALE_FUZZ_PARSER == 2
  (void)parseSlicerJson(text, "fuzz.mrk.json");
#elif OSTEOSCALE_FUZZ_PARSER == 3
  (void)parseSlicerFcsv(text, "fuzz.fcsv");
#elif OSTEOSCALE_FUZZ_PARSER == 4
  (void)parseMeshLabPp(text, "fuzz.pp");
#elif OSTEOSCALE_FUZZ_PARSER == 5
  (void)parseAtlasCsv(text, "fuzz.csv");
#elif OSTEOSCALE_FUZZ_PARSER == 6
  (void)parseStudy(text, "/nonexistent/fuzz.toml");
#elif OSTEOSCALE_FUZZ_PARSER == 7
  (void)parseStudy(text, "/nonexistent/fuzz.json");
#elif OSTEOSCALE_FUZZ_PARSER == 8
  (void)parseBoneMapping(text, "fuzz.json");
#elif OSTEOSCALE_FUZZ_PARSER == 9
  // The model, its atlas, and the scaled model under a scale on every body (ground has
  // no frame to scale): the writer walks the same tree the reader accepted, and measures
  // every muscle through its joints and wraps.
  const OsimModel model = parseOsimModel(text, "fuzz.osim");
  (void)atlasFromModel(model);
  std::map<std::string, BoneMapping> bones;
  for (const OsimBody& body : model.bodies) {
    if (body.name == "ground") continue;
    BoneMapping& mapping = bones[body.name];
    mapping.transform.scale = 1.5;
  }
  (void)parseOsimModel(scaleModel(model, bones).text, "fuzz-scaled.osim");
#else
#error "OSTEOSCALE_FUZZ_PARSER must name a parser (1..9)"
#endif
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    parse(std::string_view(reinterpret_cast<const char*>(data), size));
  } catch (const osteoscale::Error&) {
  }
  return 0;
}
