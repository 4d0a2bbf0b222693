// Study reports: Markdown and a self-contained HTML page with the same tables.

#include "osteoscale/report/crossval_report.h"
#include "osteoscale/report/study_report.h"

#include "viewer_html.h"
#include "table_cell.h"

#include "osteoscale/core/atomic_file.h"

#include <fmt/format.h>

#include <cmath>
#include <functional>

namespace osteoscale {

namespace {

using report_detail::tableCell;

/// A table as rows of cells; the writers below render it as Markdown or HTML.
struct Table {
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
  std::vector<bool> emphasised;  ///< per row
};

/// The median map error at the bone's attachments, what measured it, and under a
/// refinement what it was before.
std::string attachmentErrorCell(const BoneReport& bone) {
  if (!std::isfinite(bone.attachment_error)) return "–";
  if (bone.attachment_error_before_refinement) {
    return fmt::format("{:.2f} → {:.2f} refined ({})", *bone.attachment_error_before_refinement, bone.attachment_error,
                       bone.attachment_error_source);
  }
  return fmt::format("{:.2f} ({})", bone.attachment_error, bone.attachment_error_source);
}

Table fitTable(const StudyReport& report) {
  Table t;
  t.header = {"bone", "landmarks", "mode", "reflection", "s", "det R", "eq. 24", "handedness", "RMS (mm)",
              "surface mean (mm)", "map error at attachments (mm)", "helical angle (deg)", "model"};
  for (const BoneReport& bone : report.bones) {
    const FitResult& f = bone.fit;
    std::string handed = "–";
    if (f.handedness) {
      handed = fmt::format("{} (proper {:.2f} mm, mirror {:.2f} mm)", f.handedness->mirror_chosen ? "mirror" : "proper",
                           f.handedness->proper_rms, f.handedness->mirror_rms);
    }
    t.rows.push_back({bone.body, std::to_string(f.usedLandmarks()), std::string(fitModeName(f.options.mode)),
                      std::string(reflectionModeName(f.options.reflection)), fmt::format("{:.4f}", f.transform.scale),
                      fmt::format("{:+.0f}", f.transform.determinant()), f.reflection_corrected ? "applied" : "–", handed,
                      tableCell(f.rms, 2),
                      bone.surface_mean ? fmt::format("{:.2f} → {:.2f} refined", bone.surface_mean->first,
                                                      bone.surface_mean->second)
                                        : std::string("–"),
                      attachmentErrorCell(bone), tableCell(f.helical_angles_deg.norm(), 1),
                      bone.models ? std::string(modelKindName(bone.models->choice().kind)) +
                                        (bone.models->automatic ? " (auto)" : "")
                                  : std::string("similarity")});
    t.emphasised.push_back(false);
  }
  return t;
}

Table modelTable(const ModelSelection& selection) {
  Table t;
  t.header = {"model", "leave-one-out median (mm)", "mean (mm)", "max (mm)", "map error over the surface (mm)",
              "chosen"};
  for (const ModelCandidate& c : selection.candidates) {
    if (!c.available) {
      t.rows.push_back({std::string(modelKindName(c.kind)), "not available: " + c.reason, "", "", "", ""});
    } else {
      t.rows.push_back({std::string(modelKindName(c.kind)), tableCell(c.loo_median, 2), tableCell(c.loo_mean, 2),
                        tableCell(c.loo_max, 2), tableCell(c.surface_map_error, 2), c.chosen ? "chosen" : ""});
    }
    t.emphasised.push_back(c.chosen);
  }
  return t;
}

Table residualTable(const BoneReport& bone) {
  Table t;
  t.header = {"landmark", "weight", "dx (mm)", "dy (mm)", "dz (mm)", "distance (mm)"};
  for (Eigen::Index i = 0; i < bone.fit.landmarkCount(); ++i) {
    const LandmarkResidual r = bone.fit.landmark(i);
    t.rows.push_back({r.name, fmt::format("{:g}", r.weight), tableCell(r.residual.x(), 2), tableCell(r.residual.y(), 2),
                      tableCell(r.residual.z(), 2), tableCell(r.distance, 2)});
    t.emphasised.push_back(false);
  }
  return t;
}

Table crossvalTable(const CrossValidationResult& cv) {
  Table t;
  t.header = {"Point excluded/predicted", "x", "y", "z", "distance (mm)", "predicted TRE (mm)", "predicted error (mm)"};
  int index = 1;
  for (const CrossValidationFold& f : cv.folds) {
    const std::string label = fmt::format("{} {}{}", index++, f.name, f.flagged ? " (flagged)" : "");
    if (f.degenerate) {
      t.rows.push_back({label, "degenerate", "", "", "", "", ""});
    } else {
      t.rows.push_back({label, tableCell(f.relative_difference.x(), 3), tableCell(f.relative_difference.y(), 3),
                        tableCell(f.relative_difference.z(), 3), tableCell(f.distance, 2), tableCell(f.predicted_tre, 2),
                        tableCell(f.predicted_error, 2)});
    }
    t.emphasised.push_back(f.flagged);
  }
  const CrossValidationSummary& s = cv.summary;
  const auto row = [&](const char* name, double FoldStatistics::*field) {
    t.rows.push_back({name, tableCell(s.relative_difference[0].*field, 3), tableCell(s.relative_difference[1].*field, 3),
                      tableCell(s.relative_difference[2].*field, 3), tableCell(s.distance.*field, 2), tableCell(s.predicted_tre.*field, 2),
                      tableCell(s.predicted_error.*field, 2)});
    t.emphasised.push_back(false);
  };
  row("Mean", &FoldStatistics::mean);
  row("Median", &FoldStatistics::median);
  row("Max", &FoldStatistics::max);
  row("RMS", &FoldStatistics::rms);
  return t;
}

Table atlasTable(const ScaledAtlas& atlas) {
  Table t;
  t.header = {"muscle", "point", "bone", "subject x (mm)", "subject y (mm)", "subject z (mm)", "map error (mm)",
              "measured by", "predicted error (mm)"};
  for (const ScaledMuscle& m : atlas.muscles) {
    for (const ScaledPoint& p : m.points) {
      if (!p.mapped) continue;
      t.rows.push_back({m.subject_name, p.role, p.subject_body, tableCell(p.subject.x(), 2), tableCell(p.subject.y(), 2),
                        tableCell(p.subject.z(), 2), tableCell(p.map_error, 2),
                        p.map_error_source + (p.error_extrapolated ? " (extrapolated)" : ""), tableCell(p.predicted_error, 2)});
      t.emphasised.push_back(false);
    }
  }
  return t;
}

std::string markdownTable(const Table& t) {
  std::string out = "|";
  for (const std::string& h : t.header) out += " " + h + " |";
  out += "\n|";
  for (std::size_t i = 0; i < t.header.size(); ++i) out += i == 0 ? "---|" : "---:|";
  out += "\n";
  for (std::size_t r = 0; r < t.rows.size(); ++r) {
    out += "|";
    for (std::size_t c = 0; c < t.rows[r].size(); ++c) {
      out += t.emphasised[r] && c == 0 ? fmt::format(" **{}** |", t.rows[r][c]) : " " + t.rows[r][c] + " |";
    }
    out += "\n";
  }
  return out;
}

std::string htmlTable(const Table& t) {
  std::string out = "<table>\n<tr>";
  for (const std::string& h : t.header) out += "<th>" + escapeHtml(h) + "</th>";
  out += "</tr>\n";
  for (std::size_t r = 0; r < t.rows.size(); ++r) {
    out += t.emphasised[r] ? "<tr class=\"flagged\">" : "<tr>";
    for (const std::string& c : t.rows[r]) out += "<td>" + escapeHtml(c) + "</td>";
    out += "</tr>\n";
  }
  return out + "</table>\n";
}

/// report.html's stylesheet: tables, the warnings' severity badges, figures and the 3D view.
constexpr const char* kReportStyle =
    "body { font-family: sans-serif; max-width: 1200px; margin: 2em auto; color: #222; }\n"
    "table { border-collapse: collapse; margin: 1em 0; font-size: 0.9em; }\n"
    "th, td { border: 1px solid #bbb; padding: 0.25em 0.6em; text-align: right; }\n"
    "th:first-child, td:first-child { text-align: left; }\n"
    "tr.flagged td { background: #fbdcdc; font-weight: bold; }\n"
    "ul.warnings { list-style: none; padding-left: 0.5em; }\n"
    "ul.warnings li { margin: 0.35em 0; }\n"
    ".severity { display: inline-block; min-width: 4.5em; text-align: center; border-radius: 3px; padding: 0 0.3em; "
    "font-size: 0.85em; font-weight: bold; color: #fff; }\n"
    "li.high .severity { background: #b3261e; }\n"
    "li.medium .severity { background: #b86e00; }\n"
    "li.low .severity { background: #777; }\n"
    "img { max-width: 100%; border: 1px solid #ddd; }\n"
    "figcaption { font-style: italic; color: #555; }\n"
    ".viewer [data-viewer] { position: relative; border: 1px solid #ddd; min-height: 120px; }\n"
    ".viewer-controls { padding: 0.3em 0.5em; font-size: 0.9em; display: flex; flex-wrap: wrap; gap: 1em; }\n"
    ".viewer-swatch { display: inline-block; width: 0.8em; height: 0.8em; border-radius: 50%; margin-left: 0.6em; }\n"
    ".viewer-tooltip { position: absolute; right: 0.5em; bottom: 0.5em; background: rgba(255,255,255,0.9); "
    "padding: 0.2em 0.5em; font-size: 0.9em; }\n";

/// Walks the report once; the Markdown and HTML writers supply how each piece looks.
struct Writer {
  std::function<void(int, const std::string&)> heading;
  std::function<void(const std::string&)> paragraph;
  std::function<void(const Table&)> table;
  std::function<void(const std::string&, const std::filesystem::path&)> image;
  std::function<void(const std::vector<std::string>&)> list;
  /// Warnings, each with its severity and code (docs/warnings.md).
  std::function<void(const std::vector<Warning>&)> warnings;
  /// What was done as asked, and the warnings that change no result: after the warnings,
  /// folded away in HTML, one heading in Markdown.
  std::function<void(const std::vector<std::string>&, const std::vector<Warning>&)> notes;
  std::function<void(const BoneReport&)> viewer;  ///< the bone's interactive 3D view, when it has one
};

/// A bone's model: which one maps its attachments, and every model's leave-one-out.
void walkModel(const BoneReport& bone, const Writer& w) {
  const PointModel& chosen = bone.models->choice().model;
  w.heading(3, "Model");
  w.paragraph(fmt::format(
      "The attachments are mapped with the {} model. Each model's leave-one-out distances below; {}.{} "
      "(docs/models.md)",
      modelKindName(chosen.kind), bone.models->rule,
      chosen.kind == ModelKind::Tps || chosen.kind == ModelKind::TpsSurface
          ? fmt::format(" Its thin-plate spline has {} centres and lambda {:.4g} mm, chosen by leave-one-out.",
                        chosen.centres.cols(), chosen.lambda)
          : std::string()));
  w.table(modelTable(*bone.models));
}

/// A bone's leave-one-out table, as Challis's Table 1, or why it has none.
void walkCrossValidation(const BoneReport& bone, const Writer& w) {
  w.heading(3, "Leave-one-out cross-validation");
  if (bone.crossval) {
    w.paragraph("Each landmark left out in turn and predicted from a fit to the others, laid out like Challis "
                "(1995) Table 1: x, y, z are the absolute relative differences |(y − ŷ)/y|, which depend on where "
                "the coordinate origin is; the distance does not. The predicted TRE (Fitzpatrick et al. 1998) is "
                "what the remaining landmarks' own residual leads one to expect, and is optimistic on real bones. "
                "The predicted error is what the fold's distance should be, RMS: FLE × √(1 + (TRE/FLE)²), with the "
                "FLE measured from the other folds' distances. It covers mis-picks and shape differences as they "
                "show at the landmarks; it does not cover a shape difference that no landmark samples. It is the "
                "landmarks' own: a mapped attachment was never picked, and carries the error of the map at it "
                "instead (the scaled atlas's map error; docs/math.md, \"The error of the map at a mapped point\").");
    if (bone.models && bone.models->choice().kind != ModelKind::Similarity) {
      w.paragraph(fmt::format("These folds are the {} model's, each fitted without its landmark. Its predicted TRE is "
                              "the part of the predicted error that the model's own noise accounts for "
                              "(docs/models.md, \"Predicted error\").",
                              modelKindName(bone.models->choice().kind)));
    }
    w.table(crossvalTable(*bone.crossval));
  } else {
    w.paragraph(bone.crossval_note);
  }
}

void walkBone(const BoneReport& bone, const Writer& w) {
  w.heading(2, "Bone " + bone.body);
  w.paragraph(fmt::format("Specimen landmarks `{}`, subject landmarks `{}`.", bone.provenance.source_file,
                          bone.provenance.target_file));
  for (const auto& [caption, path] : bone.images) w.image(caption, path);
  if (bone.viewer) w.viewer(bone);
  w.heading(3, bone.models && bone.models->choice().kind != ModelKind::Similarity ? "Residuals after the similarity fit"
                                                                                  : "Residuals after the fit");
  w.table(residualTable(bone));
  if (bone.models) walkModel(bone, w);
  walkCrossValidation(bone, w);
}

void walkAtlas(const ScaledAtlas& atlas, const Writer& w) {
  w.heading(2, "Scaled atlas");
  std::size_t mapped = 0, total = 0;
  for (const ScaledMuscle& m : atlas.muscles) {
    for (const ScaledPoint& p : m.points) {
      ++total;
      if (p.mapped) ++mapped;
    }
  }
  w.paragraph(fmt::format("{} muscles, {} of {} points mapped (the others lie on bones this study does not fit). "
                          "Coordinates in each subject bone's frame. The map error is the error of the bone's map "
                          "at the point, RMS: measured by the two surfaces when both meshes are given, else bounded "
                          "by the landmarks; extrapolated beyond two neighbourhoods (10 mm or more) from the specimen's surface. The "
                          "predicted error adds the study's attachment_sd, the anatomical spread of attachments, in "
                          "quadrature (docs/math.md).",
                          atlas.muscles.size(), mapped, total));
  w.table(atlasTable(atlas));
}

void walk(const StudyReport& report, const Writer& w) {
  w.heading(1, report.name);
  if (!report.description.empty()) w.paragraph(report.description);
  w.paragraph(fmt::format("Study file `{}`. All lengths in mm. Each muscle point is mapped with the least-squares "
                          "similarity fit (Challis 1995) of the bone it lies on, or with the model its bone's fit "
                          "names (affine, thin-plate spline).",
                          report.study_file));
  // The ones a user can act on first; those that change no result (a display mesh's
  // defects) with the notes.
  std::vector<Warning> actionable, minor;
  for (const Warning& warning : bySeverity(report.warnings)) {
    (warning.severity == Severity::Low ? minor : actionable).push_back(warning);
  }
  w.heading(2, "Warnings");
  if (actionable.empty()) {
    w.list({"none"});
  } else {
    w.warnings(actionable);
  }
  if (!report.notes.empty() || !minor.empty()) w.notes(report.notes, minor);
  w.heading(2, "Fits");
  w.table(fitTable(report));
  for (const BoneReport& bone : report.bones) walkBone(bone, w);
  if (report.atlas != nullptr) walkAtlas(*report.atlas, w);
  if (!report.timings.empty()) {
    Table t;
    t.header = {"stage", "seconds"};
    for (const auto& [stage, seconds] : report.timings) {
      t.rows.push_back({stage, fmt::format("{:.3f}", seconds)});
      t.emphasised.push_back(false);
    }
    w.heading(2, "Timings");
    w.table(t);
  }
  if (!report.provenance.empty()) {
    w.heading(2, "Provenance");
    w.paragraph(report.provenance);
  }
}

}  // namespace

std::string escapeHtml(const std::string& text) {
  std::string out;
  for (char c : text) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      default: out += c;
    }
  }
  return out;
}

std::string formatStudyMarkdown(const StudyReport& report) {
  std::string out;
  Writer w;
  w.heading = [&](int level, const std::string& text) { out += std::string(static_cast<std::size_t>(level), '#') + " " + text + "\n\n"; };
  w.paragraph = [&](const std::string& text) { out += text + "\n\n"; };
  w.table = [&](const Table& t) { out += markdownTable(t) + "\n"; };
  w.image = [&](const std::string& caption, const std::filesystem::path& path) {
    out += fmt::format("![{}]({})\n\n*{}*\n\n", caption, path.generic_string(), caption);
  };
  w.list = [&](const std::vector<std::string>& items) {
    for (const std::string& item : items) out += "- " + item + "\n";
    out += "\n";
  };
  w.warnings = [&](const std::vector<Warning>& items) {
    for (const Warning& item : items) {
      out += fmt::format("- **{}** `{}`: {}\n", severityName(item.severity), item.code, item.message);
    }
    out += "\n";
  };
  w.notes = [&](const std::vector<std::string>& items, const std::vector<Warning>& minor) {
    w.heading(2, fmt::format("Notes ({})", items.size() + minor.size()));
    if (!items.empty()) w.list(items);
    if (!minor.empty()) w.warnings(minor);
  };
  w.viewer = [&](const BoneReport& bone) {
    out += fmt::format("*{}: an interactive 3D view is in report.html.*\n\n", bone.viewer->title);
  };
  walk(report, w);
  return out;
}

std::string formatStudyHtml(const StudyReport& report, const std::filesystem::path& folder) {
  std::string body;
  Writer w;
  w.heading = [&](int level, const std::string& text) { body += fmt::format("<h{0}>{1}</h{0}>\n", level, escapeHtml(text)); };
  w.paragraph = [&](const std::string& text) { body += "<p>" + escapeHtml(text) + "</p>\n"; };
  w.table = [&](const Table& t) { body += htmlTable(t); };
  w.image = [&](const std::string& caption, const std::filesystem::path& path) {
    body += fmt::format("<figure><img alt=\"{0}\" src=\"data:image/png;base64,{1}\"><figcaption>{0}</figcaption></figure>\n",
                        escapeHtml(caption), report_detail::base64(readFile(folder / path)));
  };
  bool viewers = false;
  w.viewer = [&](const BoneReport& bone) {
    body += report_detail::viewerContainer(*bone.viewer, escapeHtml(bone.viewer->title + ": interactive 3D view"));
    viewers = true;
  };
  w.list = [&](const std::vector<std::string>& items) {
    body += "<ul>\n";
    for (const std::string& item : items) body += "<li>" + escapeHtml(item) + "</li>\n";
    body += "</ul>\n";
  };
  w.warnings = [&](const std::vector<Warning>& items) {
    body += "<ul class=\"warnings\">\n";
    for (const Warning& item : items) {
      const std::string_view severity = severityName(item.severity);
      body += fmt::format("<li class=\"{0}\"><span class=\"severity\">{0}</span> <code>{1}</code> {2}</li>\n",
                          severity, escapeHtml(item.code), escapeHtml(item.message));
    }
    body += "</ul>\n";
  };
  w.notes = [&](const std::vector<std::string>& items, const std::vector<Warning>& minor) {
    body += fmt::format("<details class=\"notes\"><summary>Notes ({}): what was done as the study asks{}</summary>\n",
                        items.size() + minor.size(), minor.empty() ? "" : ", and what changes no result");
    if (!items.empty()) w.list(items);
    if (!minor.empty()) w.warnings(minor);
    body += "</details>\n";
  };
  walk(report, w);
  // One copy of the viewer script for all the bones' views, after them.
  if (viewers) body += "<script>\n" + report_detail::viewerScript() + "\n</script>\n";
  return fmt::format(
      "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>{}</title>\n<style>\n{}"
      "</style>\n</head>\n<body>\n{}</body>\n</html>\n",
      escapeHtml(report.name), kReportStyle, body);
}

}  // namespace osteoscale
