// A model whose fitted bodies follow their bone fits (fitted_model.h; docs/opensim.md,
// "Body frames on the subject").

#include "osteoscale/opensim/fitted_model.h"

#include "osim_xml.h"
#include "osteoscale/core/error.h"

#include <Eigen/SVD>
#include <fmt/format.h>
#include <fmt/ranges.h>
#include <pugixml.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>

namespace osteoscale {

namespace {

using osim_detail::setText;

const double kMmPerMetre = millimetresPer(LengthUnit::Metre);

/// mm: how far a subject's joint centre may lie from where the generic model puts it
/// relative to each of the two bones, beyond what the fits' own errors explain
/// (docs/opensim.md, "Joints between fitted bones").
constexpr double kJointPlacementMm = 5.0;

/// OpenSim's left-right reflection: its bodies' z points to the right on both sides, so a
/// right body's location (x, y, z) is the left body's (x, y, -z).
Eigen::Matrix3d leftRightReflection() { return Eigen::Vector3d(1.0, 1.0, -1.0).asDiagonal(); }

/// The map's Jacobian at the atlas body's origin: exact for a similarity or an affine
/// map; for a spline by central differences over 1 mm, on which a bone's spline is
/// smooth (its curvature varies over tens of mm), so the O(h^2) error is far below 1e-6.
Eigen::Matrix3d jacobianAtOrigin(const BoneMapping& mapping) {
  if (mapping.model.kind == ModelKind::Similarity || mapping.model.kind == ModelKind::Affine) {
    return mapping.linearPart();
  }
  constexpr double kStep = 1.0;  // mm
  Eigen::Matrix3d jacobian;
  for (int k = 0; k < 3; ++k) {
    const Eigen::Vector3d step = kStep * Eigen::Vector3d::Unit(k);
    jacobian.col(k) = (mapping.apply(step) - mapping.apply(-step)) / (2.0 * kStep);
  }
  return jacobian;
}

/// The fitted bodies' frames and their Scale Tool scalings.
ModelScalingOptions bodyScalings(const OsimModel& model, const std::map<std::string, BoneMapping>& bones,
                                 const ScaledModelOptions& options, ScaledModel& result) {
  ModelScalingOptions scaling;
  scaling.subject_mass = options.subject_mass;
  scaling.inertia = options.inertia;
  for (const auto& [body, mapping] : bones) {
    const SubjectBodyFrame frame = subjectBodyFrame(body, mapping, options.side_labels);
    if (model.body(frame.body) == nullptr) {
      throw InvalidArgumentError(
          frame.mirrored ? fmt::format("{}: body '{}' is mirrored, but the model has no counterpart body '{}' to write it "
                                       "as; give --side-labels",
                                       model.origin, body, frame.body)
                         : fmt::format("{}: no body '{}' for its fit", model.origin, body));
    }
    if (!scaling.bodies.emplace(frame.body, frame.scaling).second) {
      throw InvalidArgumentError(fmt::format("{}: body '{}' has two fits (one as the mirror of another body)",
                                             model.origin, frame.body));
    }
    if (frame.mirrored) {
      result.notes.push_back(fmt::format("body '{}' is mirrored: the subject's bone is written as '{}', whose frame "
                                         "folds in the model's left-right reflection (z -> -z); '{}' is as it was",
                                         body, frame.body, body));
    }
    result.frames.push_back(frame);
  }
  for (const auto& [body, factors] : options.scale_factors) {
    if (!scaling.bodies.emplace(body, BodyScaling::factors(factors)).second) {
      throw InvalidArgumentError(fmt::format("body '{}' has both a fit and scale factors; give it one of them", body));
    }
  }
  return scaling;
}

/// The error a fit predicts at @p x (mm): sqrt(TRE factor) x its FLE.
double predictedError(const BoneMapping& mapping, const Eigen::Vector3d& x) {
  const double fle = std::isfinite(mapping.error_fle) ? mapping.error_fle : mapping.fle;
  return std::sqrt(std::max(0.0, mapping.treFactor2(x))) * fle;
}

/// Every joint between two fitted bodies: where each side's fit puts its centre.
std::vector<JointCentreCheck> jointCentreChecks(const OsimModel& model, const std::map<std::string, BoneMapping>& bones,
                                                std::vector<Warning>& warnings) {
  std::vector<JointCentreCheck> checks;
  const OsimMechanics mechanics = readMechanics(model);
  for (const OsimJoint& joint : mechanics.joints) {
    const auto parent = bones.find(joint.parent.body), child = bones.find(joint.child.body);
    if (parent == bones.end() || child == bones.end()) continue;
    const Eigen::Vector3d in_parent =
        kMmPerMetre * (joint.parent.inBody() * joint.parentToChild(model.coordinate_defaults)).translation();
    const Eigen::Vector3d in_child = kMmPerMetre * joint.child.translation;
    JointCentreCheck check;
    check.joint = joint.name;
    check.parent_body = joint.parent.body;
    check.child_body = joint.child.body;
    check.from_parent = parent->second.apply(in_parent);
    check.from_child = child->second.apply(in_child);
    check.distance = (check.from_parent - check.from_child).norm();
    // Both fits right, the two places differ by their errors there (in quadrature), and by
    // how far the subject's joint is from where the generic model puts it relative to each
    // bone (docs/opensim.md, "Joints between fitted bones").
    const double combined = std::hypot(predictedError(parent->second, in_parent), predictedError(child->second, in_child));
    check.bound = 3.0 * combined + kJointPlacementMm;
    if (check.distance > check.bound) {
      warnings.emplace_back(WarningCode::OsimJointCentresApart, fmt::format(
          "joint '{}': the fits of '{}' and '{}' put its centre {:.1f} mm apart, beyond the {:.1f} mm their errors "
          "allow (3 x {:.1f} mm + {:.0f} mm): the two subject bones may not share one frame (scanned or segmented "
          "apart), or one of the fits is off",
          check.joint, check.parent_body, check.child_body, check.distance, check.bound, combined, kJointPlacementMm));
    }
    checks.push_back(check);
  }
  return checks;
}

pugi::xml_node bodyNode(pugi::xml_node root, const std::string& name) {
  return root.child("BodySet").child("objects").find_child_by_attribute("Body", "name", name.c_str());
}

/// A 4.x Mesh for the subject's own bone, first among the body's geometry.
void prependSubjectMesh(pugi::xml_node body, const std::string& body_name, const std::string& file) {
  if (pugi::xml_node visible = body.child("VisibleObject"); visible && visible.child("geometry_files")) {  // 3.x
    setText(visible.child("geometry_files"), file + " " + std::string(visible.child_value("geometry_files")));
    return;
  }
  pugi::xml_node attached = body.child("attached_geometry");
  if (!attached) attached = body.prepend_child("attached_geometry");
  pugi::xml_node mesh = attached.prepend_child("Mesh");
  mesh.append_attribute("name") = (body_name + "_subject").c_str();
  setText(mesh.append_child("socket_frame"), "..");
  setText(mesh.append_child("scale_factors"), "1 1 1");
  pugi::xml_node appearance = mesh.append_child("Appearance");
  setText(appearance.append_child("opacity"), "1");
  setText(appearance.append_child("color"), "1 1 1");
  setText(mesh.append_child("mesh_file"), file);
}

/// The body's own meshes replaced by @p files, already in its frame (scale factors 1).
void replaceSpecimenMeshes(pugi::xml_node body, const std::string& body_name, const std::vector<std::string>& files,
                           const std::string& origin) {
  std::vector<pugi::xml_node> meshes;
  for (pugi::xml_node mesh : body.child("attached_geometry").children("Mesh")) {
    if (body_name + "_subject" != mesh.attribute("name").value()) meshes.push_back(mesh);
  }
  for (pugi::xml_node display : body.child("VisibleObject").child("GeometrySet").child("objects").children("DisplayGeometry")) {
    meshes.push_back(display);
  }
  if (meshes.empty() && body.child("VisibleObject").child("geometry_files")) {  // 3.x list
    setText(body.child("VisibleObject").child("geometry_files"), fmt::format("{}", fmt::join(files, " ")));
    return;
  }
  if (meshes.size() != files.size()) {
    throw InvalidArgumentError(fmt::format("{}: body '{}' has {} mesh(es), but {} mapped mesh(es) were given", origin,
                                           body_name, meshes.size(), files.size()));
  }
  for (std::size_t i = 0; i < files.size(); ++i) {
    pugi::xml_node file = meshes[i].child("mesh_file") ? meshes[i].child("mesh_file") : meshes[i].child("geometry_file");
    setText(file, files[i]);
    if (pugi::xml_node factors = meshes[i].child("scale_factors")) setText(factors, "1 1 1");
  }
}

void attachGeometry(pugi::xml_node root, const ScaledModel& result, const ScaledModelOptions& options,
                    const std::string& origin) {
  for (const SubjectBodyFrame& frame : result.frames) {
    pugi::xml_node body = bodyNode(root, frame.body);
    if (const auto specimen = options.specimen_geometry.find(frame.atlas_body); specimen != options.specimen_geometry.end()) {
      replaceSpecimenMeshes(body, frame.body, specimen->second, origin);
    }
    if (const auto subject = options.subject_geometry.find(frame.atlas_body); subject != options.subject_geometry.end()) {
      prependSubjectMesh(body, frame.body, subject->second);
    }
  }
}

/// @p name with an L or R prefix swapped, as full-body models name markers (LHJC, RTH1):
/// an upper-case L or R before an upper-case letter or a digit. Empty when it has none.
std::string swappedSidePrefix(const std::string& name) {
  if (name.size() < 2 || (name[0] != 'L' && name[0] != 'R')) return {};
  const char next = name[1];
  if (!((next >= 'A' && next <= 'Z') || (next >= '0' && next <= '9'))) return {};
  return (name[0] == 'L' ? "R" : "L") + name.substr(1);
}

/// True when @p counterpart_body holds the other side's @p marker: by side tokens
/// (R.Knee.Lat and L.Knee.Lat), by an L or R prefix (LHJC and RHJC), or by place, a marker
/// within 10 mm of @p marker's location reflected (z -> -z).
bool hasCounterpartMarker(const OsimModel& model, const OsimMarker& marker, const std::string& counterpart_body,
                          const SideLabels& labels) {
  constexpr double kSameMarkerMetres = 0.010;
  const Eigen::Vector3d reflected = leftRightReflection() * marker.location;
  const std::string by_token = labels.swap(marker.name), by_prefix = swappedSidePrefix(marker.name);
  return std::any_of(model.markers.begin(), model.markers.end(), [&](const OsimMarker& m) {
    if (m.body != counterpart_body) return false;
    return (m.name == by_token && by_token != marker.name) || (!by_prefix.empty() && m.name == by_prefix) ||
           (m.location - reflected).norm() <= kSameMarkerMetres;
  });
}

/// On a mirror, the atlas body's markers that the counterpart body lacks go with the
/// subject's bone: each is moved onto the counterpart, at its reflected place carried by
/// the counterpart's scaling, with a note. (Those it has are scaled with it.)
void moveUnpairedMarkers(pugi::xml_node root, const OsimModel& model, const ScaledModelOptions& options,
                         ScaledModel& result) {
  std::vector<pugi::xml_node> nodes;
  for (pugi::xml_node marker : root.child("MarkerSet").child("objects").children("Marker")) nodes.push_back(marker);
  for (const SubjectBodyFrame& frame : result.frames) {
    if (!frame.mirrored) continue;
    for (std::size_t k = 0; k < model.markers.size() && k < nodes.size(); ++k) {
      const OsimMarker& marker = model.markers[k];
      if (marker.body != frame.atlas_body || hasCounterpartMarker(model, marker, frame.body, options.side_labels)) continue;
      pugi::xml_node node = nodes[k];
      if (pugi::xml_node socket = node.child("socket_parent_frame")) {
        const std::string path = socket.child_value();
        const std::size_t slash = path.find_last_of('/');
        setText(socket, (slash == std::string::npos ? std::string() : path.substr(0, slash + 1)) + frame.body);
      } else {
        setText(node.child("body"), frame.body);
      }
      const Eigen::Vector3d location = frame.scaling.apply(leftRightReflection() * marker.location);
      setText(node.child("location"), osim_detail::fullPrecision(location.data(), 3));
      result.notes.push_back(fmt::format("marker '{}' has no counterpart on '{}' (by side tokens, an L/R prefix or a "
                                         "reflected place within 10 mm): it is moved onto '{}' itself",
                                         marker.name, frame.body, frame.body));
    }
  }
}

}  // namespace

SubjectBodyFrame subjectBodyFrame(const std::string& atlas_body, const BoneMapping& mapping, const SideLabels& labels) {
  SubjectBodyFrame frame;
  frame.atlas_body = atlas_body;
  frame.mirrored = mapping.mirrored;
  frame.body = frame.mirrored ? labels.swap(atlas_body) : atlas_body;
  frame.similarity = mapping.model.kind == ModelKind::Similarity;
  frame.origin = mapping.apply(Eigen::Vector3d::Zero());
  // The polar decomposition J = R U from the SVD J = W S V^T: R = W V^T, U = V S V^T. On a
  // mirror det R = -1, and R M is the written body's proper rotation.
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(jacobianAtOrigin(mapping), Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Matrix3d rotation = svd.matrixU() * svd.matrixV().transpose();
  const Eigen::Matrix3d stretch = svd.matrixV() * svd.singularValues().asDiagonal() * svd.matrixV().transpose();
  const Eigen::Matrix3d reflection = frame.mirrored ? leftRightReflection() : Eigen::Matrix3d::Identity();
  frame.axes = rotation * reflection;
  if (frame.similarity) {
    // Exactly the Scale Tool with a uniform factor: x -> s x (the written body's own
    // locations on a mirror, which are the atlas body's reflected).
    frame.scale = mapping.transform.scale;
    frame.scaling = BodyScaling::factors(Eigen::Vector3d::Constant(frame.scale));
    return frame;
  }
  frame.scaling.stretch = reflection * stretch * reflection;
  // The mass and inertia follow the bone as a whole: the stretch of the map's linear part
  // (an affine map's L, a spline's affine part), not the spline's Jacobian at one point.
  const Eigen::JacobiSVD<Eigen::Matrix3d> whole(mapping.linearPart(), Eigen::ComputeFullV);
  frame.scaling.whole_body_stretch =
      reflection * whole.matrixV() * whole.singularValues().asDiagonal() * whole.matrixV().transpose() * reflection;
  frame.scaling.map = [mapping, reflection, axes = frame.axes, origin = frame.origin](const Eigen::Vector3d& y) {
    const Eigen::Vector3d subject = mapping.apply(Eigen::Vector3d(kMmPerMetre * (reflection * y)));
    return Eigen::Vector3d(axes.transpose() * (subject - origin) / kMmPerMetre);
  };
  return frame;
}

ScaledModel scaleModel(const OsimModel& model, const std::map<std::string, BoneMapping>& bones,
                       const ScaledModelOptions& options) {
  ScaledModel result;
  const ModelScalingOptions scaling = bodyScalings(model, bones, options, result);
  result.mechanics = scaleModelMechanics(model, scaling);
  result.warnings = result.mechanics.warnings;
  result.joints = jointCentreChecks(model, bones, result.warnings);
  for (const std::string& note : result.mechanics.notes) result.notes.push_back(note);
  pugi::xml_document document;
  document.load_buffer(result.mechanics.text.data(), result.mechanics.text.size(),
                       pugi::parse_full | pugi::parse_ws_pcdata);
  attachGeometry(document.child("OpenSimDocument").child("Model"), result, options, model.origin);
  moveUnpairedMarkers(document.child("OpenSimDocument").child("Model"), model, options, result);
  result.text = osim_detail::documentText(document);
  return result;
}

}  // namespace osteoscale
