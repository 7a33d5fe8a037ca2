// optix-calibrate: camera calibration for OPTIX (thesis sections 2.2.3 and 2.3.3). Thin main over the Calibrator:
//   intrinsics   K and distortion from checkerboard photographs
//   scale        floor distance and tilt from the crash-dummy-symbol scale target lying on the floor
//   floor        floor distance and tilt from a checkerboard lying on the floor
//   check-lines  straightness of a straight edge before / after undistortion (thesis eq. 38)
//
// Exit codes: 0 ok, 1 internal error, 2 usage error, 3 bad input (unreadable image or calibration file),
// 4 calibration refused (target not found, too few views, result not trustworthy), 5 output not written.
#include "optix/calibration_file.hpp"
#include "optix/calibrator.hpp"
#include "optix/image_file.hpp"

#include "../cli_checks.hpp"

#include <CLI/CLI.hpp>
#include <opencv2/imgcodecs.hpp>

#include <cctype>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

namespace {

constexpr int kExitOk = 0;
constexpr int kExitInternal = 1;
constexpr int kExitUsage = 2;
constexpr int kExitBadInput = 3;
constexpr int kExitRefused = 4;
constexpr int kExitWriteFailed = 5;

// Default floor distance written by `intrinsics` when no earlier file or flag gives one: the thesis mount
// (lambda 0.137 mm/px at f ~ 723 px, section 2.2.3.2). `scale` or `floor` replace it.
constexpr double kNominalFloorDistanceMm = 100.0;

struct BadInput : std::runtime_error {
  using std::runtime_error::runtime_error;
};
struct WriteFailed : std::runtime_error {
  using std::runtime_error::runtime_error;
};

bool ParseBoard(const std::string& text, int* cols, int* rows) {
  const size_t x = text.find_first_of("xX");
  if (x == std::string::npos) return false;
  try {
    size_t used = 0;
    *cols = std::stoi(text.substr(0, x), &used);
    if (used != x) return false;
    *rows = std::stoi(text.substr(x + 1), &used);
    if (used != text.size() - x - 1) return false;
  } catch (const std::exception&) {
    return false;
  }
  return *cols >= 2 && *rows >= 2;
}

std::vector<optix::CalibrationImage> LoadImages(const std::vector<std::string>& paths) {
  std::vector<optix::CalibrationImage> images;
  for (const std::string& path : paths) {
    std::string why;  // ReadImageFile: one message, never libpng's own stderr line
    cv::Mat image = optix::ReadImageFile(path, cv::IMREAD_GRAYSCALE, &why);
    if (image.empty()) throw BadInput(why);
    images.push_back({path, image});
  }
  return images;
}

std::string Fixed(double value, int precision = 3) {
  std::ostringstream out;
  out.setf(std::ios::fixed);
  out.precision(precision);
  out << value;
  return out.str();
}

int RefusedExit(optix::CalibrationStatus status) {
  return status == optix::CalibrationStatus::kInvalidInput ? kExitBadInput : kExitRefused;
}

void PrintWarnings(const std::vector<std::string>& warnings) {
  for (const std::string& w : warnings) std::cout << "warning: " << w << "\n";
}

void PrintCoverage(const optix::CoverageReport& coverage) {
  std::cout << "coverage (corners per cell, image split " << coverage.cols << "x" << coverage.rows << "):\n";
  for (int r = 0; r < coverage.rows; ++r) {
    std::cout << "  ";
    for (int c = 0; c < coverage.cols; ++c) {
      const int n = coverage.corners_per_cell[static_cast<size_t>(r) * coverage.cols + c];
      std::cout << std::setw(5) << n;
    }
    std::cout << "\n";
  }
  std::cout << "  covered " << Fixed(100.0 * coverage.covered_fraction, 0) << " % of cells; corners reach normalized radius "
            << Fixed(coverage.max_corner_radius) << " (image corners at " << Fixed(coverage.image_radius) << ")\n";
}

void Save(const std::string& path, const std::string& ros_path, const optix::CameraCalibration& calibration,
          const optix::CalibrationFileExtras& extras = {}) {
  try {
    optix::SaveCalibrationFile(path, calibration, extras);
    std::cout << "wrote " << path << "\n";
    if (!ros_path.empty()) {
      optix::SaveRosCameraInfo(ros_path, calibration);
      std::cout << "wrote " << ros_path << " (ROS camera_info)\n";
    }
  } catch (const std::exception& e) {
    throw WriteFailed(e.what());
  }
}

// The one-sigma standard deviations of the intrinsics and how they were obtained, as extra keys of the
// calibration file (written in the same atomic save; the loader ignores them).
optix::CalibrationFileExtras IntrinsicsUncertainty(const optix::IntrinsicsResult& result) {
  optix::CalibrationFileExtras extras;
  const std::vector<std::string> names =
      optix::IntrinsicsParameterNames(static_cast<int>(result.calibration.distortion_coefficients.size()));
  optix::CalibrationFileExtras::RealMap std_dev;
  std_dev.key = "intrinsics_std_dev";
  for (size_t i = 0; i < result.std_dev.size() && i < names.size(); ++i) {
    std_dev.entries.emplace_back(names[i], result.std_dev[i]);
  }
  extras.real_maps.push_back(std::move(std_dev));
  extras.integers.emplace_back("principal_point_constrained", result.principal_point_constrained ? 1 : 0);
  extras.integers.emplace_back("calibration_views_used", result.num_used_views);
  return extras;
}

void PrintFloor(const optix::FloorGeometryResult& result) {
  std::cout << "floor distance   " << Fixed(result.floor_distance_mm) << " mm";
  if (result.num_used_images > 1) {
    std::cout << " +- " << Fixed(result.floor_distance_uncertainty_mm) << " mm (std " << Fixed(result.floor_distance_std_mm)
              << " mm over " << result.num_used_images << " images)";
  }
  std::cout << "\n";
  const Eigen::Vector3d& n = result.floor_normal_cam;
  std::cout << "floor normal     [" << Fixed(n.x(), 6) << ", " << Fixed(n.y(), 6) << ", " << Fixed(n.z(), 6)
            << "] (camera tilt " << Fixed(result.tilt_deg) << " deg";
  if (result.num_used_images > 1) std::cout << " +- " << Fixed(result.tilt_std_deg) << " deg";
  std::cout << ")\n";
  std::cout << "mm per pixel     " << Fixed(result.mm_per_px, 5);
  if (result.mm_per_px_std > 0.0) std::cout << " +- " << Fixed(result.mm_per_px_std, 5);
  std::cout << " (lambda at the image centre)\n";
}

int RunIntrinsics(const std::string& board, double square_mm, int model, int min_views, double floor_distance_mm,
                  const std::string& out, const std::string& ros, const std::vector<std::string>& paths) {
  optix::IntrinsicsOptions options;
  if (!ParseBoard(board, &options.detection.cols, &options.detection.rows)) {
    std::cerr << "error: --board '" << board << "': expected COLSxROWS inner corners, e.g. 9x6\n";
    return kExitUsage;
  }
  options.square_mm = square_mm;
  options.num_distortion_coefficients = model;
  options.min_views = min_views;
  std::string error;
  if (!options.IsValid(&error)) {
    std::cerr << "error: " << error << "\n";
    return kExitUsage;
  }
  const std::vector<optix::CalibrationImage> images = LoadImages(paths);
  std::cerr << "detecting the " << board << " checkerboard in " << images.size() << " images...\n";
  const optix::IntrinsicsResult result = optix::CalibrateIntrinsics(images, options);
  for (const optix::ViewReport& view : result.views) {
    std::cout << (view.used ? "  used     " : "  REJECTED ") << view.name;
    if (view.rms_px >= 0.0) std::cout << "  rms " << Fixed(view.rms_px) << " px";
    if (view.used) {
      std::cout << "  tilt " << Fixed(view.board_tilt_deg, 0) << " deg  span " << Fixed(100.0 * view.span_fraction, 0)
                << " %";
    }
    if (!view.detector.empty()) std::cout << "  (" << view.detector << ")";
    if (!view.reason.empty()) std::cout << "  " << view.reason;
    std::cout << "\n";
  }
  if (!result.ok()) {
    std::cerr << "error: " << result.message << "\n";
    return RefusedExit(result.status);
  }
  const optix::CameraCalibration& c = result.calibration;
  std::cout << result.message << "\n";
  // Every parameter with its one-sigma standard deviation (covariance of the fit, cv::calibrateCameraExtended).
  const std::vector<std::string> names = optix::IntrinsicsParameterNames(static_cast<int>(c.distortion_coefficients.size()));
  std::vector<double> values = {c.camera_matrix(0, 0), c.camera_matrix(1, 1), c.camera_matrix(0, 2), c.camera_matrix(1, 2)};
  values.insert(values.end(), c.distortion_coefficients.begin(), c.distortion_coefficients.end());
  for (size_t i = 0; i < values.size(); ++i) {
    const int precision = i < 4 ? 3 : 6;
    std::cout << "  " << std::left << std::setw(3) << names[i] << std::right << " " << std::setw(12)
              << Fixed(values[i], precision);
    if (i < result.std_dev.size()) std::cout << " +- " << Fixed(result.std_dev[i], precision);
    std::cout << (i < 4 ? " px" : "") << "\n";
  }
  std::cout << "principal point " << (result.principal_point_constrained ? "constrained" : "NOT constrained")
            << " by the views (" << result.coverage.num_close_views << " close views, "
            << result.coverage.num_tilted_views << " tilted >= 20 deg)\n";
  std::cout << "lens model invertible up to normalized radius "
            << (std::isfinite(result.max_valid_radius) ? Fixed(result.max_valid_radius) : std::string("infinity"))
            << (result.whole_image_valid ? " (whole image valid)" : " (outer image masked)") << "\n";
  PrintCoverage(result.coverage);
  PrintWarnings(result.warnings);

  // The intrinsics alone do not know the floor: keep the floor of an existing file, else a flag or nominal value.
  optix::CameraCalibration calibration = c;
  bool floor_known = false;
  if (std::ifstream(out).good()) {
    try {
      const optix::CameraCalibration previous = optix::LoadCalibrationFile(out);
      calibration.floor_distance_mm = previous.floor_distance_mm;
      calibration.floor_normal_cam = previous.floor_normal_cam;
      calibration.T_base_cam = previous.T_base_cam;
      calibration.isocentre_in_base_mm = previous.isocentre_in_base_mm;
      floor_known = true;
      std::cout << "kept floor distance and mounting of the existing " << out << "\n";
    } catch (const optix::CalibrationError&) {
      // An unreadable earlier file is replaced.
    }
  }
  if (floor_distance_mm > 0.0) {
    calibration.floor_distance_mm = floor_distance_mm;
    floor_known = true;
  }
  if (!floor_known) {
    calibration.floor_distance_mm = kNominalFloorDistanceMm;
    std::cout << "warning: floor distance not measured yet (nominal " << kNominalFloorDistanceMm
              << " mm written): run 'optix-calibrate scale' or 'optix-calibrate floor' next\n";
  }
  Save(out, ros, calibration, IntrinsicsUncertainty(result));
  return kExitOk;
}

int RunScale(const std::string& calib, double side_mm, double thickness_mm, std::string out, const std::string& ros,
             const std::vector<std::string>& paths) {
  optix::CameraCalibration calibration = optix::LoadCalibrationFile(calib);
  optix::ScaleTargetOptions options;
  options.target_side_mm = side_mm;
  options.target_thickness_mm = thickness_mm;
  std::string error;
  if (!options.IsValid(&error)) {
    std::cerr << "error: " << error << "\n";
    return kExitUsage;
  }
  const std::vector<optix::CalibrationImage> images = LoadImages(paths);
  const optix::ScaleResult result = optix::CalibrateScale(images, calibration, options);
  for (const optix::ScaleImageReport& image : result.images) {
    if (image.detection.found) {
      std::cout << "  " << image.name << ": distance " << Fixed(image.floor_distance_mm) << " mm, tilt "
                << Fixed(image.tilt_deg) << " deg, thesis lambda " << Fixed(image.thesis_mm_per_px, 5)
                << " mm/px, centre fit rms " << Fixed(image.reprojection_rms_px) << " px\n";
    } else {
      std::cout << "  " << image.name << ": not used (" << image.detection.message << ")\n";
    }
  }
  if (!result.ok()) {
    std::cerr << "error: " << result.message << "\n";
    return RefusedExit(result.status);
  }
  PrintFloor(result);
  std::cout << "thesis method    lambda " << Fixed(result.mm_per_px, 5) << " mm/px -> floor distance "
            << Fixed(result.thesis_floor_distance_mm) << " mm (no tilt)\n";
  PrintWarnings(result.warnings);
  calibration.floor_distance_mm = result.floor_distance_mm;
  calibration.floor_normal_cam = result.floor_normal_cam;
  Save(out.empty() ? calib : out, ros, calibration);
  return kExitOk;
}

int RunFloor(const std::string& calib, const std::string& board, double square_mm, double thickness_mm, std::string out,
             const std::string& ros, const std::vector<std::string>& paths) {
  optix::CameraCalibration calibration = optix::LoadCalibrationFile(calib);
  optix::FloorBoardOptions options;
  if (!ParseBoard(board, &options.detection.cols, &options.detection.rows)) {
    std::cerr << "error: --board '" << board << "': expected COLSxROWS inner corners, e.g. 9x6\n";
    return kExitUsage;
  }
  options.square_mm = square_mm;
  options.board_thickness_mm = thickness_mm;
  std::string error;
  if (!options.IsValid(&error)) {
    std::cerr << "error: " << error << "\n";
    return kExitUsage;
  }
  const optix::FloorBoardResult result = optix::CalibrateFloorBoard(LoadImages(paths), calibration, options);
  for (const optix::FloorBoardImageReport& image : result.images) {
    if (image.found) {
      std::cout << "  " << image.name << ": distance " << Fixed(image.floor_distance_mm) << " mm, tilt "
                << Fixed(image.tilt_deg) << " deg, rms " << Fixed(image.reprojection_rms_px) << " px (" << image.detector
                << ")\n";
    } else {
      std::cout << "  " << image.name << ": no " << board << " checkerboard found\n";
    }
  }
  if (!result.ok()) {
    std::cerr << "error: " << result.message << "\n";
    return RefusedExit(result.status);
  }
  PrintFloor(result);
  PrintWarnings(result.warnings);
  calibration.floor_distance_mm = result.floor_distance_mm;
  calibration.floor_normal_cam = result.floor_normal_cam;
  Save(out.empty() ? calib : out, ros, calibration);
  return kExitOk;
}

int RunCheckLines(const std::string& calib, const std::vector<std::string>& paths) {
  const optix::CameraCalibration calibration = optix::LoadCalibrationFile(calib);
  const optix::LineCheckResult result =
      optix::CheckStraightLines(LoadImages(paths), calibration, optix::LineCheckOptions());
  for (const optix::LineImageReport& image : result.images) {
    if (image.found) {
      std::cout << "  " << image.name << ": " << image.num_points << " edge points, RMSE "
                << Fixed(image.rmse_before_px) << " px before, " << Fixed(image.rmse_after_px) << " px after\n";
    } else {
      std::cout << "  " << image.name << ": not used (" << image.message << ")\n";
    }
  }
  if (!result.ok()) {
    std::cerr << "error: " << result.message << "\n";
    return RefusedExit(result.status);
  }
  std::cout << "mean line RMSE (thesis eq. 38): before " << Fixed(result.mean_rmse_before_px) << " +- "
            << Fixed(result.std_rmse_before_px) << " px, after " << Fixed(result.mean_rmse_after_px) << " +- "
            << Fixed(result.std_rmse_after_px) << " px over " << result.num_used_images << " image(s)\n";
  return kExitOk;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "optix-calibrate: calibrate the OPTIX floor camera.\n"
      "Procedure: 1) intrinsics from 10-20 checkerboard photos, 2) scale (crash-dummy target) or floor\n"
      "(checkerboard on the floor) with the camera mounted, 3) check-lines to verify the undistortion.\n"
      "Exit codes: 0 ok, 1 internal error, 2 usage, 3 bad input (unreadable image or calibration file),\n"
      "4 calibration refused (target not found, too few views, untrustworthy result), 5 output not written."};
  app.set_version_flag("--version", std::string("optix-calibrate ") + OPTIX_CALIBRATE_VERSION);
  app.require_subcommand(1);
  optix::tools::OneLineErrors(app, "optix-calibrate");
  using optix::tools::FiniteIn;

  std::string board, out, ros, calib;
  double square_mm = 0.0, floor_distance_mm = 0.0, target_mm = 0.0, thickness_mm = 0.0;
  int model = 5, min_views = 6;
  std::vector<std::string> images;

  CLI::App* intrinsics = app.add_subcommand("intrinsics", "K and lens distortion from checkerboard images (Zhang 2000)");
  intrinsics->add_option("--board", board, "Inner corners COLSxROWS (a board of 10x7 squares is 9x6)")->required();
  intrinsics->add_option("--square-mm", square_mm, "Side of one checkerboard square, mm")->required()
      ->check(FiniteIn(0.0, 1000.0));
  intrinsics->add_option("--out", out, "Calibration file to write (OpenCV YAML); its floor keys are kept if it exists")
      ->required();
  intrinsics->add_option("--ros", ros, "Also write the intrinsics as ROS camera_info YAML to this file");
  intrinsics->add_option("--model", model, "Distortion coefficients: 4 (k1 k2 p1 p2), 5 (+k3), 8 (rational)")
      ->check(CLI::IsMember({4, 5, 8}));
  intrinsics->add_option("--min-views", min_views, "Fewest usable views after outlier rejection (>= 3)");
  intrinsics->add_option("--floor-distance-mm", floor_distance_mm,
                         "Floor distance to write until 'scale' or 'floor' measures it, mm")
      ->check(FiniteIn(0.0, 100000.0));
  intrinsics->add_option("IMAGES", images, "Checkerboard images, one camera, one resolution")->required()
      ->check(CLI::ExistingFile);

  CLI::App* scale = app.add_subcommand("scale", "Floor distance and tilt from the crash-dummy-symbol scale target");
  scale->add_option("--calib", calib, "Calibration file with the intrinsics (updated unless --out)")->required()
      ->check(CLI::ExistingFile);
  scale->add_option("--target-mm", target_mm, "Distance between adjacent symbol centres (calipers), mm")->required()
      ->check(FiniteIn(0.0, 10000.0));
  scale->add_option("--thickness-mm", thickness_mm, "Thickness of the target sheet, mm")->check(FiniteIn(0.0, 1000.0));
  scale->add_option("--out", out, "Write the result here instead of updating --calib");
  scale->add_option("--ros", ros, "Also write ROS camera_info YAML to this file");
  scale->add_option("IMAGES", images, "Images of the target lying on the floor (3 or more, moved between shots)")
      ->required()->check(CLI::ExistingFile);

  CLI::App* floor = app.add_subcommand("floor", "Floor distance and tilt from a checkerboard lying on the floor");
  floor->add_option("--calib", calib, "Calibration file with the intrinsics (updated unless --out)")->required()
      ->check(CLI::ExistingFile);
  floor->add_option("--board", board, "Inner corners COLSxROWS")->required();
  floor->add_option("--square-mm", square_mm, "Side of one square, mm")->required()->check(FiniteIn(0.0, 1000.0));
  floor->add_option("--thickness-mm", thickness_mm, "Thickness of the board, mm")->check(FiniteIn(0.0, 1000.0));
  floor->add_option("--out", out, "Write the result here instead of updating --calib");
  floor->add_option("--ros", ros, "Also write ROS camera_info YAML to this file");
  floor->add_option("IMAGE", images, "Image(s) of the board on the floor")->required()->check(CLI::ExistingFile);

  CLI::App* lines = app.add_subcommand("check-lines", "Straightness of a straight edge before/after undistortion");
  lines->add_option("--calib", calib, "Calibration file")->required()->check(CLI::ExistingFile);
  lines->add_option("IMAGES", images, "Images of one straight edge at different places and angles")->required()
      ->check(CLI::ExistingFile);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? kExitOk : kExitUsage;
  }

  try {
    if (*intrinsics) return RunIntrinsics(board, square_mm, model, min_views, floor_distance_mm, out, ros, images);
    if (*scale) return RunScale(calib, target_mm, thickness_mm, out, ros, images);
    if (*floor) return RunFloor(calib, board, square_mm, thickness_mm, out, ros, images);
    if (*lines) return RunCheckLines(calib, images);
  } catch (const BadInput& e) {
    std::cerr << "error: " << e.what() << "\n";
    return kExitBadInput;
  } catch (const WriteFailed& e) {
    std::cerr << "error: " << e.what() << "\n";
    return kExitWriteFailed;
  } catch (const optix::CalibrationError& e) {  // loading --calib
    std::cerr << "error: " << e.what() << "\n";
    return kExitBadInput;
  } catch (const std::exception& e) {
    std::cerr << "error: internal: " << e.what() << "\n";
    return kExitInternal;
  }
  return kExitUsage;
}
