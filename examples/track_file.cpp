// track_file: the minimal integration. Loads a calibration, reads a recording (video file, image pattern or a
// directory of images) and prints the pose of the C-arm base for every frame as CSV on stdout.
//
//   track_file <calibration.yaml> <source>
//
// source: run.mp4 | frames/frame_%04d.png | frames/   (optix/capture.hpp; timestamps: the video's own rate,
// 30 fps for images). Output: frame,t_s,x_mm,y_mm,yaw_deg,status,mode,inliers (the header optix-eval reads).
// Exit codes: 0 success, 1 usage error, 2 unusable calibration, 3 unreadable source.
#include <optix/calibration_file.hpp>
#include <optix/capture.hpp>
#include <optix/tracker.hpp>

#include <cstdio>
#include <cstring>
#include <exception>
#include <memory>
#include <string>

int main(int argc, char** argv) {
  if (argc != 3) {
    const bool help = argc == 2 && (std::strcmp(argv[1], "--help") == 0 || std::strcmp(argv[1], "-h") == 0);
    std::fprintf(help ? stdout : stderr,
                 "usage: %s <calibration.yaml> <video | image pattern | image directory>\n"
                 "Prints frame,t_s,x_mm,y_mm,yaw_deg,status,mode,inliers for every frame on stdout.\n"
                 "Exit codes: 0 success, 1 usage error, 2 unusable calibration, 3 unreadable source.\n",
                 argv[0]);
    return help ? 0 : 1;
  }
  // 1. Calibration (throws optix::CalibrationError naming the file and key).
  optix::CameraCalibration calibration;
  try {
    calibration = optix::LoadCalibrationFile(argv[1]);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 2;
  }
  // 2. Frame source (expected failures are messages, not exceptions).
  std::string error;
  std::unique_ptr<optix::FrameSource> source = optix::OpenFrameSource(argv[2], optix::CaptureOptions(), &error);
  if (!source) {
    std::fprintf(stderr, "%s\n", error.c_str());
    return 3;
  }
  // 3. Tracker with default options; frames in, results out.
  optix::Tracker tracker(calibration, optix::TrackerOptions());
  std::printf("frame,t_s,x_mm,y_mm,yaw_deg,status,mode,inliers\n");
  optix::Frame frame;
  int lost = 0;
  while (true) {
    const optix::FrameStatus status = source->Next(&frame, &error);
    if (status == optix::FrameStatus::kEndOfStream) break;
    if (status == optix::FrameStatus::kTimeout) continue;
    if (status == optix::FrameStatus::kError) {
      std::fprintf(stderr, "%s\n", error.c_str());
      return 3;
    }
    if (frame.grey.cols != calibration.image_width || frame.grey.rows != calibration.image_height) {
      std::fprintf(stderr, "%s: frame %lld is %d x %d px, the calibration expects %d x %d px\n",
                   source->description().c_str(), static_cast<long long>(frame.index), frame.grey.cols,
                   frame.grey.rows, calibration.image_width, calibration.image_height);
      return 3;
    }
    const optix::TrackerResult result = tracker.Process(frame);
    lost += result.status == optix::TrackStatus::kLost ? 1 : 0;
    std::printf("%lld,%.6f,%.4f,%.4f,%.6f,%s,%s,%d\n", static_cast<long long>(result.frame_index),
                result.t_ns * 1e-9, result.T_world_base.x_mm(), result.T_world_base.y_mm(),
                result.T_world_base.yaw_deg(), optix::TrackStatusName(result.status),
                optix::LocalizationModeName(result.mode), result.num_inliers);
  }
  const optix::TrackerResult last = tracker.latest_result();
  std::fprintf(stderr, "%lld frames from %s, %d lost, %.1f mm travelled\n",
               static_cast<long long>(last.frame_index + 1), source->description().c_str(), lost, last.distance_mm);
  return 0;
}
