#pragma once
// Shared by the .osim readers and writers: messages that name the file and line,
// numbers from element text, OpenSim's functions, and rewriting an element's text.

#include "osteoscale/opensim/opensim.h"

#include <pugixml.hpp>

#include <functional>
#include <string>
#include <string_view>
#include <vector>

namespace osteoscale::osim_detail {

/// What every message needs: the file, and the text to turn offsets into lines.
class Reader {
 public:
  Reader(std::string_view text, const std::string& origin) : text_(text), origin_(origin) {}

  std::size_t lineOf(const pugi::xml_node& node) const;
  [[noreturn]] void fail(const pugi::xml_node& node, const std::string& message) const;
  const std::string& origin() const { return origin_; }

  /// The whitespace-separated finite numbers of @p element's text.
  std::vector<double> numbers(const pugi::xml_node& element, const std::string& what) const;
  /// A child holding exactly @p count numbers.
  std::vector<double> numbersOf(const pugi::xml_node& parent, const char* child, std::size_t count,
                                const std::string& what) const;
  Eigen::Vector3d vector3(const pugi::xml_node& parent, const char* child, const std::string& what) const;
  /// A child holding one number, or @p fallback when there is no such child.
  double numberOr(const pugi::xml_node& parent, const char* child, double fallback, const std::string& what) const;

 private:
  std::string_view text_;
  const std::string& origin_;
};

/// The last component of a component path ("/bodyset/tibia_r" -> "tibia_r").
std::string lastComponent(std::string_view path);

/// The first element child of @p node (comments and text skipped), or a null node.
pugi::xml_node firstElement(const pugi::xml_node& node);

/// True for the element names of the functions OpenSim's paths and joints use here.
bool isFunctionElement(std::string_view name);

/// The function whose element is @p function (a MultiplierFunction is unwrapped into
/// OsimFunction::multiplier). @throws ParseError for an unsupported type or bad knots
OsimFunction parseFunctionElement(const Reader& reader, pugi::xml_node function, const std::string& what);

/// The function held by @p holder, its first element child.
OsimFunction parseFunction(const Reader& reader, const pugi::xml_node& holder, const std::string& what);

/// The model's forces that have a GeometryPath, in file order: the parsed model's muscles.
std::vector<pugi::xml_node> pathForces(const pugi::xml_node& model);

/// A path force's points, in path order: the parsed muscle's points.
std::vector<pugi::xml_node> pathPointElements(const pugi::xml_node& force);

/// The joints, as readMechanics() lists them: 4.x's JointSet, then each 3.x body's <Joint>.
std::vector<pugi::xml_node> jointElements(const pugi::xml_node& model);

/// A TransformAxis's function element: 3.x holds it inside <function>, 4.x directly (as
/// <LinearFunction name="function">). Null when the axis has none.
pugi::xml_node transformAxisFunction(const pugi::xml_node& axis);

/// Doubles as OpenSim writes them, to full precision (%.17g round-trips a double).
std::string fullPrecision(const double* values, std::size_t count);

/// Replaces @p element's text, keeping its attributes and any comment inside it.
void setText(pugi::xml_node element, const std::string& text);

/// The innermost function element of a holder (through a MultiplierFunction).
pugi::xml_node functionElement(const pugi::xml_node& holder);

/// Multiplies the one number @p element holds, written back to full precision.
void multiplyNumber(pugi::xml_node element, double factor);

/// Multiplies the function element @p function by @p factor: a MultiplierFunction's scale
/// is multiplied; any other function is wrapped in one, as OpenSim's Scale Tool writes it.
void multiplyFunction(pugi::xml_node function, double factor);

/// Maps a MovingPathPoint's three location functions through @p map, whose linear part
/// is @p A (it says which input axes each output axis mixes). Mapped axis k is sampled on
/// the union of the knots of the axes it mixes, mapped there and written back on those
/// knots (docs/opensim.md, "Moving points"); a Constant stays one while only constants
/// are mixed into it. @throws InvalidArgumentError for a LinearFunction axis
void mapMovingPoint(pugi::xml_node point, const OsimPathPoint& parsed,
                    const std::function<Eigen::Vector3d(const Eigen::Vector3d&)>& map, const Eigen::Matrix3d& A,
                    const std::string& what, std::vector<std::string>& notes);

/// The element tree's text as pugixml writes it back (raw, UTF-8).
std::string documentText(const pugi::xml_document& document);

}  // namespace osteoscale::osim_detail
