// The pieces every .osim reader shares (osim_reader.h).

#include "osim_xml.h"

#include "osteoscale/core/error.h"
#include "osteoscale/core/text_fields.h"

#include <fmt/format.h>

#include <algorithm>

#include <cstdlib>
#include <cstring>
#include <sstream>

namespace osteoscale::osim_detail {

std::size_t Reader::lineOf(const pugi::xml_node& node) const {
  const std::ptrdiff_t offset = node.offset_debug();
  return offset < 0 ? 0 : text::lineOfOffset(text_, static_cast<std::size_t>(offset));
}

void Reader::fail(const pugi::xml_node& node, const std::string& message) const {
  throw ParseError(origin_, lineOf(node), message);
}

std::vector<double> Reader::numbers(const pugi::xml_node& element, const std::string& what) const {
  std::vector<double> values;
  std::istringstream stream(element.child_value());
  std::string token;
  while (stream >> token) values.push_back(text::parseNumber(token, element.name(), what, origin_, lineOf(element)));
  return values;
}

std::vector<double> Reader::numbersOf(const pugi::xml_node& parent, const char* child, std::size_t count,
                                      const std::string& what) const {
  const pugi::xml_node element = parent.child(child);
  if (!element) fail(parent, fmt::format("{}: no <{}>", what, child));
  std::vector<double> values = numbers(element, what);
  if (values.size() != count) {
    fail(element, fmt::format("{}: <{}> holds {} number(s), expected {}", what, child, values.size(), count));
  }
  return values;
}

Eigen::Vector3d Reader::vector3(const pugi::xml_node& parent, const char* child, const std::string& what) const {
  const std::vector<double> v = numbersOf(parent, child, 3, what);
  return {v[0], v[1], v[2]};
}

double Reader::numberOr(const pugi::xml_node& parent, const char* child, double fallback,
                        const std::string& what) const {
  return parent.child(child) ? numbersOf(parent, child, 1, what)[0] : fallback;
}

std::string lastComponent(std::string_view path) {
  path = text::trim(path);
  const std::size_t slash = path.find_last_of('/');
  return std::string(slash == std::string_view::npos ? path : path.substr(slash + 1));
}

pugi::xml_node firstElement(const pugi::xml_node& node) {
  pugi::xml_node child = node.first_child();
  while (child && child.type() != pugi::node_element) child = child.next_sibling();
  return child;
}

bool isFunctionElement(std::string_view name) {
  for (const char* type : {"SimmSpline", "NaturalCubicSpline", "PiecewiseLinearFunction", "LinearFunction", "Constant",
                           "MultiplierFunction", "GCVSpline", "PiecewiseConstantFunction", "PolynomialFunction",
                           "StepFunction", "Sine", "FunctionAdapter"}) {
    if (name == type) return true;
  }
  return false;
}

OsimFunction parseFunctionElement(const Reader& reader, pugi::xml_node function, const std::string& what) {
  OsimFunction f;
  if (std::strcmp(function.name(), "MultiplierFunction") == 0) {
    f.multiplier = reader.numbersOf(function, "scale", 1, what)[0];
    const pugi::xml_node next = firstElement(function.child("function"));
    if (!next) reader.fail(function, fmt::format("{}: MultiplierFunction holds no <function>", what));
    function = next;
  }
  f.type = function.name();
  if (f.type == "Constant") {
    f.y = reader.numbersOf(function, "value", 1, what);
  } else if (f.type == "LinearFunction") {
    f.y = reader.numbersOf(function, "coefficients", 2, what);
  } else if (f.type == "SimmSpline" || f.type == "NaturalCubicSpline" || f.type == "PiecewiseLinearFunction") {
    const pugi::xml_node x = function.child("x"), y = function.child("y");
    if (!x || !y) reader.fail(function, fmt::format("{}: {} needs <x> and <y>", what, f.type));
    f.x = reader.numbers(x, what);
    f.y = reader.numbers(y, what);
    if (f.x.size() != f.y.size() || f.x.empty()) {
      reader.fail(function, fmt::format("{}: {} has {} knot(s) in <x> but {} value(s) in <y>", what, f.type,
                                        f.x.size(), f.y.size()));
    }
    for (std::size_t i = 1; i < f.x.size(); ++i) {
      if (!(f.x[i] > f.x[i - 1])) {
        reader.fail(x, fmt::format("{}: {} knots must increase, but knot {} is {} after {}", what, f.type, i + 1,
                                   f.x[i], f.x[i - 1]));
      }
    }
  } else {
    reader.fail(function, fmt::format("{}: function type '{}' is not supported (SimmSpline, NaturalCubicSpline, "
                                      "PiecewiseLinearFunction, LinearFunction, Constant, MultiplierFunction)",
                                      what, text::printable(f.type)));
  }
  return f;
}

OsimFunction parseFunction(const Reader& reader, const pugi::xml_node& holder, const std::string& what) {
  const pugi::xml_node function = firstElement(holder);
  if (!function) reader.fail(holder, fmt::format("{}: <{}> holds no function", what, holder.name()));
  return parseFunctionElement(reader, function, what);
}

std::vector<pugi::xml_node> pathForces(const pugi::xml_node& model) {
  std::vector<pugi::xml_node> forces;
  for (const pugi::xml_node force : model.child("ForceSet").child("objects").children()) {
    if (force.type() == pugi::node_element && force.child("GeometryPath")) forces.push_back(force);
  }
  return forces;
}

std::vector<pugi::xml_node> pathPointElements(const pugi::xml_node& force) {
  std::vector<pugi::xml_node> points;
  for (const pugi::xml_node point : force.child("GeometryPath").child("PathPointSet").child("objects").children()) {
    if (point.type() == pugi::node_element) points.push_back(point);
  }
  return points;
}

std::vector<pugi::xml_node> jointElements(const pugi::xml_node& model) {
  std::vector<pugi::xml_node> joints;
  for (const pugi::xml_node joint : model.child("JointSet").child("objects").children()) {
    if (joint.type() == pugi::node_element) joints.push_back(joint);
  }
  for (const pugi::xml_node body : model.child("BodySet").child("objects").children("Body")) {
    if (std::strcmp(body.attribute("name").value(), "ground") == 0) continue;
    if (const pugi::xml_node joint = firstElement(body.child("Joint"))) joints.push_back(joint);
  }
  return joints;
}

pugi::xml_node transformAxisFunction(const pugi::xml_node& axis) {
  if (const pugi::xml_node holder = axis.child("function")) return firstElement(holder);
  for (const pugi::xml_node child : axis.children()) {
    if (child.type() == pugi::node_element && isFunctionElement(child.name())) return child;
  }
  return {};
}

void multiplyNumber(pugi::xml_node element, double factor) {
  const double value = std::strtod(element.child_value(), nullptr) * factor;
  setText(element, fullPrecision(&value, 1));
}

std::string fullPrecision(const double* values, std::size_t count) {
  std::string out;
  for (std::size_t i = 0; i < count; ++i) out += fmt::format("{}{:.17g}", i == 0 ? "" : " ", values[i]);
  return out;
}

void setText(pugi::xml_node element, const std::string& text) {
  for (pugi::xml_node child = element.first_child(); child;) {
    const pugi::xml_node next = child.next_sibling();
    if (child.type() == pugi::node_pcdata || child.type() == pugi::node_cdata) element.remove_child(child);
    child = next;
  }
  element.prepend_child(pugi::node_pcdata).set_value(text.c_str());
}

pugi::xml_node functionElement(const pugi::xml_node& holder) {
  pugi::xml_node f = firstElement(holder);
  if (f && std::strcmp(f.name(), "MultiplierFunction") == 0) f = firstElement(f.child("function"));
  return f;
}

void multiplyFunction(pugi::xml_node function, double factor) {
  if (std::strcmp(function.name(), "MultiplierFunction") == 0) {
    multiplyNumber(function.child("scale"), factor);
    return;
  }
  pugi::xml_node parent = function.parent();
  pugi::xml_node multiplier = parent.insert_child_before("MultiplierFunction", function);
  if (const pugi::xml_attribute name = function.attribute("name")) {
    multiplier.append_attribute("name") = name.value();
    function.remove_attribute("name");
  }
  multiplier.append_child("function").append_move(function);
  setText(multiplier.append_child("scale"), fullPrecision(&factor, 1));
}

namespace {

bool hasKnots(const OsimFunction& f) { return f.type != "Constant" && f.type != "LinearFunction"; }

}  // namespace

/// Maps a MovingPathPoint's three location functions. Mapped axis k mixes the input axes
/// j with A_kj = s R_kj != 0, so it is sampled on the union of their knots (all three
/// under a general rotation; its own alone under a scale, which so stays exact), mapped
/// there and written back on those knots. A Constant stays one when no varying axis is
/// mixed into it.
void mapMovingPoint(pugi::xml_node point, const OsimPathPoint& parsed,
                    const std::function<Eigen::Vector3d(const Eigen::Vector3d&)>& map, const Eigen::Matrix3d& A,
                    const std::string& what, std::vector<std::string>& notes) {
  for (const OsimFunction& f : parsed.moving) {
    if (f.type == "LinearFunction") {
      throw InvalidArgumentError(fmt::format("{}: a LinearFunction location cannot be mapped on knots; give it as a "
                                             "SimmSpline",
                                             what));
    }
  }
  const char* holders[] = {"x_location", "y_location", "z_location"};
  for (int k = 0; k < 3; ++k) {
    const OsimFunction& f = parsed.moving[k];
    std::vector<double> knots;
    for (int j = 0; j < 3; ++j) {
      const OsimFunction& input = parsed.moving[j];
      if (hasKnots(input) && (j == k || A(k, j) != 0.0)) knots.insert(knots.end(), input.x.begin(), input.x.end());
    }
    std::sort(knots.begin(), knots.end());
    knots.erase(std::unique(knots.begin(), knots.end()), knots.end());
    const bool constant = knots.empty();
    if (constant) knots.push_back(0.0);  // only constants mixed in: one sample maps them
    std::vector<double> values;
    for (double q : knots) {
      const Eigen::Vector3d p = map({parsed.moving[0](q), parsed.moving[1](q), parsed.moving[2](q)});
      values.push_back(p[k] / f.multiplier);  // a MultiplierFunction keeps its scale
    }
    pugi::xml_node function = functionElement(point.child(holders[k]));
    if (constant && !hasKnots(f)) {
      setText(function.child("value"), fullPrecision(values.data(), 1));
      continue;
    }
    if (!hasKnots(f)) {
      // The fit rotates a varying axis into this constant one: it becomes a spline.
      pugi::xml_node holder = function.parent();
      pugi::xml_node spline = holder.insert_child_before("SimmSpline", function);
      spline.append_attribute("name") = function.attribute("name").value();
      spline.append_child("x");
      spline.append_child("y");
      holder.remove_child(function);
      function = spline;
      notes.push_back(fmt::format("{}: the {} Constant became a SimmSpline, as the fit rotates a varying axis into it",
                                  what, holders[k]));
    }
    setText(function.child("x"), fullPrecision(knots.data(), knots.size()));
    setText(function.child("y"), fullPrecision(values.data(), values.size()));
  }
}


std::string documentText(const pugi::xml_document& document) {
  std::ostringstream out;
  document.save(out, "", pugi::format_raw, pugi::encoding_utf8);
  return out.str();
}

}  // namespace osteoscale::osim_detail
