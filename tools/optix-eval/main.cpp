// optix-eval: accuracy of a tracked trajectory against ground truth (thesis section 2.3.4 and 3.4).
// Thin main: flags -> EvalOptions / OptotrakImportOptions -> RunEval / RunOptotrakImport / RunTable.
#include "eval_app.hpp"

#include "../cli_checks.hpp"

#include <CLI/CLI.hpp>

#include <cmath>
#include <iostream>
#include <sstream>

#ifndef OPTIX_EVAL_VERSION
#define OPTIX_EVAL_VERSION "unknown"
#endif

namespace {

const char* kExitCodes =
    "Exit codes: 0 success; 1 internal error; 2 bad command line; 3 an input file is missing, unreadable or "
    "malformed; 4 nothing to evaluate (no common frames, degenerate markers or floor points); 5 an output could "
    "not be written.";

/// Parses "x,y,z" into a vector.
bool ParseTriple(const std::string& text, Eigen::Vector3d* value) {
  std::istringstream in(text);
  char c1 = 0, c2 = 0;
  double x = 0, y = 0, z = 0;
  if (!(in >> x >> c1 >> y >> c2 >> z) || c1 != ',' || c2 != ',') return false;
  if (!std::isfinite(x) || !std::isfinite(y) || !std::isfinite(z)) return false;
  in >> std::ws;
  if (!in.eof()) return false;
  *value = Eigen::Vector3d(x, y, z);
  return true;
}

using optix::tools::FiniteIn;

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "optix-eval: compares an estimated base trajectory (optix-track output) with ground truth (optix-sim or an "
      "Optotrak import). Prints translation and rotation drift against distance and cumulative rotation (thesis "
      "Figs. 51-52), KITTI-style relative pose error per segment length, repositioning errors at saved positions "
      "(Figs. 53-56), and bias/precision of every error series (ASTM F2554: n, mean, sd, RMS, p95, max) with the "
      "run's conditions."};
  app.footer(kExitCodes);
  optix::tools::OneLineErrors(app, "optix-eval");
  app.set_version_flag("--version", std::string("optix-eval ") + OPTIX_EVAL_VERSION);
  app.require_subcommand(0, 1);

  optix_eval::EvalOptions eval;
  std::vector<std::string> conditions;
  std::vector<double> segments = eval.evaluation.rpe_segment_lengths_mm;
  bool no_align = false;
  app.add_option("--truth", eval.truth_path, "Ground truth trajectory: CSV 'frame,t_s,x_mm,y_mm,yaw_deg,...' or TUM");
  app.add_option("--estimate", eval.estimate_path, "Estimated trajectory (optix-track --output): CSV or TUM");
  app.add_option("--events", eval.events_path,
                 "Events file 'FRAME COMMAND [NAME]' (save/target/untarget/delete/reset/quit); saved positions "
                 "give the repositioning errors");
  app.add_option("--report", eval.report_path, "Write report.json here ('-': stdout, the table goes to stderr)");
  app.add_option("--plot", eval.plot_dir,
                 "Write trajectory.svg, translation_error.svg and rotation_error.svg into this directory");
  app.add_option("--manifest", eval.manifest_path,
                 "Simulator manifest with the run's conditions (default: manifest.json beside --truth, if any)");
  app.add_option("--condition", conditions, "KEY=VALUE added to the report's conditions (repeatable; e.g. mode=thesis)");
  app.add_option("--segments", segments, "RPE segment lengths in mm of truth path")->delimiter(',')
      ->check(FiniteIn(1e-3, 1e7))
      ->capture_default_str();
  app.add_option("--return-radius-mm", eval.evaluation.reposition_radius_mm,
                 "The truth within this distance of a saved position counts as a return")
      ->check(FiniteIn(1e-3, 1e7))
      ->capture_default_str();
  app.add_option("--leave-radius-mm", eval.evaluation.reposition_leave_mm,
                 "The truth must first go farther than this from a saved position before returns count")
      ->check(FiniteIn(1e-3, 1e7))
      ->capture_default_str();
  app.add_option("--envelope-min-distance-mm", eval.evaluation.envelope_min_distance_mm,
                 "Error/distance ratios count only after this much travel")
      ->check(FiniteIn(0.0, 1e7))
      ->capture_default_str();
  app.add_option("--rpe-step", eval.evaluation.rpe_start_step, "Start an RPE segment at every N-th frame")
      ->check(CLI::Range(1, 1000000))
      ->capture_default_str();
  app.add_option("--max-dt-s", eval.max_dt_s,
                 "Time association tolerance when an input is TUM (default: half the median truth frame interval)")
      ->check(FiniteIn(0.0, 3600.0));
  app.add_flag("--no-align", no_align,
               "Compare poses in their own world frames instead of relative to the first common frame");
  app.add_flag("--quiet", eval.quiet, "Do not print the summary table");

  optix_eval::OptotrakImportOptions optotrak;
  std::string reference_text;
  CLI::App* optotrak_cmd = app.add_subcommand(
      "optotrak",
      "Convert Optotrak marker positions to a ground-truth trajectory (thesis section 2.3.4.3, eqs. 39-52): fit "
      "the floor plane to digitized points, project the three markers onto it, build the base frame and express "
      "every pose relative to the first.");
  optotrak_cmd->footer(kExitCodes);
  optotrak_cmd
      ->add_option("--markers", optotrak.markers_path,
                   "CSV 'frame,t_s,m1_x_mm,m1_y_mm,m1_z_mm,m2_x_mm,...,m3_z_mm' (Optotrak coordinates; rows with a "
                   "missing marker are skipped)")
      ->required();
  optotrak_cmd->add_option("--floor", optotrak.floor_path, "CSV 'x_mm,y_mm,z_mm' of digitized floor points (>= 3)")
      ->required();
  optotrak_cmd->add_option("--output", optotrak.output_path, "Trajectory to write (CSV, or TUM with --tum)")
      ->required();
  optotrak_cmd->add_flag("--tum", optotrak.tum, "Write TUM 't tx ty tz qx qy qz qw' instead of CSV");
  optotrak_cmd->add_option("--reference", reference_text,
                           "Base origin at the first sample, 'x,y,z' mm in Optotrak coordinates (the digitized "
                           "camera position, eq. 48; default: marker 1)");
  optotrak_cmd
      ->add_option("--heading-offset-deg", optotrak.reconstruction.heading_offset_deg,
                   "Base X axis, degrees CCW from the marker 2 -> marker 1 direction")
      ->check(FiniteIn(-360.0, 360.0))
      ->capture_default_str();
  optotrak_cmd
      ->add_option("--plane-tolerance-mm", optotrak.floor.inlier_tolerance_mm,
                   "Floor points farther than this from the plane are outliers (<= 0: least squares on all)")
      ->check(FiniteIn(-1e7, 1e7))
      ->capture_default_str();

  std::vector<std::string> table_reports;
  CLI::App* table_cmd = app.add_subcommand(
      "table", "Print a markdown table of report.json files, the thesis's Table 10 and Fig. 50 figures beside.");
  table_cmd->footer(kExitCodes);
  table_cmd->add_option("reports", table_reports, "report.json files")->required();

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : optix_eval::kExitUsage;
  }

  try {
    if (optotrak_cmd->parsed()) {
      if (!reference_text.empty()) {
        Eigen::Vector3d reference;
        if (!ParseTriple(reference_text, &reference)) {
          std::cerr << "optix-eval optotrak: --reference '" << reference_text << "' is not 'x,y,z'\n";
          return optix_eval::kExitUsage;
        }
        optotrak.reconstruction.reference_point_mm = reference;
      }
      std::string why;
      if (!optotrak.reconstruction.IsValid(&why)) {
        std::cerr << "optix-eval optotrak: " << why << '\n';
        return optix_eval::kExitUsage;
      }
      return optix_eval::RunOptotrakImport(optotrak, std::cout, std::cerr);
    }
    if (table_cmd->parsed()) return optix_eval::RunTable(table_reports, std::cout, std::cerr);

    if (eval.truth_path.empty() || eval.estimate_path.empty()) {
      std::cerr << "optix-eval: --truth and --estimate are required (see --help)\n";
      return optix_eval::kExitUsage;
    }
    for (const std::string& c : conditions) {
      const std::size_t eq = c.find('=');
      if (eq == std::string::npos || eq == 0) {
        std::cerr << "optix-eval: --condition '" << c << "' is not KEY=VALUE\n";
        return optix_eval::kExitUsage;
      }
      eval.conditions.emplace_back(c.substr(0, eq), c.substr(eq + 1));
    }
    eval.evaluation.rpe_segment_lengths_mm = segments;
    eval.evaluation.align_start = !no_align;
    return optix_eval::RunEval(eval, std::cout, std::cerr);
  } catch (const std::exception& e) {
    std::cerr << "optix-eval: internal error: " << e.what() << '\n';
    return optix_eval::kExitInternal;
  }
}
