// Calibration files: OpenCV FileStorage YAML (native) and ROS camera_info YAML (import/export).
#include "optix/calibration_file.hpp"

#include "detail/mini_yaml.hpp"
#include "optix/atomic_file.hpp"

#include <opencv2/core.hpp>
#include <opencv2/core/persistence.hpp>

#include <cctype>
#include <cmath>
#include <sstream>
#include <string>
#include <vector>

namespace optix {
namespace {

[[noreturn]] void KeyError(const std::string& file, const std::string& key, const std::string& problem) {
  throw CalibrationError(file + ": key '" + key + "': " + problem);
}

std::string FirstLine(const std::string& s) {
  const std::string::size_type nl = s.find('\n');
  return nl == std::string::npos ? s : s.substr(0, nl);
}

// OpenCV's FileStorage parsers put "(<line>): <problem>" into the function name field of their exceptions.
std::string OpenCvMessage(const cv::Exception& e) {
  if (e.code == cv::Error::StsParseError && e.func.size() > 1 && e.func[0] == '(') {
    const std::string::size_type close = e.func.find("): ");
    if (close != std::string::npos) return "line " + e.func.substr(1, close - 1) + ": " + e.func.substr(close + 3);
  }
  return FirstLine(e.err);
}

std::string LowerExtension(const std::string& path) {
  const std::string::size_type dot = path.find_last_of('.');
  const std::string::size_type slash = path.find_last_of('/');
  if (dot == std::string::npos || (slash != std::string::npos && dot < slash)) return std::string();
  std::string ext = path.substr(dot);
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return ext;
}

// ---------------------------------------------------------------- OpenCV FileStorage readers

class StorageReader {
 public:
  explicit StorageReader(const std::string& path) : path_(path) {
    std::string text;
    try {
      text = ReadFileToString(path);
    } catch (const FileError& e) {
      throw CalibrationError(e.what());
    }
    if (text.find_first_not_of(" \t\r\n") == std::string::npos) throw CalibrationError(path + ": file is empty");
    try {
      storage_.open(text, cv::FileStorage::READ | cv::FileStorage::MEMORY);
    } catch (const cv::Exception& e) {
      throw CalibrationError(path + ": not a valid OpenCV FileStorage file: " + OpenCvMessage(e));
    } catch (const std::exception& e) {  // OpenCV's parser also lets standard exceptions through (fuzz finding)
      throw CalibrationError(path + ": not a valid OpenCV FileStorage file: " + FirstLine(e.what()));
    }
    if (!storage_.isOpened()) throw CalibrationError(path + ": not a valid OpenCV FileStorage file");
    if (!storage_.root().isMap()) throw CalibrationError(path + ": top level is not a map of keys");
  }

  const std::string& path() const { return path_; }

  bool Has(const std::string& key) const { return !storage_[key].empty() && !storage_[key].isNone(); }

  cv::FileNode Node(const std::string& key) const { return storage_[key]; }

  int ReadInt(const std::string& key) const {
    const cv::FileNode node = Required(key);
    if (node.isInt()) return static_cast<int>(node);
    if (node.isReal()) {
      const double value = static_cast<double>(node);
      if (std::isfinite(value) && value == std::floor(value) && std::abs(value) < 2e9) return static_cast<int>(value);
    }
    KeyError(path_, key, "expected an integer");
  }

  double ReadReal(const std::string& key) const { return ReadRealNode(Required(key), key); }

  double ReadRealNode(const cv::FileNode& node, const std::string& key) const {
    if (!node.isReal() && !node.isInt()) KeyError(path_, key, "expected a number");
    const double value = static_cast<double>(node);
    if (!std::isfinite(value)) KeyError(path_, key, "value is not finite");
    return value;
  }

  // An !!opencv-matrix or a plain sequence of numbers, returned row-major with its shape.
  std::vector<double> ReadMatrix(const std::string& key, int* rows, int* cols) const {
    const cv::FileNode node = Required(key);
    std::vector<double> values;
    if (node.isSeq()) {
      for (const cv::FileNode& item : node) values.push_back(ReadRealNode(item, key));
      *rows = static_cast<int>(values.size());
      *cols = 1;
      return values;
    }
    if (!node.isMap() || node["data"].empty()) KeyError(path_, key, "expected an !!opencv-matrix or a sequence");
    if (node["dt"].empty()) {
      KeyError(path_, key,
               "matrix has no 'dt' (this looks like a ROS camera_info file: import it as ROS camera_info)");
    }
    CheckMatrixHeader(node, key);
    cv::Mat mat;
    try {
      node >> mat;
    } catch (const cv::Exception& e) {
      KeyError(path_, key, "malformed matrix: " + OpenCvMessage(e));
    } catch (const std::exception& e) {
      KeyError(path_, key, "malformed matrix: " + FirstLine(e.what()));
    }
    if (mat.empty() && (node["rows"].empty() || static_cast<int>(node["rows"]) != 0)) {
      KeyError(path_, key, "malformed matrix");
    }
    if (mat.channels() != 1) KeyError(path_, key, "matrix must have one channel");
    mat.convertTo(mat, CV_64F);
    *rows = mat.rows;
    *cols = mat.cols;
    for (int r = 0; r < mat.rows; ++r) {
      for (int c = 0; c < mat.cols; ++c) {
        const double value = mat.at<double>(r, c);
        if (!std::isfinite(value)) KeyError(path_, key, "value is not finite");
        values.push_back(value);
      }
    }
    return values;
  }

  // OpenCV's cv::read(FileNode, Mat) allocates rows x cols before it compares that with the data (and takes a
  // non-numeric 'rows' as INT_MAX), so a corrupt header would allocate gigabytes: check it against the data first.
  void CheckMatrixHeader(const cv::FileNode& node, const std::string& key) const {
    const cv::FileNode rows = node["rows"], cols = node["cols"], dt = node["dt"], data = node["data"];
    if (!rows.isInt() || !cols.isInt()) KeyError(path_, key, "matrix 'rows' and 'cols' must be integers");
    const int r = static_cast<int>(rows), c = static_cast<int>(cols);
    if (r < 0 || c < 0 || r > kMaxMatrixSide || c > kMaxMatrixSide) {
      KeyError(path_, key, "matrix size " + std::to_string(r) + "x" + std::to_string(c) + " out of range (0.." +
                               std::to_string(kMaxMatrixSide) + ")");
    }
    if (!dt.isString()) KeyError(path_, key, "matrix 'dt' must be a type such as d or f");
    const std::string type = static_cast<std::string>(dt);
    if (type.size() != 1 || std::string("ucwsifd").find(type[0]) == std::string::npos) {
      KeyError(path_, key, "matrix must have one channel of type u, c, w, s, i, f or d (dt: '" + type + "')");
    }
    if (!data.isSeq() || data.size() != static_cast<std::size_t>(r) * static_cast<std::size_t>(c)) {
      KeyError(path_, key, "matrix 'data' must hold rows * cols = " + std::to_string(r * c) + " numbers");
    }
  }

  static constexpr int kMaxMatrixSide = 1000;

  std::vector<double> ReadVector(const std::string& key, std::size_t expected_size) const {
    int rows = 0, cols = 0;
    std::vector<double> values = ReadMatrix(key, &rows, &cols);
    if (values.size() != expected_size || (rows != 1 && cols != 1)) {
      KeyError(path_, key, "expected " + std::to_string(expected_size) + " numbers");
    }
    return values;
  }

 private:
  cv::FileNode Required(const std::string& key) const {
    const cv::FileNode node = storage_[key];
    if (node.empty() || node.isNone()) KeyError(path_, key, "missing");
    return node;
  }

  std::string path_;
  cv::FileStorage storage_;
};

FloorMounting ReadFloorMounting(const StorageReader& reader) {
  FloorMounting mounting;
  const bool has_distance = reader.Has("floor_distance_mm");
  const bool has_scale = reader.Has("mm_per_px");
  if (!has_distance && !has_scale) KeyError(reader.path(), "floor_distance_mm", "missing (give it or 'mm_per_px')");
  if (has_distance && has_scale) {
    KeyError(reader.path(), "mm_per_px", "give either 'floor_distance_mm' or 'mm_per_px', not both");
  }
  if (has_distance) {
    mounting.floor_distance_mm = reader.ReadReal("floor_distance_mm");
    if (mounting.floor_distance_mm <= 0.0) KeyError(reader.path(), "floor_distance_mm", "must be > 0");
  } else {
    mounting.mm_per_px = reader.ReadReal("mm_per_px");
    if (mounting.mm_per_px <= 0.0) KeyError(reader.path(), "mm_per_px", "must be > 0");
  }
  if (reader.Has("floor_normal_cam")) {
    const std::vector<double> n = reader.ReadVector("floor_normal_cam", 3);
    mounting.floor_normal_cam = Eigen::Vector3d(n[0], n[1], n[2]);
  }
  if (reader.Has("T_base_cam")) {
    const cv::FileNode node = reader.Node("T_base_cam");
    if (!node.isMap()) KeyError(reader.path(), "T_base_cam", "expected a map { x_mm, y_mm, yaw_deg }");
    double values[3] = {0.0, 0.0, 0.0};
    const char* names[3] = {"x_mm", "y_mm", "yaw_deg"};
    for (int i = 0; i < 3; ++i) {
      const std::string key = std::string("T_base_cam.") + names[i];
      const cv::FileNode child = node[names[i]];
      if (child.empty() || child.isNone()) KeyError(reader.path(), key, "missing");
      values[i] = reader.ReadRealNode(child, key);
    }
    mounting.T_base_cam = SE2::FromMmDeg(values[0], values[1], values[2]);
  }
  if (reader.Has("isocentre_in_base_mm")) {
    const std::vector<double> p = reader.ReadVector("isocentre_in_base_mm", 2);
    mounting.isocentre_in_base_mm = Eigen::Vector2d(p[0], p[1]);
  }
  return mounting;
}

void Validate(const std::string& path, const CameraCalibration& calibration) {
  std::string error;
  if (!calibration.IsValid(&error)) throw CalibrationError(path + ": invalid calibration: " + error);
}

void CheckDistortionCount(const std::string& path, const std::string& key, std::size_t count) {
  if (count != 0 && count != 4 && count != 5 && count != 8) {
    KeyError(path, key, "expected 4, 5 or 8 coefficients, got " + std::to_string(count));
  }
}

// ---------------------------------------------------------------- ROS camera_info readers

const detail::YamlNode& RosRequired(const std::string& path, const detail::YamlNode& parent, const std::string& key,
                                    const std::string& full_key) {
  const detail::YamlNode* node = parent.Find(key);
  if (node == nullptr || node->kind == detail::YamlNode::Kind::kNull) KeyError(path, full_key, "missing");
  return *node;
}

double RosNumber(const std::string& path, const detail::YamlNode& node, const std::string& key) {
  if (node.kind != detail::YamlNode::Kind::kScalar) KeyError(path, key, "expected a number");
  const char* begin = node.scalar.c_str();
  char* end = nullptr;
  const double value = std::strtod(begin, &end);
  if (end == begin || *end != '\0' || !std::isfinite(value)) {
    KeyError(path, key, "expected a number, got '" + node.scalar + "'");
  }
  return value;
}

int RosInt(const std::string& path, const detail::YamlNode& node, const std::string& key) {
  const double value = RosNumber(path, node, key);
  if (value != std::floor(value) || std::abs(value) > 2e9) KeyError(path, key, "expected an integer");
  return static_cast<int>(value);
}

std::vector<double> RosMatrix(const std::string& path, const detail::YamlNode& root, const std::string& key,
                              int* rows, int* cols) {
  const detail::YamlNode& node = RosRequired(path, root, key, key);
  if (node.kind != detail::YamlNode::Kind::kMap) KeyError(path, key, "expected a map { rows, cols, data }");
  *rows = RosInt(path, RosRequired(path, node, "rows", key + ".rows"), key + ".rows");
  *cols = RosInt(path, RosRequired(path, node, "cols", key + ".cols"), key + ".cols");
  const detail::YamlNode* data = node.Find("data");
  if (data == nullptr) KeyError(path, key + ".data", "missing");
  std::vector<double> values;
  if (data->kind == detail::YamlNode::Kind::kSequence) {
    for (const detail::YamlNode& item : data->items) values.push_back(RosNumber(path, item, key + ".data"));
  } else if (data->kind != detail::YamlNode::Kind::kNull) {
    KeyError(path, key + ".data", "expected a sequence of numbers");
  }
  if (*rows < 0 || *cols < 0 || static_cast<std::size_t>(*rows) * static_cast<std::size_t>(*cols) != values.size()) {
    KeyError(path, key + ".data",
             "has " + std::to_string(values.size()) + " values, rows * cols = " + std::to_string(*rows * *cols));
  }
  return values;
}

std::string RosList(const std::vector<double>& values) {
  std::string out = "[";
  for (std::size_t i = 0; i < values.size(); ++i) {
    if (i > 0) out += ", ";
    out += detail::FormatDouble(values[i]);
  }
  return out + "]";
}

}  // namespace

void ApplyFloorMounting(const FloorMounting& mounting, const std::string& source_name,
                        CameraCalibration* calibration) {
  const double fx = calibration->camera_matrix(0, 0), fy = calibration->camera_matrix(1, 1);
  if (!mounting.floor_normal_cam.allFinite() || mounting.floor_normal_cam.norm() < 1e-9) {
    KeyError(source_name, "floor_normal_cam", "must be a finite, non-zero vector");
  }
  const Eigen::Vector3d normal = mounting.floor_normal_cam.normalized();
  if (normal.z() <= 0.0) KeyError(source_name, "floor_normal_cam", "must point toward the floor (z > 0)");
  if (mounting.floor_distance_mm > 0.0 && std::isfinite(mounting.floor_distance_mm)) {
    calibration->floor_distance_mm = mounting.floor_distance_mm;
  } else if (mounting.mm_per_px > 0.0 && std::isfinite(mounting.mm_per_px)) {
    if ((normal - Eigen::Vector3d::UnitZ()).norm() > 1e-12) {
      KeyError(source_name, "mm_per_px", "implies an untilted camera; give floor_distance_mm with floor_normal_cam");
    }
    if (!(fx > 0.0 && fy > 0.0)) KeyError(source_name, "camera_matrix", "fx and fy must be > 0");
    // A straight-down camera at distance d sees lambda = d / f mm per pixel at the centre (thesis section 2.2.3.2).
    calibration->floor_distance_mm = mounting.mm_per_px * std::sqrt(fx * fy);
  } else {
    KeyError(source_name, "floor_distance_mm", "missing or not > 0 (give it or 'mm_per_px')");
  }
  if (!mounting.T_base_cam.IsFinite()) KeyError(source_name, "T_base_cam", "not finite");
  if (!mounting.isocentre_in_base_mm.allFinite()) KeyError(source_name, "isocentre_in_base_mm", "not finite");
  calibration->floor_normal_cam = normal;
  calibration->T_base_cam = mounting.T_base_cam;
  calibration->isocentre_in_base_mm = mounting.isocentre_in_base_mm;
}

CameraCalibration LoadCalibrationFile(const std::string& path) {
  const StorageReader reader(path);
  if (reader.Has("format_version")) {  // absent: version 1 (files written before the key existed)
    const int version = reader.ReadInt("format_version");
    if (version > kCalibrationFormatVersion) {
      throw CalibrationError(path + ": written by a newer OPTIX (calibration format_version " +
                             std::to_string(version) + " > supported " +
                             std::to_string(kCalibrationFormatVersion) + ")");
    }
    if (version < 1) KeyError(path, "format_version", "must be >= 1");
  }
  CameraCalibration calibration;
  calibration.image_width = reader.ReadInt("image_width");
  if (calibration.image_width <= 0) KeyError(path, "image_width", "must be > 0");
  calibration.image_height = reader.ReadInt("image_height");
  if (calibration.image_height <= 0) KeyError(path, "image_height", "must be > 0");

  int rows = 0, cols = 0;
  const std::vector<double> k = reader.ReadMatrix("camera_matrix", &rows, &cols);
  if (rows != 3 || cols != 3) KeyError(path, "camera_matrix", "expected a 3x3 matrix");
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) calibration.camera_matrix(r, c) = k[static_cast<std::size_t>(3 * r + c)];
  }
  if (!(calibration.camera_matrix(0, 0) > 0.0) || !(calibration.camera_matrix(1, 1) > 0.0)) {
    KeyError(path, "camera_matrix", "fx and fy must be > 0");
  }
  if (calibration.camera_matrix(1, 0) != 0.0 || calibration.camera_matrix(2, 0) != 0.0 ||
      calibration.camera_matrix(2, 1) != 0.0 || calibration.camera_matrix(2, 2) != 1.0) {
    KeyError(path, "camera_matrix", "expected the form [fx s cx; 0 fy cy; 0 0 1]");
  }

  if (reader.Has("distortion_coefficients")) {
    calibration.distortion_coefficients = reader.ReadMatrix("distortion_coefficients", &rows, &cols);
    if (rows != 1 && cols != 1 && !calibration.distortion_coefficients.empty()) {
      KeyError(path, "distortion_coefficients", "expected a row or column vector");
    }
    CheckDistortionCount(path, "distortion_coefficients", calibration.distortion_coefficients.size());
  } else {
    KeyError(path, "distortion_coefficients", "missing");
  }
  if (reader.Has("avg_reprojection_error")) {
    calibration.avg_reprojection_error_px = reader.ReadReal("avg_reprojection_error");
  }
  ApplyFloorMounting(ReadFloorMounting(reader), path, &calibration);
  Validate(path, calibration);
  return calibration;
}

namespace {

// The rules of CalibrationFileExtras (calibration_file.hpp).
void ValidateExtras(const std::string& path, const CalibrationFileExtras& extras) {
  static const char* const kNativeKeys[] = {"format_version", "image_width", "image_height", "camera_matrix",
                                            "distortion_coefficients", "avg_reprojection_error",
                                            "floor_distance_mm", "mm_per_px", "floor_normal_cam", "T_base_cam",
                                            "isocentre_in_base_mm"};
  std::vector<std::string> keys;
  for (const auto& map : extras.real_maps) keys.push_back(map.key);
  for (const auto& entry : extras.integers) keys.push_back(entry.first);
  auto valid_name = [](const std::string& name) {
    if (name.empty() || !std::isalpha(static_cast<unsigned char>(name[0]))) return false;
    for (const char ch : name) {
      if (!std::isalnum(static_cast<unsigned char>(ch)) && ch != '_') return false;
    }
    return true;
  };
  for (std::size_t i = 0; i < keys.size(); ++i) {
    const std::string& key = keys[i];
    if (!valid_name(key)) throw CalibrationError(path + ": extra key '" + key + "': not a valid key name");
    for (const char* native : kNativeKeys) {
      if (key == native) throw CalibrationError(path + ": extra key '" + key + "': is a calibration key");
    }
    for (std::size_t j = 0; j < i; ++j) {
      if (keys[j] == key) throw CalibrationError(path + ": extra key '" + key + "': given twice");
    }
  }
  for (const auto& map : extras.real_maps) {
    for (std::size_t i = 0; i < map.entries.size(); ++i) {
      if (!valid_name(map.entries[i].first)) {
        throw CalibrationError(path + ": extra key '" + map.key + "': entry '" + map.entries[i].first +
                               "': not a valid key name");
      }
      for (std::size_t j = 0; j < i; ++j) {
        if (map.entries[j].first == map.entries[i].first) {
          throw CalibrationError(path + ": extra key '" + map.key + "': entry '" + map.entries[i].first +
                                 "': given twice");
        }
      }
    }
  }
}

}  // namespace

void SaveCalibrationFile(const std::string& path, const CameraCalibration& calibration) {
  SaveCalibrationFile(path, calibration, CalibrationFileExtras{});
}

void SaveCalibrationFile(const std::string& path, const CameraCalibration& calibration,
                         const CalibrationFileExtras& extras) {
  Validate(path, calibration);
  ValidateExtras(path, extras);
  const std::string ext = LowerExtension(path);
  const std::string format = ext == ".xml" ? ".xml" : ext == ".json" ? ".json" : ".yaml";
  std::string text;
  try {
    cv::FileStorage fs(format, cv::FileStorage::WRITE | cv::FileStorage::MEMORY);
    if (format == ".yaml") fs.writeComment("OPTIX camera calibration (docs/conventions.md); mm and degrees.");
    fs << "format_version" << kCalibrationFormatVersion;
    fs << "image_width" << calibration.image_width;
    fs << "image_height" << calibration.image_height;
    cv::Mat k(3, 3, CV_64F);
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) k.at<double>(r, c) = calibration.camera_matrix(r, c);
    }
    fs << "camera_matrix" << k;
    cv::Mat d(static_cast<int>(calibration.distortion_coefficients.size()), 1, CV_64F);
    for (std::size_t i = 0; i < calibration.distortion_coefficients.size(); ++i) {
      d.at<double>(static_cast<int>(i), 0) = calibration.distortion_coefficients[i];
    }
    fs << "distortion_coefficients" << d;
    if (calibration.avg_reprojection_error_px >= 0.0) {
      fs << "avg_reprojection_error" << calibration.avg_reprojection_error_px;
    }
    fs << "floor_distance_mm" << calibration.floor_distance_mm;
    fs << "floor_normal_cam" << "[" << calibration.floor_normal_cam.x() << calibration.floor_normal_cam.y()
       << calibration.floor_normal_cam.z() << "]";
    fs << "T_base_cam" << "{" << "x_mm" << calibration.T_base_cam.x_mm() << "y_mm" << calibration.T_base_cam.y_mm()
       << "yaw_deg" << calibration.T_base_cam.yaw_deg() << "}";
    fs << "isocentre_in_base_mm" << "[" << calibration.isocentre_in_base_mm.x()
       << calibration.isocentre_in_base_mm.y() << "]";
    for (const auto& map : extras.real_maps) {
      fs << map.key << "{";
      for (const auto& entry : map.entries) fs << entry.first << entry.second;
      fs << "}";
    }
    for (const auto& entry : extras.integers) fs << entry.first << entry.second;
    text = fs.releaseAndGetString();
  } catch (const cv::Exception& e) {
    throw CalibrationError(path + ": cannot serialize: " + OpenCvMessage(e));
  }
  try {
    WriteFileAtomically(path, text);
  } catch (const FileError& e) {
    throw CalibrationError(e.what());
  }
}

FloorMounting LoadFloorMountingFile(const std::string& path) { return ReadFloorMounting(StorageReader(path)); }

CameraCalibration LoadRosCameraInfo(const std::string& path, const FloorMounting& mounting) {
  std::string text;
  try {
    text = ReadFileToString(path);
  } catch (const FileError& e) {
    throw CalibrationError(e.what());
  }
  detail::YamlNode root;
  try {
    root = detail::ParseYaml(text);
  } catch (const detail::YamlError& e) {
    throw CalibrationError(path + ": " + e.what());
  }
  if (root.kind != detail::YamlNode::Kind::kMap) throw CalibrationError(path + ": top level is not a map of keys");

  CameraCalibration calibration;
  calibration.image_width = RosInt(path, RosRequired(path, root, "image_width", "image_width"), "image_width");
  if (calibration.image_width <= 0) KeyError(path, "image_width", "must be > 0");
  calibration.image_height = RosInt(path, RosRequired(path, root, "image_height", "image_height"), "image_height");
  if (calibration.image_height <= 0) KeyError(path, "image_height", "must be > 0");

  int rows = 0, cols = 0;
  const std::vector<double> k = RosMatrix(path, root, "camera_matrix", &rows, &cols);
  if (rows != 3 || cols != 3) KeyError(path, "camera_matrix", "expected rows: 3 and cols: 3");
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) calibration.camera_matrix(r, c) = k[static_cast<std::size_t>(3 * r + c)];
  }
  if (!(calibration.camera_matrix(0, 0) > 0.0) || !(calibration.camera_matrix(1, 1) > 0.0)) {
    KeyError(path, "camera_matrix", "fx and fy must be > 0");
  }

  calibration.distortion_coefficients = RosMatrix(path, root, "distortion_coefficients", &rows, &cols);
  CheckDistortionCount(path, "distortion_coefficients", calibration.distortion_coefficients.size());
  if (const detail::YamlNode* model = root.Find("distortion_model")) {
    if (model->kind != detail::YamlNode::Kind::kScalar) KeyError(path, "distortion_model", "expected a string");
    const std::size_t n = calibration.distortion_coefficients.size();
    if (model->scalar == "plumb_bob") {
      if (n != 0 && n != 4 && n != 5) KeyError(path, "distortion_coefficients", "plumb_bob needs 5 coefficients");
    } else if (model->scalar == "rational_polynomial") {
      if (n != 8) KeyError(path, "distortion_coefficients", "rational_polynomial needs 8 coefficients");
    } else {
      KeyError(path, "distortion_model", "unsupported model '" + model->scalar + "' (plumb_bob, rational_polynomial)");
    }
  }
  ApplyFloorMounting(mounting, path, &calibration);
  Validate(path, calibration);
  return calibration;
}

void SaveRosCameraInfo(const std::string& path, const CameraCalibration& calibration,
                       const std::string& camera_name) {
  Validate(path, calibration);
  std::vector<double> d = calibration.distortion_coefficients;
  if (d.empty() || d.size() == 4) d.resize(5, 0.0);
  const Eigen::Matrix3d& k = calibration.camera_matrix;
  std::ostringstream out;
  out << "image_width: " << calibration.image_width << "\n";
  out << "image_height: " << calibration.image_height << "\n";
  out << "camera_name: " << camera_name << "\n";
  out << "camera_matrix:\n  rows: 3\n  cols: 3\n  data: "
      << RosList({k(0, 0), k(0, 1), k(0, 2), k(1, 0), k(1, 1), k(1, 2), k(2, 0), k(2, 1), k(2, 2)}) << "\n";
  out << "distortion_model: " << (d.size() == 8 ? "rational_polynomial" : "plumb_bob") << "\n";
  out << "distortion_coefficients:\n  rows: 1\n  cols: " << d.size() << "\n  data: " << RosList(d) << "\n";
  out << "rectification_matrix:\n  rows: 3\n  cols: 3\n  data: " << RosList({1, 0, 0, 0, 1, 0, 0, 0, 1}) << "\n";
  out << "projection_matrix:\n  rows: 3\n  cols: 4\n  data: "
      << RosList({k(0, 0), k(0, 1), k(0, 2), 0, k(1, 0), k(1, 1), k(1, 2), 0, 0, 0, 1, 0}) << "\n";
  try {
    WriteFileAtomically(path, out.str());
  } catch (const FileError& e) {
    throw CalibrationError(e.what());
  }
}

}  // namespace optix
