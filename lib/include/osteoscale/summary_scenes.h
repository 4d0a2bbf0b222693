#pragma once
/// @file summary_scenes.h
/// The scenes of osteoscale's summary images, built from results; render.h draws them.

#include "osteoscale/landmark_rules.h"
#include "osteoscale/render.h"

#include <string>

namespace osteoscale {

/// Views along the anatomical axes of @p frame: anterior, lateral and posterior, superior up.
std::vector<ViewSpec> anatomicalViews(const AnatomicalFrame& frame);

/// A bone mesh with its landmarks as labelled spheres, for checking where they lie.
/// @param superior_range  the part of the bone to frame, as fractions of its extent
///                        along the superior axis (0, 1 for the whole bone)
Scene landmarkScene(const TriangleMesh& mesh, const LandmarkSet& landmarks, const AnatomicalFrame& frame,
                    const std::string& title, double superior_low = 0.0, double superior_high = 1.0);

}  // namespace osteoscale
