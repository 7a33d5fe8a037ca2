// optix-eval: the testable body of the tool (main.cpp only parses flags into these Options).
#pragma once

#include "optix/optotrak.hpp"
#include "optix/trajectory_metrics.hpp"

#include <iosfwd>
#include <string>
#include <utility>
#include <vector>

namespace optix_eval {

/// Exit codes of optix-eval (documented in --help and the README).
enum ExitCode : int {
  kExitOk = 0,
  kExitInternal = 1,     ///< unexpected failure (a bug)
  kExitUsage = 2,        ///< bad command line
  kExitBadInput = 3,     ///< an input file is missing, unreadable or malformed
  kExitNoMatch = 4,      ///< inputs readable but nothing to evaluate (no common frames, degenerate markers)
  kExitWriteFailed = 5,  ///< the report, a plot or an output trajectory could not be written
};

/// Thesis reference figures drawn in plots and compared in the report (thesis Table 10, sections 2.1, 3.4).
struct ThesisFigures {
  double translation_envelope_pct = 0.75;  ///< Fig. 51
  double rotation_envelope_pct = 5.0;      ///< Fig. 52
  double translation_bound_mm = 5.0;       ///< clinical requirement, section 2.1
  double rotation_bound_deg = 3.1;         ///< clinical requirement, section 2.1
};

/// Options of `optix-eval --truth ... --estimate ...`.
struct EvalOptions {
  std::string truth_path;     ///< CSV (frame,t_s,x_mm,y_mm,yaw_deg,...) or TUM
  std::string estimate_path;  ///< CSV or TUM
  std::string events_path;    ///< optional `FRAME COMMAND [NAME]` file (save / target / reset ...)
  std::string report_path;    ///< optional report.json; "-" writes it to stdout (the table then goes to stderr)
  std::string plot_dir;       ///< optional directory for trajectory.svg, translation_error.svg, rotation_error.svg
  std::string manifest_path;  ///< simulator manifest; empty: manifest.json beside the truth file if it exists
  std::vector<std::pair<std::string, std::string>> conditions;  ///< --condition KEY=VALUE, override the manifest
  optix::EvaluationOptions evaluation;
  double max_dt_s = 0.0;  ///< time association tolerance for TUM input; <= 0: half the median truth frame interval
  bool quiet = false;     ///< no summary table
};

/// Reads, evaluates, prints the table, writes the report and plots. Returns an ExitCode; errors are one line on
/// `err` naming the file and the problem.
int RunEval(const EvalOptions& options, std::ostream& out, std::ostream& err);

/// Options of `optix-eval optotrak ...`.
struct OptotrakImportOptions {
  std::string markers_path;  ///< frame,t_s,m1_x_mm,...,m3_z_mm
  std::string floor_path;    ///< x_mm,y_mm,z_mm
  std::string output_path;   ///< trajectory to write
  bool tum = false;          ///< write TUM instead of CSV
  optix::FloorFitOptions floor;
  optix::OptotrakOptions reconstruction;
};

/// Fits the floor, converts the markers (thesis eqs. 39-52) and writes the trajectory. Returns an ExitCode.
int RunOptotrakImport(const OptotrakImportOptions& options, std::ostream& out, std::ostream& err);

/// Prints a markdown table (one row per report, the thesis's Table 10 figures beside) of report.json files.
int RunTable(const std::vector<std::string>& report_paths, std::ostream& out, std::ostream& err);

}  // namespace optix_eval
