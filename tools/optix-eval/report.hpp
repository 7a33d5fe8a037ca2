// optix-eval outputs: report.json, the printed summary, SVG plots and the markdown table over many reports.
#pragma once

#include "eval_app.hpp"

#include "optix/trajectory_metrics.hpp"

#include <nlohmann/json.hpp>

#include <iosfwd>
#include <string>
#include <utility>
#include <vector>

namespace optix_eval {

/// What the report says about where its numbers came from.
struct ReportInputs {
  std::string truth_path, estimate_path, events_path, manifest_path;
  std::string association;  ///< "frame" or "time"
  double max_dt_s = 0.0;    ///< time association tolerance (0 for frame association)
  std::size_t truth_rows_without_pose = 0, estimate_rows_without_pose = 0;
  nlohmann::json conditions = nlohmann::json::object();  ///< trajectory, speed_mm_s, fps, texture, disturbances...
  nlohmann::json manifest;                                ///< the whole manifest (null when none)
};

/// Parses a manifest JSON file; throws optix::TrajectoryIoError ("FILE: problem").
nlohmann::json ReadManifest(const std::string& path);

/// The conditions of the run (ASTM F2554 asks for them beside the figures): trajectory, speed_mm_s, fps,
/// texture, disturbances and seed looked up in the manifest (at any depth), then `overrides` (--condition).
nlohmann::json ExtractConditions(const nlohmann::json& manifest,
                                 const std::vector<std::pair<std::string, std::string>>& overrides);

/// ErrorStats as JSON {n, mean, sd, rms, p95, max}; NaN becomes null.
nlohmann::json StatsJson(const optix::ErrorStats& stats);

/// The whole report.json document.
nlohmann::json BuildReport(const optix::TrajectoryEvaluation& evaluation, const ReportInputs& inputs,
                           const ThesisFigures& thesis);

/// The human-readable summary table.
void PrintSummary(const nlohmann::json& report, const optix::TrajectoryEvaluation& evaluation, std::ostream& out);

/// SVG documents by file name: trajectory.svg, translation_error.svg, rotation_error.svg.
std::vector<std::pair<std::string, std::string>> RenderPlots(const optix::TrajectoryEvaluation& evaluation,
                                                             const ThesisFigures& thesis,
                                                             const nlohmann::json& conditions);

/// Markdown table with one row per report and the thesis's figures in the first row.
void PrintMarkdownTable(const std::vector<nlohmann::json>& reports, const std::vector<std::string>& paths,
                        const ThesisFigures& thesis, std::ostream& out);

}  // namespace optix_eval
