// optix-eval body (see eval_app.hpp).
#include "eval_app.hpp"

#include "report.hpp"

#include "optix/trajectory_io.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <stdexcept>

namespace optix_eval {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

/// Half the median frame interval of a trajectory (time association tolerance), or 0.05 s without timing.
double DefaultMaxDt(const std::vector<optix::TrajectorySample>& truth) {
  std::vector<double> dts;
  for (std::size_t i = 1; i < truth.size(); ++i) {
    const double dt = truth[i].t_s - truth[i - 1].t_s;
    if (dt > 0.0) dts.push_back(dt);
  }
  if (dts.empty()) return 0.05;
  std::nth_element(dts.begin(), dts.begin() + static_cast<long>(dts.size() / 2), dts.end());
  return 0.5 * dts[dts.size() / 2];
}

bool WriteText(const std::string& path, const std::string& text, std::ostream& err) {
  std::ofstream out(path, std::ios::trunc);
  if (out) out << text;
  out.flush();
  if (!out) {
    err << "optix-eval: " << path << ": cannot write\n";
    return false;
  }
  return true;
}

}  // namespace

int RunEval(const EvalOptions& options, std::ostream& out, std::ostream& err) {
  std::string why;
  if (!options.evaluation.IsValid(&why)) {
    err << "optix-eval: invalid option: " << why << '\n';
    return kExitUsage;
  }
  // Inputs.
  std::vector<optix::TrajectorySample> truth, estimate;
  std::vector<optix::TrajectoryEvent> events;
  optix::TrajectoryFormat truth_format = optix::TrajectoryFormat::kCsv, estimate_format = truth_format;
  std::size_t truth_without_pose = 0, estimate_without_pose = 0;
  json manifest;
  std::string manifest_path = options.manifest_path;
  try {
    truth = optix::ReadTrajectory(options.truth_path, &truth_format, &truth_without_pose);
    if (truth.empty()) throw optix::TrajectoryIoError(options.truth_path + ": no poses");
    estimate = optix::ReadTrajectory(options.estimate_path, &estimate_format, &estimate_without_pose);
    if (estimate.empty()) throw optix::TrajectoryIoError(options.estimate_path + ": no poses");
    if (!options.events_path.empty()) events = optix::ReadTrajectoryEvents(options.events_path);
    if (manifest_path.empty()) {
      const fs::path beside = fs::path(options.truth_path).parent_path() / "manifest.json";
      if (fs::exists(beside)) manifest_path = beside.string();
    }
    if (!manifest_path.empty()) manifest = ReadManifest(manifest_path);
  } catch (const optix::TrajectoryIoError& e) {
    err << "optix-eval: " << e.what() << '\n';
    return kExitBadInput;
  }

  // Association and metrics.
  const bool by_time =
      truth_format == optix::TrajectoryFormat::kTum || estimate_format == optix::TrajectoryFormat::kTum;
  const double max_dt_s = options.max_dt_s > 0.0 ? options.max_dt_s : DefaultMaxDt(truth);
  optix::Association association;
  optix::TrajectoryEvaluation evaluation;
  try {
    association = by_time ? optix::AssociateByTime(truth, estimate, max_dt_s) : optix::AssociateByFrame(truth, estimate);
  } catch (const std::invalid_argument& e) {
    err << "optix-eval: " << (std::string(e.what()).rfind("truth", 0) == 0 ? options.truth_path : options.estimate_path)
        << ": " << e.what() << '\n';
    return kExitBadInput;
  }
  if (association.pairs.empty()) {
    err << "optix-eval: " << options.estimate_path << ": no pose matches a truth "
        << (by_time ? "time (within " + std::to_string(max_dt_s) + " s)" : std::string("frame index")) << " in "
        << options.truth_path << '\n';
    return kExitNoMatch;
  }
  try {
    evaluation = optix::EvaluateTrajectory(association, events, options.evaluation);
  } catch (const std::invalid_argument& e) {
    err << "optix-eval: " << e.what() << '\n';
    return kExitNoMatch;
  }

  ReportInputs inputs;
  inputs.truth_path = options.truth_path;
  inputs.estimate_path = options.estimate_path;
  inputs.events_path = options.events_path;
  inputs.manifest_path = manifest_path;
  inputs.association = by_time ? "time" : "frame";
  inputs.max_dt_s = by_time ? max_dt_s : 0.0;
  inputs.truth_rows_without_pose = truth_without_pose;
  inputs.estimate_rows_without_pose = estimate_without_pose;
  inputs.conditions = ExtractConditions(manifest, options.conditions);
  inputs.manifest = manifest;
  const ThesisFigures thesis;
  const json report = BuildReport(evaluation, inputs, thesis);

  // Outputs.
  std::ostream& table_out = options.report_path == "-" ? err : out;
  if (!options.quiet) PrintSummary(report, evaluation, table_out);
  if (!options.report_path.empty()) {
    const std::string text = report.dump(2) + "\n";
    if (options.report_path == "-") {
      out << text;
    } else if (!WriteText(options.report_path, text, err)) {
      return kExitWriteFailed;
    }
  }
  if (!options.plot_dir.empty()) {
    std::error_code ec;
    fs::create_directories(options.plot_dir, ec);
    if (ec) {
      err << "optix-eval: " << options.plot_dir << ": cannot create plot directory: " << ec.message() << '\n';
      return kExitWriteFailed;
    }
    for (const auto& [name, svg] : RenderPlots(evaluation, thesis, inputs.conditions)) {
      if (!WriteText((fs::path(options.plot_dir) / name).string(), svg, err)) return kExitWriteFailed;
    }
  }
  return kExitOk;
}

int RunOptotrakImport(const OptotrakImportOptions& options, std::ostream& out, std::ostream& err) {
  std::vector<optix::OptotrakSample> samples;
  std::vector<Eigen::Vector3d> floor_points;
  std::size_t skipped = 0;
  try {
    samples = optix::ReadOptotrakMarkersCsv(options.markers_path, &skipped);
    floor_points = optix::ReadFloorPointsCsv(options.floor_path);
  } catch (const optix::TrajectoryIoError& e) {
    err << "optix-eval optotrak: " << e.what() << '\n';
    return kExitBadInput;
  }
  if (samples.empty()) {
    err << "optix-eval optotrak: " << options.markers_path << ": no sample with all three markers visible\n";
    return kExitNoMatch;
  }
  optix::FloorPlane plane;
  try {
    plane = optix::FitFloorPlane(floor_points, options.floor);
  } catch (const std::invalid_argument& e) {
    err << "optix-eval optotrak: " << options.floor_path << ": " << e.what() << '\n';
    return kExitNoMatch;
  }
  optix::OrientTowards(&plane, samples.front().markers_mm[0]);
  std::vector<optix::TrajectorySample> trajectory;
  try {
    trajectory = optix::OptotrakToTrajectory(samples, plane, options.reconstruction);
  } catch (const std::invalid_argument& e) {
    err << "optix-eval optotrak: " << options.markers_path << ": " << e.what() << '\n';
    return kExitNoMatch;
  }
  try {
    if (options.tum) {
      optix::WriteTrajectoryTum(options.output_path, trajectory);
    } else {
      optix::WriteTrajectoryCsv(options.output_path, trajectory);
    }
  } catch (const optix::TrajectoryIoError& e) {
    err << "optix-eval optotrak: " << e.what() << '\n';
    return kExitWriteFailed;
  }
  char line[256];
  std::snprintf(line, sizeof(line),
                "floor plane: %zu of %zu points within %.3f mm, rms %.4f mm, max %.4f mm; markers above floor %.1f mm\n",
                plane.inliers, floor_points.size(), options.floor.inlier_tolerance_mm, plane.rms_residual_mm,
                plane.max_residual_mm, plane.Distance(samples.front().markers_mm[0]));
  out << line;
  std::snprintf(line, sizeof(line), "wrote %zu poses to %s (%zu samples skipped: a marker not visible)\n",
                trajectory.size(), options.output_path.c_str(), skipped);
  out << line;
  return kExitOk;
}

int RunTable(const std::vector<std::string>& report_paths, std::ostream& out, std::ostream& err) {
  std::vector<json> reports;
  for (const std::string& path : report_paths) {
    std::ifstream in(path);
    if (!in) {
      err << "optix-eval table: " << path << ": cannot open for reading\n";
      return kExitBadInput;
    }
    try {
      reports.push_back(json::parse(in));
    } catch (const json::exception& e) {
      err << "optix-eval table: " << path << ": not JSON: " << e.what() << '\n';
      return kExitBadInput;
    }
    if (!reports.back().is_object() || !reports.back().contains("translation_drift_pct")) {
      err << "optix-eval table: " << path << ": not an optix-eval report (no translation_drift_pct)\n";
      return kExitBadInput;
    }
  }
  PrintMarkdownTable(reports, report_paths, ThesisFigures(), out);
  return kExitOk;
}

}  // namespace optix_eval
