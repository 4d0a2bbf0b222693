#include "osteoscale/core/version.h"

namespace osteoscale {

std::string version() {
  const std::string describe = OSTEOSCALE_GIT_DESCRIBE;
  return describe.empty() ? std::string(OSTEOSCALE_VERSION) : std::string(OSTEOSCALE_VERSION) + " (git " + describe + ")";
}

}  // namespace osteoscale
