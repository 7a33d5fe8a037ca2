// Relocalization benchmark: time per relocalization query (appearance index + geometric verification, the full
// LoopCloser path) as the keyframe map grows to 100, 1000 and 10000 keyframes, on one core.
//
// The map is a lawnmower coverage of a synthetic floor (random ORB-like features, 20 mm keyframe spacing); each
// query is a fresh view (new descriptor noise) at a random pose within 10 mm and 180 degrees of a random
// keyframe, presented to an unlocalized LoopCloser. Prints median / p95 / max ms, success rate and pose error.
//
// Usage: bench_relocalization [--queries N] [--max-keyframes N]   (default 200 queries, sizes up to 10000)
#include "optix/loop_closer.hpp"

#include "../tests/loop_test_floor.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <random>
#include <time.h>

using namespace optix;

namespace {
// CPU time of this thread, ms: immune to other processes sharing the cores.
double ThreadCpuMs() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}
}  // namespace

int main(int argc, char** argv) {
  int queries = 200;
  int max_keyframes = 10000;
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--queries") == 0 && i + 1 < argc) {
      queries = std::atoi(argv[++i]);
    } else if (std::strcmp(argv[i], "--max-keyframes") == 0 && i + 1 < argc) {
      max_keyframes = std::atoi(argv[++i]);
    } else {
      std::fprintf(stderr, "usage: %s [--queries N] [--max-keyframes N]\n", argv[0]);
      return 2;
    }
  }
  if (queries < 1) {
    std::fprintf(stderr, "bench_relocalization: --queries must be >= 1\n");
    return 2;
  }
  const CameraCalibration calibration = test::TestCalibration();
  const double spacing_mm = 20.0, row_length_mm = 2000.0;
  std::fprintf(stderr, "building the synthetic floor...\n");
  test::SyntheticFloor floor(2024, 1100.0, 0.2);
  LoopCloserOptions options;

  std::printf("CPU time of one thread per relocalization query (LoopCloser::Process, unlocalized), %d queries per size\n",
              queries);
  std::printf("| keyframes | map MiB | query median ms | p95 ms | max ms | index lookup median ms | relocalized | "
              "median error mm | median error deg |\n");
  std::printf("|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
  for (int n : {100, 1000, 10000}) {
    if (n > max_keyframes) break;
    PointsFileContents contents;
    contents.calibration_fingerprint = CalibrationFingerprint(calibration);
    std::vector<SE2> poses;
    const int per_row = static_cast<int>(row_length_mm / spacing_mm);
    for (int i = 0; i < n; ++i) {
      const int row = i / per_row, col = i % per_row;
      const double x = -1000.0 + spacing_mm * (row % 2 == 0 ? col : per_row - 1 - col);
      const double y = -1000.0 + spacing_mm * row;
      Keyframe k;
      k.id = i;
      k.segment = 0;
      k.T_world_base = SE2(x, y, row % 2 == 0 ? 0.0 : kPi);
      k.T_odom_base = k.T_world_base;
      CompactFeatures(floor.View(k.T_world_base, static_cast<std::uint64_t>(i) + 1), options.keyframe_max_features,
                      &k.points_cam_mm, &k.descriptors);
      poses.push_back(k.T_world_base);
      contents.keyframes.push_back(std::move(k));
    }
    LoopCloser closer(calibration, options);
    closer.Restore(contents);
    std::mt19937_64 rng(77);
    std::uniform_int_distribution<int> pick(0, n - 1);
    std::uniform_real_distribution<double> offset(-7.0, 7.0), yaw(-kPi, kPi);
    std::vector<double> ms, index_ms, errors_mm, errors_deg;
    int relocalized = 0;
    for (int q = 0; q < queries; ++q) {
      const SE2 truth = poses[pick(rng)] * SE2(offset(rng), offset(rng), 0.0) * SE2(0.0, 0.0, yaw(rng));
      const FrameFeatures view = floor.View(truth, 900000 + q);
      closer.ResetOdometry();  // unlocalized again: every query is a relocalization
      const double start = ThreadCpuMs();
      const LoopCloserResult r = closer.Process(view, SE2(), TrackStatus::kOk, q);
      ms.push_back(ThreadCpuMs() - start);
      const double start_index = ThreadCpuMs();
      const auto candidates = closer.map().QueryAppearance(view.descriptors, options.relocalization_candidates,
                                                           options.relocalization_min_votes);
      index_ms.push_back(ThreadCpuMs() - start_index);
      (void)candidates;
      if (r.relocalized) {
        ++relocalized;
        errors_mm.push_back((r.T_world_base.translation_mm() - truth.translation_mm()).norm());
        errors_deg.push_back(std::abs(RadToDeg(WrapAngleRad(r.T_world_base.yaw_rad() - truth.yaw_rad()))));
      }
    }
    auto quantile = [](std::vector<double> v, double p) {
      if (v.empty()) return 0.0;
      std::sort(v.begin(), v.end());
      return v[std::min(v.size() - 1, static_cast<std::size_t>(p * (v.size() - 1) + 0.5))];
    };
    std::printf("| %d | %.1f | %.2f | %.2f | %.2f | %.3f | %d/%d | %.4f | %.5f |\n", n,
                closer.map().MemoryBytes() / (1024.0 * 1024.0), quantile(ms, 0.5), quantile(ms, 0.95),
                quantile(ms, 1.0), quantile(index_ms, 0.5), relocalized, queries, quantile(errors_mm, 0.5), quantile(errors_deg, 0.5));
    std::fflush(stdout);
  }
  return 0;
}
