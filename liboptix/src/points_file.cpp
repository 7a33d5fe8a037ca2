#include "optix/points_file.hpp"

#include "detail/base64.hpp"
#include "optix/atomic_file.hpp"

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <set>
#include <sstream>

namespace optix {
namespace {

using nlohmann::json;

const char kFormatTag[] = "optix-points";

json PoseToJson(const SE2& T) { return json{{"x_mm", T.x_mm()}, {"y_mm", T.y_mm()}, {"yaw_deg", T.yaw_deg()}}; }

std::string PointsBlob(const std::vector<Eigen::Vector2f>& points) {
  std::string bytes(points.size() * 8, '\0');
  for (std::size_t i = 0; i < points.size(); ++i) {
    const float xy[2] = {points[i].x(), points[i].y()};
    std::memcpy(&bytes[i * 8], xy, 8);  // little-endian hosts only (x86-64, AArch64)
  }
  return detail::Base64Encode(bytes);
}

std::string DescriptorBlob(const cv::Mat& descriptors) {
  if (descriptors.empty()) return std::string();
  const cv::Mat continuous = descriptors.isContinuous() ? descriptors : descriptors.clone();
  return detail::Base64Encode(
      std::string(reinterpret_cast<const char*>(continuous.data), continuous.total() * continuous.elemSize()));
}

json FeaturesToJson(const std::vector<Eigen::Vector2f>& points, const cv::Mat& descriptors) {
  return json{{"count", points.size()}, {"points", PointsBlob(points)}, {"descriptors", DescriptorBlob(descriptors)}};
}

// Reader with context for one-line errors.
class Reader {
 public:
  explicit Reader(std::string source) : source_(std::move(source)) {}

  [[noreturn]] void Fail(const std::string& what) const {
    throw PointsFileError("points file '" + source_ + "': " + what);
  }

  const json& Field(const json& object, const char* key, const std::string& where) const {
    if (!object.is_object()) Fail(where + " is not an object");
    auto it = object.find(key);
    if (it == object.end()) Fail(where + " lacks \"" + key + "\"");
    return *it;
  }
  double Number(const json& object, const char* key, const std::string& where) const {
    const json& v = Field(object, key, where);
    if (!v.is_number()) Fail(where + "." + key + " is not a number");
    const double d = v.get<double>();
    if (!std::isfinite(d)) Fail(where + "." + key + " is not finite");
    return d;
  }
  std::int64_t Integer(const json& object, const char* key, const std::string& where) const {
    const json& v = Field(object, key, where);
    if (!v.is_number_integer()) Fail(where + "." + key + " is not an integer");
    return v.get<std::int64_t>();
  }
  std::string String(const json& object, const char* key, const std::string& where) const {
    const json& v = Field(object, key, where);
    if (!v.is_string()) Fail(where + "." + key + " is not a string");
    return v.get<std::string>();
  }
  SE2 Pose(const json& object, const char* key, const std::string& where) const {
    const json& p = Field(object, key, where);
    const std::string w = where + "." + key;
    return SE2::FromMmDeg(Number(p, "x_mm", w), Number(p, "y_mm", w), Number(p, "yaw_deg", w));
  }
  void Features(const json& object, const std::string& where, std::vector<Eigen::Vector2f>* points,
                cv::Mat* descriptors) const {
    const json& f = Field(object, "features", where);
    const std::string w = where + ".features";
    const std::int64_t count = Integer(f, "count", w);
    if (count < 0 || count > 10000000) Fail(w + ".count is out of range");
    std::string point_bytes, descriptor_bytes;
    if (!detail::Base64Decode(String(f, "points", w), &point_bytes)) Fail(w + ".points is not valid base64");
    if (!detail::Base64Decode(String(f, "descriptors", w), &descriptor_bytes))
      Fail(w + ".descriptors is not valid base64");
    if (point_bytes.size() != static_cast<std::size_t>(count) * 8)
      Fail(w + ".points holds " + std::to_string(point_bytes.size()) + " bytes, expected " + std::to_string(count * 8));
    if (descriptor_bytes.size() != static_cast<std::size_t>(count) * 32)
      Fail(w + ".descriptors holds " + std::to_string(descriptor_bytes.size()) + " bytes, expected " +
           std::to_string(count * 32));
    points->resize(static_cast<std::size_t>(count));
    for (std::int64_t i = 0; i < count; ++i) {
      float xy[2];
      std::memcpy(xy, &point_bytes[static_cast<std::size_t>(i) * 8], 8);
      if (!std::isfinite(xy[0]) || !std::isfinite(xy[1])) Fail(w + ".points holds a non-finite value");
      (*points)[static_cast<std::size_t>(i)] = Eigen::Vector2f(xy[0], xy[1]);
    }
    *descriptors = cv::Mat(static_cast<int>(count), 32, CV_8U);
    if (count > 0) std::memcpy(descriptors->data, descriptor_bytes.data(), descriptor_bytes.size());
  }

 private:
  std::string source_;
};

std::string FormatDouble(double v) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.6e", v == 0.0 ? 0.0 : v);  // -0 and 0 print alike
  return buffer;
}

}  // namespace

std::string CalibrationFingerprint(const CameraCalibration& c) {
  std::ostringstream text;
  text << c.image_width << ' ' << c.image_height;
  for (int r = 0; r < 3; ++r)
    for (int k = 0; k < 3; ++k) text << ' ' << FormatDouble(c.camera_matrix(r, k));
  text << " d";
  for (double d : c.distortion_coefficients) text << ' ' << FormatDouble(d);
  text << " f " << FormatDouble(c.floor_distance_mm);
  for (int k = 0; k < 3; ++k) text << ' ' << FormatDouble(c.floor_normal_cam[k]);
  text << " m " << FormatDouble(c.T_base_cam.x_mm()) << ' ' << FormatDouble(c.T_base_cam.y_mm()) << ' '
       << FormatDouble(c.T_base_cam.yaw_rad());
  return detail::Hex64(detail::Fnv1a64(text.str()));
}

std::string SerializePointsFile(const PointsFileContents& contents) {
  json saved = json::array();
  for (const SavedPosition& s : contents.saved_positions) {
    saved.push_back(json{{"name", s.name},
                         {"T_world_base", PoseToJson(s.T_world_base)},
                         {"keyframe_id", s.keyframe_id},
                         {"t_ns", s.t_ns},
                         {"features", FeaturesToJson(s.points_cam_mm, s.descriptors)}});
  }
  json keyframes = json::array();
  for (const Keyframe& k : contents.keyframes) {
    keyframes.push_back(json{{"id", k.id},
                             {"segment", k.segment},
                             {"T_world_base", PoseToJson(k.T_world_base)},
                             {"T_odom_base", PoseToJson(k.T_odom_base)},
                             {"t_ns", k.t_ns},
                             {"features", FeaturesToJson(k.points_cam_mm, k.descriptors)}});
  }
  json edges = json::array();
  for (const PoseGraphEdge& e : contents.edges) {
    edges.push_back(json{{"from", e.from_id},
                         {"to", e.to_id},
                         {"T_from_to", PoseToJson(e.T_from_to)},
                         {"sigma_translation_mm", e.sigma_translation_mm},
                         {"sigma_yaw_deg", RadToDeg(e.sigma_yaw_rad)},
                         {"loop", e.is_loop}});
  }
  json body{{"saved_positions", saved},
            {"keyframes", keyframes},
            {"edges", edges},
            {"active_target", contents.active_target},
            {"next_segment", contents.next_segment}};
  const std::string body_text = body.dump();
  json root{{"format", kFormatTag},
            {"version", kPointsFileVersion},
            {"calibration", contents.calibration_fingerprint},
            {"checksum", detail::Hex64(detail::Fnv1a64(body_text))},
            {"body", std::move(body)}};
  return root.dump(1) + "\n";
}

PointsFileContents ParsePointsFile(const std::string& text, const std::string& source,
                                   const std::string& expected_calibration_fingerprint) {
  Reader r(source);
  if (text.empty()) r.Fail("file is empty");
  json root;
  try {
    root = json::parse(text);
  } catch (const json::parse_error& e) {
    r.Fail(std::string("not valid JSON (truncated or corrupt): byte ") + std::to_string(e.byte));
  } catch (const json::exception& e) {
    // e.g. out_of_range for a number that overflows a double (found by fuzz_points_file).
    r.Fail(std::string("not valid JSON: ") + e.what());
  }
  if (!root.is_object()) r.Fail("top level is not a JSON object");
  if (!root.contains("format") || !root["format"].is_string() || root["format"].get<std::string>() != kFormatTag)
    r.Fail(std::string("not an OPTIX points file (\"format\" is not \"") + kFormatTag + "\")");
  const std::int64_t version = r.Integer(root, "version", "file");
  if (version > kPointsFileVersion)
    r.Fail("written by a newer OPTIX (version " + std::to_string(version) + " > supported " +
           std::to_string(kPointsFileVersion) + ")");
  if (version < 1) r.Fail("invalid version " + std::to_string(version));
  PointsFileContents contents;
  contents.calibration_fingerprint = r.String(root, "calibration", "file");
  const std::string checksum = r.String(root, "checksum", "file");
  const json& body = r.Field(root, "body", "file");
  if (detail::Hex64(detail::Fnv1a64(body.dump())) != checksum) r.Fail("checksum mismatch (file is corrupt)");
  if (!expected_calibration_fingerprint.empty() && contents.calibration_fingerprint != expected_calibration_fingerprint)
    r.Fail("recorded with another calibration (fingerprint " + contents.calibration_fingerprint + ", current " +
           expected_calibration_fingerprint + ")");

  contents.active_target = r.String(body, "active_target", "body");
  contents.next_segment = static_cast<int>(r.Integer(body, "next_segment", "body"));
  std::set<int> keyframe_ids;
  const json& keyframes = r.Field(body, "keyframes", "body");
  if (!keyframes.is_array()) r.Fail("body.keyframes is not an array");
  for (std::size_t i = 0; i < keyframes.size(); ++i) {
    const std::string where = "keyframes[" + std::to_string(i) + "]";
    Keyframe k;
    k.id = static_cast<int>(r.Integer(keyframes[i], "id", where));
    if (k.id < 0 || !keyframe_ids.insert(k.id).second) r.Fail(where + ".id is negative or repeated");
    k.segment = static_cast<int>(r.Integer(keyframes[i], "segment", where));
    k.T_world_base = r.Pose(keyframes[i], "T_world_base", where);
    k.T_odom_base = r.Pose(keyframes[i], "T_odom_base", where);
    k.t_ns = r.Integer(keyframes[i], "t_ns", where);
    r.Features(keyframes[i], where, &k.points_cam_mm, &k.descriptors);
    contents.keyframes.push_back(std::move(k));
  }
  const json& edges = r.Field(body, "edges", "body");
  if (!edges.is_array()) r.Fail("body.edges is not an array");
  for (std::size_t i = 0; i < edges.size(); ++i) {
    const std::string where = "edges[" + std::to_string(i) + "]";
    PoseGraphEdge e;
    e.from_id = static_cast<int>(r.Integer(edges[i], "from", where));
    e.to_id = static_cast<int>(r.Integer(edges[i], "to", where));
    if (!keyframe_ids.count(e.from_id) || !keyframe_ids.count(e.to_id) || e.from_id == e.to_id)
      r.Fail(where + " does not join two distinct keyframes of the file");
    e.T_from_to = r.Pose(edges[i], "T_from_to", where);
    e.sigma_translation_mm = r.Number(edges[i], "sigma_translation_mm", where);
    e.sigma_yaw_rad = DegToRad(r.Number(edges[i], "sigma_yaw_deg", where));
    if (!(e.sigma_translation_mm > 0.0 && e.sigma_yaw_rad > 0.0)) r.Fail(where + " has a sigma <= 0");
    const json& loop = r.Field(edges[i], "loop", where);
    if (!loop.is_boolean()) r.Fail(where + ".loop is not a boolean");
    e.is_loop = loop.get<bool>();
    contents.edges.push_back(e);
  }
  const json& saved = r.Field(body, "saved_positions", "body");
  if (!saved.is_array()) r.Fail("body.saved_positions is not an array");
  std::set<std::string> names;
  for (std::size_t i = 0; i < saved.size(); ++i) {
    const std::string where = "saved_positions[" + std::to_string(i) + "]";
    SavedPosition s;
    s.name = r.String(saved[i], "name", where);
    if (s.name.empty() || !names.insert(s.name).second) r.Fail(where + ".name is empty or repeated");
    s.T_world_base = r.Pose(saved[i], "T_world_base", where);
    s.keyframe_id = static_cast<int>(r.Integer(saved[i], "keyframe_id", where));
    if (s.keyframe_id >= 0 && !keyframe_ids.count(s.keyframe_id)) r.Fail(where + ".keyframe_id is not a keyframe");
    s.t_ns = r.Integer(saved[i], "t_ns", where);
    r.Features(saved[i], where, &s.points_cam_mm, &s.descriptors);
    contents.saved_positions.push_back(std::move(s));
  }
  if (!contents.active_target.empty() && !names.count(contents.active_target))
    r.Fail("active_target '" + contents.active_target + "' is not a saved position");
  return contents;
}

void WritePointsFile(const std::string& path, const PointsFileContents& contents) {
  try {
    WriteFileAtomically(path, SerializePointsFile(contents));
  } catch (const FileError& e) {
    throw PointsFileError(std::string("points file '") + path + "': cannot write: " + e.what());
  }
}

PointsFileContents ReadPointsFile(const std::string& path, const std::string& expected_calibration_fingerprint) {
  std::string text;
  try {
    text = ReadFileToString(path);
  } catch (const FileError& e) {
    throw PointsFileError(std::string("points file '") + path + "': cannot read: " + e.what());
  }
  return ParsePointsFile(text, path, expected_calibration_fingerprint);
}

}  // namespace optix
