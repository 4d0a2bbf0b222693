#pragma once
/// @file model_report.h
/// The models of the specimen -> subject map (models.h) in a fit's outputs: its JSON,
/// read back by `scale`, `mesh transform` and `landmarks transform`, and its text.

#include "osteoscale/models/models.h"

#include <string>

namespace osteoscale {

/// The table `fit` prints: each model's leave-one-out median and max, and the choice.
std::string formatModelSelection(const ModelSelection& selection);

}  // namespace osteoscale
