// One value type for every model of the specimen -> subject map (docs/models.md): how it
// maps points, what its noise adds at a point, and its JSON.

#include "osteoscale/models/models.h"
#include "osteoscale/fit/error_prediction.h"

#include "osteoscale/core/error.h"

#include "linear_smoothers.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <thread>

namespace osteoscale {

namespace {

constexpr const char* kNames[] = {"similarity", "affine", "tps", "tps-surface"};

/// The spline's kernel part at @p x: sum_k coefficient_k |x - c_k|.
Eigen::Vector3d kernelPart(const PointModel& m, const Eigen::Vector3d& x) {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (Eigen::Index k = 0; k < m.centres.cols(); ++k) sum += m.coefficients.col(k) * (x - m.centres.col(k)).norm();
  return sum;
}

/// Maps columns [begin, end) of @p x into @p out. The spline's centres and coefficients
/// are laid out one coordinate per array, so that the loop over centres is contiguous
/// and the compiler vectorises it (the square roots included, under -fno-math-errno).
void mapRange(const PointModel& m, const Eigen::Matrix3Xd& x, Eigen::Matrix3Xd& out, Eigen::Index begin,
              Eigen::Index end) {
  const Eigen::Matrix3d linear = m.affine.leftCols<3>();
  const Eigen::Vector3d shift = m.affine.col(3);
  const Eigen::Index k_count = m.kind == ModelKind::Affine ? 0 : m.centres.cols();
  const Eigen::VectorXd cx = m.centres.row(0).head(k_count).transpose(), cy = m.centres.row(1).head(k_count).transpose(),
                        cz = m.centres.row(2).head(k_count).transpose();
  const Eigen::VectorXd ax = m.coefficients.row(0).head(k_count).transpose(),
                        ay = m.coefficients.row(1).head(k_count).transpose(),
                        az = m.coefficients.row(2).head(k_count).transpose();
  const double *px_c = cx.data(), *py_c = cy.data(), *pz_c = cz.data();
  const double *pa = ax.data(), *pb = ay.data(), *pc = az.data();
  for (Eigen::Index i = begin; i < end; ++i) {
    const double px = x(0, i), py = x(1, i), pz = x(2, i);
    double sx = 0.0, sy = 0.0, sz = 0.0;
    // A reduction the compiler may reorder into vector lanes (-fopenmp-simd: no runtime).
#pragma omp simd reduction(+ : sx, sy, sz)
    for (Eigen::Index k = 0; k < k_count; ++k) {
      const double dx = px - px_c[k], dy = py - py_c[k], dz = pz - pz_c[k];
      const double r = std::sqrt(dx * dx + dy * dy + dz * dz);
      sx += pa[k] * r;
      sy += pb[k] * r;
      sz += pc[k] * r;
    }
    out.col(i) = linear * x.col(i) + shift + Eigen::Vector3d(sx, sy, sz);
  }
}

}  // namespace

std::string_view modelKindName(ModelKind kind) noexcept { return kNames[static_cast<int>(kind)]; }

ModelKind parseModelKind(std::string_view text) {
  for (int k = 0; k < 4; ++k) {
    if (text == kNames[k]) return static_cast<ModelKind>(k);
  }
  throw InvalidArgumentError(fmt::format("unknown model '{}': give similarity, affine, tps, tps-surface or auto", text));
}

PointModel PointModel::fromSimilarity(const FitResult& fit) {
  PointModel m;
  m.kind = ModelKind::Similarity;
  m.similarity = fit.transform;
  m.fiducials = FiducialConfiguration::fromSourceMoments(fit.moments);
  m.affine.leftCols<3>() = fit.transform.scale * fit.transform.rotation;
  m.affine.col(3) = fit.transform.translation;
  return m;
}

Eigen::Vector3d PointModel::apply(const Eigen::Vector3d& x) const {
  if (kind == ModelKind::Similarity) return similarity.apply(x);
  Eigen::Vector3d y = affine.leftCols<3>() * x + affine.col(3);
  if (kind != ModelKind::Affine) y += kernelPart(*this, x);
  return y;
}

Eigen::Matrix3Xd PointModel::apply(const Eigen::Matrix3Xd& x) const {
  if (kind == ModelKind::Similarity) return similarity.apply(x);
  Eigen::Matrix3Xd out(3, x.cols());
  if (kind == ModelKind::Affine || centres.cols() * x.cols() < 1000000) {
    mapRange(*this, x, out, 0, x.cols());
    return out;
  }
  // A spline over a whole mesh: O(points x centres), on every core.
  const unsigned cores = std::max(1u, std::thread::hardware_concurrency());
  std::vector<std::thread> threads;
  const Eigen::Index chunk = (x.cols() + cores - 1) / cores;
  for (unsigned c = 1; c < cores; ++c) {
    const Eigen::Index begin = std::min<Eigen::Index>(x.cols(), c * chunk);
    const Eigen::Index end = std::min<Eigen::Index>(x.cols(), begin + chunk);
    threads.emplace_back([&, begin, end] { mapRange(*this, x, out, begin, end); });
  }
  mapRange(*this, x, out, 0, std::min<Eigen::Index>(x.cols(), chunk));
  for (std::thread& t : threads) t.join();
  return out;
}

Eigen::Matrix3d PointModel::linearPart() const {
  if (kind == ModelKind::Similarity) return similarity.scale * similarity.rotation;
  return affine.leftCols<3>();
}

double PointModel::treFactor2(const Eigen::Vector3d& x) const {
  switch (kind) {
    case ModelKind::Similarity: {
      const double factor = fiducials.predictTre(x, 1.0);
      return factor * factor;
    }
    case ModelKind::TpsSurface:
      return 0.0;
    case ModelKind::Affine:
    case ModelKind::Tps: {
      if (influence.size() == 0) return std::numeric_limits<double>::quiet_NaN();
      const Eigen::Index kernels = kind == ModelKind::Tps ? centres.cols() : 0;
      Eigen::VectorXd basis(kernels + 4);
      for (Eigen::Index k = 0; k < kernels; ++k) basis(k) = (x - centres.col(k)).norm();
      basis.segment<3>(kernels) = x;
      basis(kernels + 3) = 1.0;
      const Eigen::VectorXd h = influence.transpose() * basis;  // the weight of each driving target in T(x)
      return h.cwiseAbs2().dot(noise);
    }
  }
  return std::numeric_limits<double>::quiet_NaN();
}

}  // namespace osteoscale

// ---- JSON ------------------------------------------------------------------------------

namespace osteoscale {

namespace {

nlohmann::json rows(const Eigen::MatrixXd& m) {
  nlohmann::json out = nlohmann::json::array();
  for (Eigen::Index r = 0; r < m.rows(); ++r) {
    nlohmann::json row = nlohmann::json::array();
    for (Eigen::Index c = 0; c < m.cols(); ++c) row.push_back(m(r, c));
    out.push_back(row);
  }
  return out;
}

nlohmann::json finiteOrNull(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

/// A matrix of @p columns per row from rows of numbers, each finite.
Eigen::MatrixXd matrixField(const nlohmann::json& object, const std::string& key, Eigen::Index columns,
                            const std::string& origin, const std::string& where) {
  const auto found = object.find(key);
  if (found == object.end() || !found->is_array()) {
    throw ParseError(origin, 0, fmt::format("the fit's '{}' has no '{}' array", where, key));
  }
  Eigen::MatrixXd m(static_cast<Eigen::Index>(found->size()), columns);
  for (std::size_t r = 0; r < found->size(); ++r) {
    const nlohmann::json& row = (*found)[r];
    if (!row.is_array() || row.size() != static_cast<std::size_t>(columns)) {
      throw ParseError(origin, 0, fmt::format("{}.{}[{}] must hold {} numbers", where, key, r, columns));
    }
    for (Eigen::Index c = 0; c < columns; ++c) {
      const nlohmann::json& v = row[static_cast<std::size_t>(c)];
      if (!v.is_number() || !std::isfinite(v.get<double>())) {
        throw ParseError(origin, 0, fmt::format("{}.{}[{}][{}] must be a finite number, not {}", where, key, r, c, v.dump()));
      }
      m(static_cast<Eigen::Index>(r), c) = v.get<double>();
    }
  }
  return m;
}

Eigen::VectorXd noiseField(const nlohmann::json& object, Eigen::Index count, const std::string& origin,
                           const std::string& where) {
  const Eigen::MatrixXd noise = matrixField(object, "noise", 1, origin, where);
  if (noise.rows() != count || !(noise.minCoeff() > 0.0)) {
    throw ParseError(origin, 0, fmt::format("{}.noise must hold {} positive numbers, one per point", where, count));
  }
  return noise.col(0);
}

}  // namespace

void addModelSelection(nlohmann::json& fit_json, const ModelSelection& selection) {
  const ModelCandidate& chosen = selection.choice();
  const PointModel& m = chosen.model;
  fit_json["model"] = std::string(modelKindName(m.kind));
  fit_json["model_rule"] = selection.rule;
  nlohmann::json table = nlohmann::json::array();
  for (const ModelCandidate& c : selection.candidates) {
    nlohmann::json row = {{"model", std::string(modelKindName(c.kind))}, {"available", c.available},
                          {"chosen", c.chosen}};
    if (c.available) {
      row["loo_median"] = finiteOrNull(c.loo_median);
      row["loo_max"] = finiteOrNull(c.loo_max);
      row["loo_mean"] = finiteOrNull(c.loo_mean);
      row["prediction_fle"] = finiteOrNull(c.crossval.fle);
    } else {
      row["reason"] = c.reason;
    }
    table.push_back(row);
  }
  fit_json["models"] = table;
  fit_json["linear_determinant"] = m.determinant();
  if (m.kind == ModelKind::Affine) {
    fit_json["affine"] = {{"matrix", rows(m.affine)}, {"points", rows(m.centres.transpose())},
                          {"noise", rows(m.noise)}};
  } else if (m.kind == ModelKind::Tps || m.kind == ModelKind::TpsSurface) {
    fit_json["tps"] = {{"kernel", "U(r) = r"},
                       {"driven_by", m.kind == ModelKind::Tps ? "landmarks" : "surface"},
                       {"lambda", m.lambda},
                       {"affine", rows(m.affine)},
                       {"centres", rows(m.centres.transpose())},
                       {"coefficients", rows(m.coefficients.transpose())},
                       {"noise", rows(m.noise)}};
  }
  fit_json["error_model"]["prediction_fle"] = finiteOrNull(chosen.crossval.fle);
  fit_json["error_model"]["prediction_fle_source"] = chosen.crossval.fle_source;
  fit_json["error_model"]["prediction_model"] = std::string(modelKindName(m.kind));
}

PointModel pointModelFromFitJson(const nlohmann::json& fit, const SimilarityTransform& similarity,
                                 const std::string& origin) {
  PointModel m;
  m.similarity = similarity;
  m.affine.leftCols<3>() = similarity.scale * similarity.rotation;
  m.affine.col(3) = similarity.translation;
  const auto named = fit.find("model");
  if (named == fit.end()) return m;
  if (!named->is_string()) throw ParseError(origin, 0, "the fit's 'model' must be a string");
  try {
    m.kind = parseModelKind(named->get<std::string>());
  } catch (const InvalidArgumentError& e) {
    throw ParseError(origin, 0, e.what());
  }
  if (m.kind == ModelKind::Similarity) return m;
  const char* key = m.kind == ModelKind::Affine ? "affine" : "tps";
  const auto params = fit.find(key);
  if (params == fit.end() || !params->is_object()) {
    throw ParseError(origin, 0, fmt::format("the fit's model is {} but it has no '{}' object", named->dump(), key));
  }
  const Eigen::MatrixXd affine = matrixField(*params, m.kind == ModelKind::Affine ? "matrix" : "affine", 4, origin, key);
  if (affine.rows() != 3) throw ParseError(origin, 0, fmt::format("{}.{} must have 3 rows of 4", key, m.kind == ModelKind::Affine ? "matrix" : "affine"));
  m.affine = affine;
  const char* points_key = m.kind == ModelKind::Affine ? "points" : "centres";
  m.centres = matrixField(*params, points_key, 3, origin, key).transpose();
  m.noise = noiseField(*params, m.centres.cols(), origin, key);
  const models_detail::DrivingSet set = models_detail::drivingSet(m.centres, m.centres, m.noise);
  if (m.kind == ModelKind::Affine) {
    if (m.centres.cols() < 4) throw ParseError(origin, 0, "affine.points must hold at least 4 points");
    m.influence = models_detail::affineSmoother(set).influence;
    return m;
  }
  const Eigen::MatrixXd coefficients = matrixField(*params, "coefficients", 3, origin, key);
  if (coefficients.rows() != m.centres.cols()) {
    throw ParseError(origin, 0, fmt::format("tps.coefficients must hold one row per centre ({}), not {}",
                                            m.centres.cols(), coefficients.rows()));
  }
  m.coefficients = coefficients.transpose();
  const auto lambda = params->find("lambda");
  if (lambda == params->end() || !lambda->is_number() || !(lambda->get<double>() >= 0.0) ||
      !std::isfinite(lambda->get<double>())) {
    throw ParseError(origin, 0, "tps.lambda must be a finite number >= 0");
  }
  m.lambda = lambda->get<double>();
  const std::string driven = params->value("driven_by", std::string("landmarks"));
  if ((driven == "surface") != (m.kind == ModelKind::TpsSurface)) {
    throw ParseError(origin, 0, fmt::format("tps.driven_by is '{}', which does not fit the model {}", driven, named->dump()));
  }
  if (m.kind == ModelKind::Tps) {
    if (m.centres.cols() < 5) throw ParseError(origin, 0, "tps.centres must hold at least 5 points");
    m.influence = models_detail::splineSmoother(set, m.lambda).influence;
  }
  return m;
}

std::string formatModelSelection(const ModelSelection& selection) {
  std::string out = fmt::format("models   leave-one-out distance per model ({}):\n",
                                selection.automatic ? "auto: chosen by leave-one-out" : "as requested");
  out += fmt::format("         {:<12} {:>10} {:>10} {:>10}\n", "model", "median", "mean", "max");
  for (const ModelCandidate& c : selection.candidates) {
    if (!c.available) {
      out += fmt::format("         {:<12} {}\n", modelKindName(c.kind), "not available: " + c.reason);
      continue;
    }
    out += fmt::format("         {:<12} {:>7.2f} mm {:>7.2f} mm {:>7.2f} mm{}\n", modelKindName(c.kind), c.loo_median,
                       c.loo_mean, c.loo_max, c.chosen ? "  <- chosen" : "");
  }
  out += "         " + selection.rule + "\n";
  const PointModel& m = selection.choice().model;
  if (m.kind == ModelKind::Tps || m.kind == ModelKind::TpsSurface) {
    out += fmt::format("         thin-plate spline: {} centres, lambda {:.4g} mm (chosen by leave-one-out)\n",
                       m.centres.cols(), m.lambda);
  }
  if (m.kind != ModelKind::Similarity) {
    out += fmt::format("         det of the linear part {:+.4f}{}\n", m.determinant(), m.mirrored() ? " (mirror)" : "");
  }
  return out;
}

}  // namespace osteoscale
