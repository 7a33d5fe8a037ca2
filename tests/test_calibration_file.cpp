// Calibration files (calibration_file.hpp): OpenCV YAML and ROS camera_info round trips, the mm_per_px variant,
// and errors that name the file and the key.
#include "optix/calibration_file.hpp"

#include "thesis_calibration.hpp"

#include <catch2/catch.hpp>
#include <opencv2/core/persistence.hpp>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

namespace {

namespace fs = std::filesystem;
using optix::CalibrationError;
using optix::CameraCalibration;

// A fresh temporary directory, removed with its contents at scope exit.
class TempDir {
 public:
  TempDir() {
    std::string pattern = (fs::temp_directory_path() / "optix_calib_XXXXXX").string();
    if (::mkdtemp(pattern.data()) == nullptr) throw std::runtime_error("mkdtemp failed");
    path_ = pattern;
  }
  ~TempDir() {
    std::error_code ignored;
    fs::remove_all(path_, ignored);
  }
  std::string File(const std::string& name) const { return (path_ / name).string(); }

 private:
  fs::path path_;
};

void WriteText(const std::string& path, const std::string& text) {
  std::ofstream out(path);
  out << text;
}

using optix::testing::ThesisCalibration;

void CheckSameCalibration(const CameraCalibration& a, const CameraCalibration& b) {
  CHECK(a.image_width == b.image_width);
  CHECK(a.image_height == b.image_height);
  CHECK((a.camera_matrix - b.camera_matrix).norm() < 1e-12);
  REQUIRE(a.distortion_coefficients.size() == b.distortion_coefficients.size());
  for (std::size_t i = 0; i < a.distortion_coefficients.size(); ++i) {
    CHECK(a.distortion_coefficients[i] == Approx(b.distortion_coefficients[i]).epsilon(1e-14));
  }
  CHECK(a.floor_distance_mm == Approx(b.floor_distance_mm).epsilon(1e-14));
  CHECK((a.floor_normal_cam - b.floor_normal_cam).norm() < 1e-12);
  CHECK(a.T_base_cam.x_mm() == Approx(b.T_base_cam.x_mm()).epsilon(1e-14));
  CHECK(a.T_base_cam.y_mm() == Approx(b.T_base_cam.y_mm()).epsilon(1e-14));
  CHECK(a.T_base_cam.yaw_rad() == Approx(b.T_base_cam.yaw_rad()).epsilon(1e-13));
  CHECK((a.isocentre_in_base_mm - b.isocentre_in_base_mm).norm() < 1e-12);
  CHECK(a.avg_reprojection_error_px == Approx(b.avg_reprojection_error_px).epsilon(1e-14));
}

// The keys OpenCV's calibration sample (samples/cpp/calibration.cpp) writes, plus our floor keys.
const char* kOpenCvSampleYaml = R"(%YAML:1.0
---
calibration_time: "Sat 12 Dec 2026 10:00:00 UTC"
nframes: 25
image_width: 1288
image_height: 964
board_width: 9
board_height: 6
square_size: 25.
flags: 0
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 7.2247300000000007e+02, 0., 6.6667300000000000e+02, 0.,
       7.2456799999999998e+02, 4.3909000000000003e+02, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 5
   cols: 1
   dt: d
   data: [ -3.8500000000000001e-01, 2.2700000000000001e-01,
       1.1000000000000001e-03, -4.9100000000000001e-04,
       -8.4800000000000000e-02 ]
avg_reprojection_error: 2.1000000000000001e-01
per_view_reprojection_errors: !!opencv-matrix
   rows: 2
   cols: 1
   dt: f
   data: [ 2.00000003e-01, 2.19999999e-01 ]
floor_distance_mm: 170.
)";

std::string ReplaceLine(std::string text, const std::string& old_line, const std::string& new_line) {
  const std::string::size_type at = text.find(old_line);
  if (at == std::string::npos) throw std::runtime_error("test bug: line not found: " + old_line);
  text.replace(at, old_line.size(), new_line);
  return text;
}

// Loads text from a file and returns the error message (empty when it loaded).
std::string LoadError(const TempDir& dir, const std::string& text) {
  const std::string path = dir.File("bad.yaml");
  WriteText(path, text);
  try {
    optix::LoadCalibrationFile(path);
  } catch (const CalibrationError& e) {
    return e.what();
  }
  return std::string();
}

std::string RosLoadError(const TempDir& dir, const std::string& text) {
  const std::string path = dir.File("bad_ros.yaml");
  WriteText(path, text);
  optix::FloorMounting mounting;
  mounting.floor_distance_mm = 170.0;
  try {
    optix::LoadRosCameraInfo(path, mounting);
  } catch (const CalibrationError& e) {
    return e.what();
  }
  return std::string();
}

const char* kRosYaml = R"(# written by camera_calibration
image_width: 1288
image_height: 964
camera_name: floor_cam
camera_matrix:
  rows: 3
  cols: 3
  data: [722.473, 0, 666.673,
         0, 724.568, 439.09,
         0, 0, 1]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.385, 0.227, 0.0011, -0.000491, -0.0848]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]
projection_matrix:
  rows: 3
  cols: 4
  data: [722.473, 0, 666.673, 0, 0, 724.568, 439.09, 0, 0, 0, 1, 0]
)";

}  // namespace

TEST_CASE("OpenCV YAML round trip keeps every field", "[calibration_file]") {
  TempDir dir;
  CameraCalibration calib = ThesisCalibration();
  calib.floor_normal_cam = Eigen::Vector3d(0.01, -0.02, 1.0).normalized();
  calib.T_base_cam = optix::SE2::FromMmDeg(12.5, -310.25, 90.0);
  calib.isocentre_in_base_mm = Eigen::Vector2d(-3.5, 760.0);
  calib.avg_reprojection_error_px = 0.21;
  for (const std::string name : {"calib.yaml", "calib.yml", "calib.xml", "calib.json"}) {
    INFO(name);
    const std::string path = dir.File(name);
    optix::SaveCalibrationFile(path, calib);
    CheckSameCalibration(optix::LoadCalibrationFile(path), calib);
  }
  // Eight coefficients (rational model) and four (no k3) survive too.
  calib.distortion_coefficients = {-0.3, 0.1, 0.001, -0.002, 0.01, 0.02, -0.01, 0.005};
  optix::SaveCalibrationFile(dir.File("eight.yaml"), calib);
  CheckSameCalibration(optix::LoadCalibrationFile(dir.File("eight.yaml")), calib);
  calib.distortion_coefficients = {-0.3, 0.1, 0.001, -0.002};
  optix::SaveCalibrationFile(dir.File("four.yaml"), calib);
  CheckSameCalibration(optix::LoadCalibrationFile(dir.File("four.yaml")), calib);
}

TEST_CASE("Saving replaces an existing file and leaves no temporary files", "[calibration_file]") {
  TempDir dir;
  const std::string path = dir.File("calib.yaml");
  CameraCalibration calib = ThesisCalibration();
  optix::SaveCalibrationFile(path, calib);
  calib.floor_distance_mm = 250.0;
  optix::SaveCalibrationFile(path, calib);
  CHECK(optix::LoadCalibrationFile(path).floor_distance_mm == 250.0);
  int files = 0;
  for (const auto& entry : fs::directory_iterator(fs::path(path).parent_path())) {
    (void)entry;
    ++files;
  }
  CHECK(files == 1);
}

TEST_CASE("Extra keys are written in the same save, read back by FileStorage, ignored by the loader",
          "[calibration_file]") {
  TempDir dir;
  const CameraCalibration calib = ThesisCalibration();
  optix::CalibrationFileExtras extras;
  extras.real_maps.push_back({"intrinsics_std_dev", {{"fx", 0.25}, {"k1", 1e-4}}});
  extras.integers.emplace_back("calibration_views_used", 17);
  for (const std::string name : {"calib.yaml", "calib.xml", "calib.json"}) {
    INFO(name);
    const std::string path = dir.File(name);
    optix::SaveCalibrationFile(path, calib, extras);
    CheckSameCalibration(optix::LoadCalibrationFile(path), calib);
    cv::FileStorage storage(path, cv::FileStorage::READ);
    REQUIRE(storage.isOpened());
    REQUIRE(storage["intrinsics_std_dev"].isMap());
    CHECK(static_cast<double>(storage["intrinsics_std_dev"]["fx"]) == 0.25);
    CHECK(static_cast<double>(storage["intrinsics_std_dev"]["k1"]) == 1e-4);
    CHECK(static_cast<int>(storage["calibration_views_used"]) == 17);
  }
  // Bad keys are refused before anything is written, naming the file and the key.
  const std::string path = dir.File("bad.yaml");
  auto refused = [&](const optix::CalibrationFileExtras& bad, const std::string& message) {
    try {
      optix::SaveCalibrationFile(path, calib, bad);
      FAIL("saved with extras: " << message);
    } catch (const CalibrationError& e) {
      CHECK(std::string(e.what()) == path + ": " + message);
    }
    CHECK_FALSE(fs::exists(path));
  };
  optix::CalibrationFileExtras bad;
  bad.integers = {{"floor_distance_mm", 3}};
  refused(bad, "extra key 'floor_distance_mm': is a calibration key");
  bad.integers = {{"two words", 3}};
  refused(bad, "extra key 'two words': not a valid key name");
  bad.integers = {{"n", 1}, {"n", 2}};
  refused(bad, "extra key 'n': given twice");
  bad.integers.clear();
  bad.real_maps = {{"sigma", {{"fx", 1.0}, {"fx", 2.0}}}};
  refused(bad, "extra key 'sigma': entry 'fx': given twice");
}

TEST_CASE("A file as OpenCV's calibration sample writes it loads, unknown keys ignored", "[calibration_file]") {
  TempDir dir;
  const std::string path = dir.File("opencv_sample.yaml");
  WriteText(path, kOpenCvSampleYaml);
  const CameraCalibration calib = optix::LoadCalibrationFile(path);
  CheckSameCalibration(calib, [] {
    CameraCalibration expected = ThesisCalibration();
    expected.avg_reprojection_error_px = 0.21;
    return expected;
  }());
  // Defaults for the optional keys.
  CHECK((calib.floor_normal_cam - Eigen::Vector3d::UnitZ()).norm() == 0.0);
  CHECK(calib.T_base_cam.x_mm() == 0.0);
  CHECK(calib.T_base_cam.yaw_rad() == 0.0);
  CHECK((calib.isocentre_in_base_mm - CameraCalibration().isocentre_in_base_mm).norm() == 0.0);
}

TEST_CASE("mm_per_px (thesis lambda) gives floor_distance_mm = lambda * sqrt(fx * fy)", "[calibration_file]") {
  TempDir dir;
  const std::string text =
      ReplaceLine(kOpenCvSampleYaml, "floor_distance_mm: 170.", "mm_per_px: 0.235");
  REQUIRE(LoadError(dir, text).empty());
  const CameraCalibration calib = optix::LoadCalibrationFile(dir.File("bad.yaml"));
  CHECK(calib.floor_distance_mm == Approx(0.235 * std::sqrt(722.473 * 724.568)).epsilon(1e-12));
  CHECK((calib.floor_normal_cam - Eigen::Vector3d::UnitZ()).norm() == 0.0);

  // lambda says "no tilt": a tilted normal with it is a contradiction, and so is giving both scales.
  const std::string tilted = text + "floor_normal_cam: [0.0, 0.05, 1.0]\n";
  const std::string tilted_error = LoadError(dir, tilted);
  CHECK_THAT(tilted_error, Catch::Contains("key 'mm_per_px'"));
  const std::string both = text + "floor_distance_mm: 170.\n";
  CHECK_THAT(LoadError(dir, both), Catch::Contains("key 'mm_per_px'") && Catch::Contains("not both"));
}

TEST_CASE("Optional keys are read: floor_normal_cam normalized, T_base_cam in degrees", "[calibration_file]") {
  TempDir dir;
  const std::string text = std::string(kOpenCvSampleYaml) +
                           "floor_normal_cam: [0.0, 0.0122, 0.9999]\n"
                           "T_base_cam: { x_mm: 10.0, y_mm: -400.0, yaw_deg: -90.0 }\n"
                           "isocentre_in_base_mm: [5.0, 800.0]\n";
  REQUIRE(LoadError(dir, text).empty());
  const CameraCalibration calib = optix::LoadCalibrationFile(dir.File("bad.yaml"));
  CHECK(calib.floor_normal_cam.norm() == Approx(1.0).epsilon(1e-15));
  CHECK(calib.floor_normal_cam.y() == Approx(0.0122 / std::hypot(0.0122, 0.9999)));
  CHECK(calib.T_base_cam.y_mm() == -400.0);
  CHECK(calib.T_base_cam.yaw_rad() == Approx(-optix::kPi / 2.0));
  CHECK(calib.isocentre_in_base_mm.x() == 5.0);
}

TEST_CASE("Missing keys: the error names the file and the key", "[calibration_file][errors]") {
  TempDir dir;
  const std::string path = dir.File("bad.yaml");
  struct Case {
    const char* remove;
    const char* key;
  };
  const Case cases[] = {
      {"image_width: 1288\n", "image_width"},
      {"image_height: 964\n", "image_height"},
      {"floor_distance_mm: 170.\n", "floor_distance_mm"},
  };
  for (const Case& c : cases) {
    const std::string error = LoadError(dir, ReplaceLine(kOpenCvSampleYaml, c.remove, ""));
    INFO(error);
    CHECK_THAT(error, Catch::StartsWith(path + ": ") && Catch::Contains(std::string("key '") + c.key + "'") &&
                          Catch::Contains("missing"));
  }
  std::string no_matrix = kOpenCvSampleYaml;
  no_matrix = ReplaceLine(no_matrix, "camera_matrix: !!opencv-matrix", "camera_matrix_old: !!opencv-matrix");
  CHECK_THAT(LoadError(dir, no_matrix), Catch::Contains("key 'camera_matrix': missing"));
  std::string no_distortion =
      ReplaceLine(kOpenCvSampleYaml, "distortion_coefficients: !!opencv-matrix", "distortion: !!opencv-matrix");
  CHECK_THAT(LoadError(dir, no_distortion), Catch::Contains("key 'distortion_coefficients': missing"));
  CHECK_THAT(LoadError(dir, std::string(kOpenCvSampleYaml) + "T_base_cam: { x_mm: 1.0, y_mm: 2.0 }\n"),
             Catch::Contains("key 'T_base_cam.yaw_deg': missing"));
}

TEST_CASE("Malformed keys: the error names the file and the key", "[calibration_file][errors]") {
  TempDir dir;
  const std::string path = dir.File("bad.yaml");
  struct Case {
    const char* old_line;
    const char* new_line;
    const char* key;
  };
  const Case cases[] = {
      {"image_width: 1288", "image_width: \"wide\"", "image_width"},
      {"image_width: 1288", "image_width: -1288", "image_width"},
      {"image_height: 964", "image_height: 964.5", "image_height"},
      {"floor_distance_mm: 170.", "floor_distance_mm: -170.", "floor_distance_mm"},
      {"floor_distance_mm: 170.", "floor_distance_mm: [170.]", "floor_distance_mm"},
      {"floor_distance_mm: 170.", "floor_distance_mm: 170.\nmm_per_px: 0", "mm_per_px"},
      {"   rows: 5\n   cols: 1", "   rows: 6\n   cols: 1", "distortion_coefficients"},
      {"   rows: 3\n   cols: 3\n   dt: d\n   data: [ 7.2", "   rows: 1\n   cols: 9\n   dt: d\n   data: [ 7.2",
       "camera_matrix"},
      {"floor_distance_mm: 170.", "floor_distance_mm: 170.\nfloor_normal_cam: [0.0, 1.0]", "floor_normal_cam"},
      {"floor_distance_mm: 170.", "floor_distance_mm: 170.\nfloor_normal_cam: [0.0, 0.0, -1.0]", "floor_normal_cam"},
      {"floor_distance_mm: 170.", "floor_distance_mm: 170.\nT_base_cam: [1, 2, 3]", "T_base_cam"},
      {"floor_distance_mm: 170.", "floor_distance_mm: 170.\nT_base_cam: { x_mm: a, y_mm: 0, yaw_deg: 0 }",
       "T_base_cam.x_mm"},
      {"floor_distance_mm: 170.", "floor_distance_mm: 170.\nisocentre_in_base_mm: [1.0, 2.0, 3.0]",
       "isocentre_in_base_mm"},
  };
  for (const Case& c : cases) {
    const std::string error = LoadError(dir, ReplaceLine(kOpenCvSampleYaml, c.old_line, c.new_line));
    INFO(c.new_line);
    INFO(error);
    CHECK_THAT(error, Catch::StartsWith(path + ": ") && Catch::Contains(std::string("key '") + c.key + "'"));
  }
}

TEST_CASE("Unreadable files: the error names the file", "[calibration_file][errors]") {
  TempDir dir;
  const std::string missing = dir.File("does_not_exist.yaml");
  CHECK_THROWS_WITH(optix::LoadCalibrationFile(missing), Catch::StartsWith(missing + ": "));
  const std::string path = dir.File("bad.yaml");
  CHECK_THAT(LoadError(dir, ""), Catch::StartsWith(path + ": ") && Catch::Contains("empty"));
  CHECK_THAT(LoadError(dir, "%YAML:1.0\n---\nimage_width: [1, 2\nimage_height: {\n"),
             Catch::StartsWith(path + ": not a valid OpenCV FileStorage file: line 4"));
  CHECK_THAT(LoadError(dir, "%YAML:1.0\n---\n- 1\n- 2\n"), Catch::StartsWith(path + ": "));
  // A ROS camera_info file handed to the native loader says what it is.
  CHECK_THAT(LoadError(dir, std::string("%YAML:1.0\n---\n") + kRosYaml + "floor_distance_mm: 170\n"),
             Catch::Contains("key 'camera_matrix'") && Catch::Contains("ROS"));
  CameraCalibration invalid = ThesisCalibration();
  invalid.floor_distance_mm = 0.0;
  CHECK_THROWS_AS(optix::SaveCalibrationFile(dir.File("x.yaml"), invalid), CalibrationError);
  CHECK_THROWS_WITH(optix::SaveCalibrationFile(dir.File("no_such_dir/x.yaml"), ThesisCalibration()),
                    Catch::Contains("no_such_dir/x.yaml"));
}

TEST_CASE("ROS camera_info import, floor keys from the mounting", "[calibration_file][ros]") {
  TempDir dir;
  const std::string path = dir.File("ros.yaml");
  WriteText(path, kRosYaml);
  optix::FloorMounting mounting;
  mounting.floor_distance_mm = 170.0;
  mounting.T_base_cam = optix::SE2::FromMmDeg(0.0, 250.0, 180.0);
  const CameraCalibration calib = optix::LoadRosCameraInfo(path, mounting);
  CameraCalibration expected = ThesisCalibration();
  expected.T_base_cam = mounting.T_base_cam;
  CheckSameCalibration(calib, expected);

  // The mounting may come from a side file holding only the floor keys, or use lambda.
  const std::string side = dir.File("floor.yaml");
  WriteText(side, "%YAML:1.0\n---\nmm_per_px: 0.2\nT_base_cam: { x_mm: 1., y_mm: 2., yaw_deg: 3. }\n");
  const optix::FloorMounting from_file = optix::LoadFloorMountingFile(side);
  const CameraCalibration with_side = optix::LoadRosCameraInfo(path, from_file);
  CHECK(with_side.floor_distance_mm == Approx(0.2 * std::sqrt(722.473 * 724.568)));
  CHECK(with_side.T_base_cam.yaw_deg() == Approx(3.0));
  WriteText(side, "%YAML:1.0\n---\nT_base_cam: { x_mm: 1., y_mm: 2., yaw_deg: 3. }\n");
  CHECK_THROWS_WITH(optix::LoadFloorMountingFile(side),
                    Catch::StartsWith(side + ": ") && Catch::Contains("key 'floor_distance_mm'"));
  CHECK_THROWS_WITH(optix::LoadRosCameraInfo(path, optix::FloorMounting()),
                    Catch::StartsWith(path + ": ") && Catch::Contains("floor_distance_mm"));
}

TEST_CASE("ROS camera_info round trip, block sequences and comments parse", "[calibration_file][ros]") {
  TempDir dir;
  CameraCalibration calib = ThesisCalibration();
  calib.camera_matrix(0, 1) = 0.25;  // skew survives
  const std::string path = dir.File("exported.yaml");
  optix::SaveRosCameraInfo(path, calib, "floor_cam");
  optix::FloorMounting mounting;
  mounting.floor_distance_mm = calib.floor_distance_mm;
  CheckSameCalibration(optix::LoadRosCameraInfo(path, mounting), calib);

  for (const std::vector<double>& d : {std::vector<double>{-0.3, 0.1, 0.001, -0.002, 0.01, 0.02, -0.01, 0.005},
                                       std::vector<double>{-0.3, 0.1, 0.001, -0.002}}) {
    calib.distortion_coefficients = d;
    optix::SaveRosCameraInfo(path, calib);
    const CameraCalibration loaded = optix::LoadRosCameraInfo(path, mounting);
    REQUIRE(loaded.distortion_coefficients.size() == (d.size() == 8 ? 8u : 5u));  // ROS plumb_bob has 5
    for (std::size_t i = 0; i < d.size(); ++i) CHECK(loaded.distortion_coefficients[i] == d[i]);
  }

  const std::string block = ReplaceLine(kRosYaml, "  data: [-0.385, 0.227, 0.0011, -0.000491, -0.0848]",
                                        "  data:  # k1 k2 p1 p2 k3\n    - -0.385\n    - 0.227\n    - 0.0011\n"
                                        "    - -0.000491\n    - '-0.0848'");
  REQUIRE(RosLoadError(dir, block).empty());
  CHECK(RosLoadError(dir, std::string("%YAML 1.1\n---\n") + kRosYaml + "...\n").empty());
}

TEST_CASE("ROS camera_info errors name the file and the key", "[calibration_file][ros][errors]") {
  TempDir dir;
  const std::string path = dir.File("bad_ros.yaml");
  struct Case {
    const char* old_line;
    const char* new_line;
    const char* key;
  };
  const Case cases[] = {
      {"image_width: 1288\n", "", "image_width"},
      {"image_height: 964", "image_height: tall", "image_height"},
      {"  cols: 5\n", "  cols: 4\n", "distortion_coefficients.data"},
      {"distortion_model: plumb_bob", "distortion_model: equidistant", "distortion_model"},
      {"distortion_model: plumb_bob", "distortion_model: rational_polynomial", "distortion_coefficients"},
      {"  data: [722.473, 0, 666.673,", "  data: [722.473, x, 666.673,", "camera_matrix.data"},
      {"camera_matrix:\n  rows: 3\n", "camera_matrix:\n", "camera_matrix.rows"},
      {"camera_matrix:", "camera_matrix: 5\nold_matrix:", "camera_matrix"},
  };
  for (const Case& c : cases) {
    const std::string error = RosLoadError(dir, ReplaceLine(kRosYaml, c.old_line, c.new_line));
    INFO(c.new_line);
    INFO(error);
    CHECK_THAT(error, Catch::StartsWith(path + ": ") && Catch::Contains(std::string("key '") + c.key + "'"));
  }
  // Syntax errors carry the line number.
  CHECK_THAT(RosLoadError(dir, "image_width: 1288\n  image_height: 964\n"),
             Catch::StartsWith(path + ": line 2"));
  CHECK_THAT(RosLoadError(dir, "image_width: 1288\ncamera_matrix:\n  data: [1, 2\n"),
             Catch::StartsWith(path + ": line 3") && Catch::Contains("unterminated"));
  CHECK_THAT(RosLoadError(dir, "image_width: 1288\nimage_width: 1288\n"), Catch::Contains("duplicate key"));
}

TEST_CASE("The committed thesis calibrations load", "[calibration_file][testdata]") {
  const CameraCalibration calib = optix::LoadCalibrationFile(std::string(OPTIX_TESTDATA_DIR) + "/thesis_calib.yaml");
  CheckSameCalibration(calib, ThesisCalibration());
  const CameraCalibration lambda =
      optix::LoadCalibrationFile(std::string(OPTIX_TESTDATA_DIR) + "/thesis_calib_lambda.yaml");
  CHECK(lambda.floor_distance_mm == Approx(0.137 * std::sqrt(722.473 * 724.568)));
  CHECK(lambda.floor_distance_mm == Approx(99.1).margin(0.05));
  CHECK((lambda.camera_matrix - calib.camera_matrix).norm() == 0.0);
}

TEST_CASE("A matrix header that disagrees with its data is refused before OpenCV allocates it",
          "[calibration_file][errors][fuzz]") {
  // Fuzz finding: 'rows: <byte 0xD7>' made cv::read(FileNode, Mat) allocate INT_MAX rows (out of memory under
  // ASan). The committed corpus file is that input.
  const std::string fuzz_input =
      std::string(OPTIX_TESTDATA_DIR) + "/../tests/fuzz/corpus/calibration/matrix_rows_not_a_number.yaml";
  CHECK_THROWS_WITH(optix::LoadCalibrationFile(fuzz_input),
                    Catch::StartsWith(fuzz_input + ": key 'distortion_coefficients': ") &&
                        Catch::Contains("'rows' and 'cols' must be integers"));
  // Fuzz finding: OpenCV's YAML parser let a standard (non-cv::Exception) exception escape on this input.
  const std::string fuzz_parser =
      std::string(OPTIX_TESTDATA_DIR) + "/../tests/fuzz/corpus/calibration/parser_standard_exception.yaml";
  CHECK_THROWS_AS(optix::LoadCalibrationFile(fuzz_parser), CalibrationError);
  CHECK_THROWS_WITH(optix::LoadCalibrationFile(fuzz_parser), Catch::StartsWith(fuzz_parser + ": "));
  TempDir dir;
  const std::string path = dir.File("bad.yaml");
  struct Case {
    const char* new_header;
    const char* problem;
  };
  const Case cases[] = {
      {"   rows: \xD7\n   cols: 1\n   dt: d", "must be integers"},
      {"   rows: 2147483647\n   cols: 1\n   dt: d", "out of range"},
      {"   rows: 100000\n   cols: 100000\n   dt: d", "out of range"},
      {"   rows: -5\n   cols: -1\n   dt: d", "out of range"},
      {"   rows: 5.5\n   cols: 1\n   dt: d", "must be integers"},
      {"   rows: 500\n   cols: 1\n   dt: d", "rows * cols = 500"},
      {"   rows: 5\n   cols: 1\n   dt: \"3d\"", "one channel"},
      {"   rows: 5\n   cols: 1\n   dt: q", "one channel"},
      {"   rows: 5\n   cols: 1\n   dt: [d]", "'dt'"},
  };
  for (const Case& c : cases) {
    const std::string error =
        LoadError(dir, ReplaceLine(kOpenCvSampleYaml, "   rows: 5\n   cols: 1\n   dt: d", c.new_header));
    INFO(c.new_header);
    CHECK_THAT(error, Catch::StartsWith(path + ": key 'distortion_coefficients': ") && Catch::Contains(c.problem));
  }
  // The same checks guard every matrix key.
  CHECK_THAT(LoadError(dir, ReplaceLine(kOpenCvSampleYaml, "   rows: 3\n   cols: 3", "   rows: x\n   cols: 3")),
             Catch::Contains("key 'camera_matrix'") && Catch::Contains("must be integers"));
}

TEST_CASE("format_version: written on save, absent means 1, a newer version is refused naming the file",
          "[calibration_file][errors][version]") {
  TempDir dir;
  const std::string saved = dir.File("calib.yaml");
  optix::SaveCalibrationFile(saved, ThesisCalibration());
  std::ifstream in(saved);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  CHECK_THAT(text, Catch::Contains("format_version: " + std::to_string(optix::kCalibrationFormatVersion) + "\n"));
  CheckSameCalibration(optix::LoadCalibrationFile(saved), ThesisCalibration());
  // Without the key (files written before it existed, OpenCV's sample): version 1.
  CHECK(LoadError(dir, kOpenCvSampleYaml).empty());
  const std::string path = dir.File("bad.yaml");
  const std::string header = "%YAML:1.0\n---\n";
  const std::string body = std::string(kOpenCvSampleYaml).substr(header.size());
  CHECK(LoadError(dir, header + "format_version: 1\n" + body).empty());
  CHECK(LoadError(dir, header + "format_version: 2\n" + body) ==
        path + ": written by a newer OPTIX (calibration format_version 2 > supported 1)");
  CHECK_THAT(LoadError(dir, header + "format_version: 0\n" + body),
             Catch::StartsWith(path + ": key 'format_version': must be >= 1"));
  CHECK_THAT(LoadError(dir, header + "format_version: one\n" + body),
             Catch::StartsWith(path + ": key 'format_version': expected an integer"));
}
