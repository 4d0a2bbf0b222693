#pragma once
/// @file surface_report.h
/// A surface refinement (registration.h) in a fit's outputs: the lines `fit` prints (the
/// `surface` object of its JSON is written by the library's report module).

#include "osteoscale/registration/registration.h"

#include <string>

namespace osteoscale {

/// The lines `fit` prints about a refinement: the distances before and after, the
/// iterations, both handedness candidates, and the inconsistent landmarks with what to do.
std::string formatSurfaceRefinement(const SurfaceRefinement& refinement);

}  // namespace osteoscale
