#include "commands.h"
#include "fit_options.h"

#include "osteoscale/core/atomic_file.h"
#include "osteoscale/core/error.h"
#include "osteoscale/pipeline/fit_bone.h"
#include "osteoscale/landmarks/landmarks.h"
#include "osteoscale/meshio/mesh_io.h"
#include "osteoscale/models/models.h"
#include "osteoscale/registration/registration.h"
#include "osteoscale/report/report.h"

#include <iostream>
#include <memory>
#include <optional>
#include <utility>

namespace osteoscale::cli {

namespace {

struct FitCommand {
  std::string source;
  std::string target;
  std::string json;
  FitArguments fit;
  std::string source_mesh;
  std::string target_mesh;
  std::string refine;  // "" or "surface"
  SurfaceRefinementOptions refinement;
  double fle = 0.0;  // 0: measured by leave-one-out
  std::string model = "similarity";

  void run() const {
    checkOutputsAreNotInputs({json}, {source, target, source_mesh, target_mesh});
    BoneFitRequest request;
    request.fit = fit.toOptions();
    request.model = model == "auto" ? std::nullopt : std::optional(parseModelKind(model));
    if (fle > 0.0) request.fle = fle;
    request.refine_surface = !refine.empty();
    request.refinement = refinement;
    request.provenance = {source, target};
    const LandmarkPairs pairs = loadLandmarkPairs(source, target, fit);
    std::optional<TriangleMesh> specimen, subject;
    if (!source_mesh.empty() && !target_mesh.empty()) {
      auto [source_surface, target_surface] =
          readMeshPair(source_mesh, fit.sourceUnit(), target_mesh, fit.targetUnit());
      specimen = std::move(source_surface);
      subject = std::move(target_surface);
    } else if (!source_mesh.empty() || !target_mesh.empty()) {
      // One mesh of two: read, so that fitAndFormatBone() can say what is missing.
      (source_mesh.empty() ? subject : specimen) =
          source_mesh.empty() ? readMesh(target_mesh, fit.targetUnit()) : readMesh(source_mesh, fit.sourceUnit());
    }
    for (const auto* mesh : {&specimen, &subject}) {
      if (*mesh) printWarnings((*mesh)->warnings);
    }
    request.source_mesh = specimen ? &*specimen : nullptr;
    request.target_mesh = subject ? &*subject : nullptr;
    const FormattedBoneFit outcome = fitAndFormatBone(pairs, request, !json.empty());
    if (!json.empty()) writeFileAtomically(json, outcome.json);
    std::cout << outcome.text;
    // The fit's own warnings open the list and are in its text already; those of the
    // refinement, the model and the leave-one-out follow it.
    const std::vector<Warning> all = boneFitWarnings(outcome.bone);
    for (std::size_t k = outcome.bone.fit.warnings.size(); k < all.size(); ++k) {
      std::cout << "warning: " << all[k].message << "\n";
    }
    if (!json.empty()) std::cout << "wrote " << json << "\n";
  }
};

}  // namespace

Action addFitCommand(CLI::App& app) {
  auto command = std::make_shared<FitCommand>();
  CLI::App* sub = app.add_subcommand("fit", "Fit y = s R x + v from SOURCE (specimen) to TARGET (subject) landmarks");
  sub->add_option("SOURCE", command->source, "Source (specimen) landmark file: .csv, .mrk.json, .fcsv or .pp")
      ->required()
      ->check(CLI::ExistingFile);
  sub->add_option("TARGET", command->target, "Target (subject) landmark file")->required()->check(CLI::ExistingFile);
  addFitOptions(*sub, command->fit);
  sub->add_option("--json", command->json, "Write the fit as JSON to this file (atomically)");
  sub->add_option("--fle", command->fle,
                  "RMS landmark picking error, mm, for the predicted errors of `scale`; default: measured by "
                  "leave-one-out")
      ->check(finiteNumber(0.0, false));
  sub->add_option("--model", command->model,
                  "The map: similarity (default), affine, tps, tps-surface (with --refine surface), or auto: the "
                  "model leave-one-out finds best, a simpler one unless the gain is clear (docs/models.md)")
      ->check(CLI::IsMember({"similarity", "affine", "tps", "tps-surface", "auto"}));
  sub->add_option("--refine", command->refine, "Refine the landmark fit by the bone surfaces: surface")
      ->check(CLI::IsMember({"surface"}));
  sub->add_option("--source-mesh", command->source_mesh, "Specimen mesh, in the source landmarks' frame and unit")
      ->check(CLI::ExistingFile);
  sub->add_option("--target-mesh", command->target_mesh, "Subject mesh, in the target landmarks' frame and unit")
      ->check(CLI::ExistingFile);
  sub->add_option("--trim", command->refinement.trim, "Fraction of closest-point pairs kept, the nearest (default 0.9)")
      ->check(finiteNumber(0.0, false));
  sub->add_option("--landmark-weight", command->refinement.landmark_weight,
                  "The landmarks' share of the refinement's objective (default 0.001)")
      ->check(finiteNumber(0.0));
  return [sub, command]() {
    if (sub->parsed()) command->run();
  };
}

}  // namespace osteoscale::cli
