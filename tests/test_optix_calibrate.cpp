// optix-calibrate end to end: rendered images on disk -> the tool -> the calibration file and exit codes.
#include "optix/calibration_file.hpp"
#include "optix/sim/calibration_scenes.hpp"

#include <catch2/catch.hpp>

#include <opencv2/core/persistence.hpp>
#include <opencv2/imgcodecs.hpp>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <sys/wait.h>
#include <unistd.h>

using namespace optix;
namespace fs = std::filesystem;

namespace {

int RunTool(const std::string& arguments) {
  const std::string command = std::string(OPTIX_CALIBRATE_EXE) + " " + arguments + " > /dev/null 2>&1";
  const int status = std::system(command.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

// Runs the tool and returns its exit code; *stderr_text gets what it wrote to stderr.
int RunToolCapture(const std::string& arguments, const fs::path& dir, std::string* stderr_text) {
  const fs::path err = dir / "stderr.txt";
  const std::string command = std::string(OPTIX_CALIBRATE_EXE) + " " + arguments + " > /dev/null 2> " + err.string();
  const int status = std::system(command.c_str());
  std::ifstream in(err);
  stderr_text->assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

}  // namespace

TEST_CASE("optix-calibrate intrinsics then scale writes a usable calibration file", "[optix-calibrate]") {
  // Per process: other builds may run this test on the same machine at the same time.
  const fs::path dir = fs::temp_directory_path() / ("optix_calibrate_test_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);

  CameraCalibration truth;
  truth.image_width = 640;
  truth.image_height = 480;
  truth.camera_matrix << 520.0, 0.0, 322.4, 0.0, 521.5, 238.1, 0.0, 0.0, 1.0;
  truth.distortion_coefficients = {-0.28, 0.09, 0.0006, -0.0004, -0.012};
  truth.floor_distance_mm = 100.0;

  sim::CheckerboardSetOptions set;
  set.board = {9, 6, 20.0, -1.0};
  set.num_views = 10;
  set.seed = 11;
  std::string boards;
  const std::vector<sim::CheckerboardView> views = sim::RenderCheckerboardSet(truth, set);
  for (size_t i = 0; i < views.size(); ++i) {
    const std::string path = (dir / ("board" + std::to_string(i) + ".png")).string();
    REQUIRE(cv::imwrite(path, views[i].image));
    boards += " " + path;
  }
  const std::string calib = (dir / "camera.yaml").string();
  REQUIRE(RunTool("intrinsics --board 9x6 --square-mm 20 --out " + calib + boards) == 0);
  const CameraCalibration intrinsics = LoadCalibrationFile(calib);
  CHECK(std::abs(intrinsics.camera_matrix(0, 0) / 520.0 - 1.0) < 2e-3);
  {  // The standard deviations of the intrinsics are in the file too.
    cv::FileStorage fs(calib, cv::FileStorage::READ);
    REQUIRE(fs.isOpened());
    const cv::FileNode std_dev = fs["intrinsics_std_dev"];
    REQUIRE(std_dev.isMap());
    CHECK(static_cast<double>(std_dev["fx"]) > 0.0);
    CHECK(static_cast<double>(std_dev["cy"]) > 0.0);
    CHECK(static_cast<double>(std_dev["k3"]) > 0.0);
    CHECK(!fs["principal_point_constrained"].empty());
  }

  sim::ScaleTargetSpec target;
  target.side_mm = 58.0;
  target.symbol_radius_mm = 13.0;
  const std::string target_path = (dir / "target.png").string();
  REQUIRE(cv::imwrite(target_path, sim::RenderScaleTarget(truth, target, SE2(), sim::SceneRenderOptions()).image));
  REQUIRE(RunTool("scale --calib " + calib + " --target-mm 58 " + target_path) == 0);
  const CameraCalibration full = LoadCalibrationFile(calib);
  CHECK(std::abs(full.floor_distance_mm - 100.0) < 0.3);
  CHECK(full.camera_matrix(0, 0) == Approx(intrinsics.camera_matrix(0, 0)));

  SECTION("exit codes") {
    const std::string bad = (dir / "bad.png").string();
    std::ofstream(bad) << "not an image";
    CHECK(RunTool("intrinsics --board 9x6 --square-mm 20 --out " + calib + " " + bad) == 3);   // unreadable
    CHECK(RunTool("intrinsics --board 9by6 --square-mm 20 --out " + calib + boards) == 2);     // usage
    CHECK(RunTool("intrinsics --board 9x6 --square-mm 20 --out " + calib + " " +
                  (dir / "board0.png").string()) == 4);                                         // too few views
    CHECK(RunTool("scale --calib " + calib + " --target-mm 58 " + (dir / "board0.png").string()) == 4);  // no target
    CHECK(RunTool("scale --calib " + bad + " --target-mm 58 " + target_path) == 3);            // bad calibration
    CHECK(RunTool("--version") == 0);

    // Failure paths of intrinsics: each a documented exit code and a one-line reason.
    std::string message;
    // No board found: the board size given does not match the photographed board (exit 4).
    CHECK(RunToolCapture("intrinsics --board 10x7 --square-mm 20 --out " + calib + " " + (dir / "board0.png").string(),
                         dir, &message) == 4);
    CHECK(message.find("no 10x7 checkerboard found") != std::string::npos);
    // Too few views (exit 4).
    CHECK(RunToolCapture("intrinsics --board 9x6 --square-mm 20 --out " + calib + " " + (dir / "board0.png").string() +
                             " " + (dir / "board1.png").string(),
                         dir, &message) == 4);
    CHECK(message.find("need at least 6") != std::string::npos);
    // Mixed image sizes (exit 3).
    const std::string small = (dir / "small.png").string();
    REQUIRE(cv::imwrite(small, cv::Mat(240, 320, CV_8UC1, cv::Scalar(128))));
    CHECK(RunToolCapture("intrinsics --board 9x6 --square-mm 20 --out " + calib + boards + " " + small, dir, &message) == 3);
    CHECK(message.find("small.png") != std::string::npos);
    CHECK(message.find("one resolution") != std::string::npos);
    // Unreadable file (exit 3), named in the message.
    const std::string corrupt = (dir / "corrupt.png").string();
    std::ofstream(corrupt) << "not an image";
    CHECK(RunToolCapture("intrinsics --board 9x6 --square-mm 20 --out " + calib + boards + " " + corrupt, dir, &message) ==
          3);
    CHECK(message.find("corrupt.png") != std::string::npos);
    // A missing file is a usage error (exit 2).
    CHECK(RunToolCapture("intrinsics --board 9x6 --square-mm 20 --out " + calib + " " + (dir / "nope.png").string(),
                         dir, &message) == 2);
    // Nothing was written over the good calibration by any refused run.
    CHECK(LoadCalibrationFile(calib).camera_matrix(0, 0) == Approx(intrinsics.camera_matrix(0, 0)));
  }
  fs::remove_all(dir);
}
