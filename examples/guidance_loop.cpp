// guidance_loop: save a position, move away, and be guided back to it (thesis section 2.2.4.4), on recorded
// frames taken from a directory (no simulator, no camera).
//
//   guidance_loop <calibration.yaml> <frames-dir> [return-from-frame]
//
// Saves position "A" at the first frame. From frame return-from-frame on (default: half the frames) it targets
// "A" and prints, for each frame, the guidance in the current base frame: how far to move right / forward and to
// turn, for the base and the isocentre, the mode (relative, or absolute near the target) and ON TARGET within
// the tolerances (5 mm, 3.1 degrees). The commands come from the same thread here; in an application they come
// from the UI thread (optix::Tracker queues them and applies them between frames).
// Exit codes: 0 the last frame is on target, 1 usage error, 2 unusable calibration, 3 unreadable frames,
// 4 not on target at the end.
#include <optix/calibration_file.hpp>
#include <optix/capture.hpp>
#include <optix/tracker.hpp>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <memory>
#include <string>

int main(int argc, char** argv) {
  if (argc < 3 || argc > 4) {
    const bool help = argc == 2 && (std::strcmp(argv[1], "--help") == 0 || std::strcmp(argv[1], "-h") == 0);
    std::fprintf(help ? stdout : stderr,
                 "usage: %s <calibration.yaml> <frames-dir> [return-from-frame]\n"
                 "Saves 'A' at the first frame, targets it from return-from-frame on and prints the guidance.\n"
                 "Exit codes: 0 on target at the end, 1 usage, 2 calibration, 3 frames, 4 not on target.\n",
                 argv[0]);
    return help ? 0 : 1;
  }
  optix::CameraCalibration calibration;
  try {
    calibration = optix::LoadCalibrationFile(argv[1]);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 2;
  }
  std::string error;
  optix::SourceSpec spec;
  if (!optix::ParseSourceSpec(argv[2], &spec, &error) || spec.kind != optix::SourceKind::kImageDirectory) {
    std::fprintf(stderr, "%s\n", error.empty() ? (std::string(argv[2]) + ": not a directory").c_str() : error.c_str());
    return 3;
  }
  auto source = optix::OpenFrameSource(argv[2], optix::CaptureOptions(), &error);
  if (!source) {
    std::fprintf(stderr, "%s\n", error.c_str());
    return 3;
  }
  char* end = nullptr;
  const long return_from = argc == 4 ? std::strtol(argv[3], &end, 10) : source->frame_count() / 2;
  if (argc == 4 && (*end != '\0' || return_from < 1)) {
    std::fprintf(stderr, "return-from-frame '%s': expected an integer >= 1\n", argv[3]);
    return 1;
  }

  optix::Tracker tracker(calibration, optix::TrackerOptions());
  optix::Frame frame;
  optix::TrackerResult result;
  while (true) {
    const optix::FrameStatus status = source->Next(&frame, &error);
    if (status == optix::FrameStatus::kEndOfStream) break;
    if (status != optix::FrameStatus::kOk) {
      std::fprintf(stderr, "%s\n", error.c_str());
      return 3;
    }
    if (frame.index == 1) tracker.Save("A");  // applied before frame 1: the pose of frame 0
    if (frame.index == return_from) tracker.Target("A");
    result = tracker.Process(frame);
    for (const auto& outcome : result.commands) {
      std::printf("frame %lld: %s %s\n", static_cast<long long>(result.frame_index),
                  outcome.ok ? "ok:" : "FAILED:", outcome.message.c_str());
    }
    const optix::Guidance& g = result.guidance;
    if (!g.has_target) {
      std::printf("frame %lld: at x %.1f mm, y %.1f mm, yaw %.2f deg [%s]\n",
                  static_cast<long long>(result.frame_index), result.T_world_base.x_mm(), result.T_world_base.y_mm(),
                  result.T_world_base.yaw_deg(), optix::LocalizationModeName(result.mode));
      continue;
    }
    std::printf("frame %lld: to '%s': move right %+.1f mm, forward %+.1f mm, turn %+.2f deg (%.1f mm to go; "
                "isocentre %+.1f, %+.1f mm) [%s]%s\n",
                static_cast<long long>(result.frame_index), g.target_name.c_str(), g.base_delta_mm.x(),
                g.base_delta_mm.y(), g.yaw_delta_deg(), g.base_distance_mm, g.isocentre_delta_mm.x(),
                g.isocentre_delta_mm.y(), optix::LocalizationModeName(result.mode), g.on_target ? " ON TARGET" : "");
  }
  if (!result.guidance.has_target) {
    std::fprintf(stderr, "the recording ended before frame %ld, where the target was to be set\n", return_from);
    return 4;
  }
  return result.guidance.on_target ? 0 : 4;
}
