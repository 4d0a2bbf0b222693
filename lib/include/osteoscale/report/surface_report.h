#pragma once
/// @file surface_report.h
/// A surface refinement (registration.h) in a fit's outputs: the `surface` object of its
/// JSON, and the lines `fit` prints.

#include "osteoscale/registration/registration.h"

#include <nlohmann/json.hpp>

#include <string>

namespace osteoscale {

/// {mean, rms, p95, max} of a distance, as the fit JSON's `surface` entries give it.
nlohmann::json surfaceDistanceJson(const SurfaceDistance& distance);

/// Adds the refinement to a fit's JSON (fitToJson() of refinement.fit): `surface`
/// {before, after: {mean, rms, p95, max}, iterations, converged, inlier_fraction,
/// proper_mean, mirror_mean (Allow mode), landmark_fit: {scale, rms}}, and to every entry
/// of `landmarks` its `surface_discrepancy` (mm) and `inconsistent`.
void addSurfaceRefinement(nlohmann::json& fit_json, const SurfaceRefinement& refinement);

/// The lines `fit` prints about a refinement: the distances before and after, the
/// iterations, both handedness candidates, and the inconsistent landmarks with what to do.
std::string formatSurfaceRefinement(const SurfaceRefinement& refinement);

}  // namespace osteoscale
