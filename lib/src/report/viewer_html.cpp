#include "viewer_html.h"

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cstdint>

namespace osteoscale::report_detail {

std::string base64(const std::string& bytes) {
  static const char* alphabet = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  for (std::size_t i = 0; i < bytes.size(); i += 3) {
    const std::size_t n = std::min<std::size_t>(3, bytes.size() - i);
    std::uint32_t chunk = 0;
    for (std::size_t k = 0; k < 3; ++k) {
      chunk = (chunk << 8) | (k < n ? static_cast<unsigned char>(bytes[i + k]) : 0u);
    }
    for (std::size_t k = 0; k < 4; ++k) {
      out += k <= n ? alphabet[(chunk >> (18 - 6 * k)) & 0x3f] : '=';
    }
  }
  return out;
}

std::string viewerContainer(const BoneViewer& viewer, const std::string& title) {
  nlohmann::json scene = nlohmann::json::parse(viewer.scene_json);
  scene["glb"] = base64(viewer.glb);
  // Inside <script>, "</" would end the element early; "<\/" is the same JSON string.
  std::string json = scene.dump();
  for (std::size_t at = json.find("</"); at != std::string::npos; at = json.find("</", at + 3)) {
    json.replace(at, 2, "<\\/");
  }
  return fmt::format(
      "<figure class=\"viewer\"><div data-viewer=\"loading\" aria-label=\"{0}\">"
      "<script type=\"application/json\">{1}</script></div>"
      "<figcaption>{0}: drag to turn, scroll to zoom, right-drag to pan; point at an attachment for its muscle and "
      "predicted error.</figcaption></figure>\n",
      title, json);
}

}  // namespace osteoscale::report_detail
