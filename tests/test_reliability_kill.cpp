// kill -9 during a points-file write: a child process rewrites the file in a loop and is SIGKILLed at seeded
// random moments; after every kill the file must parse as one complete version the child wrote (the previous or
// the new one), never a corrupt, empty or mixed file. WriteFileAtomically (temp + fsync + rename) is what
// guarantees it; the temporary files a killed writer leaves behind (NAME.tmp.XXXXXX) are counted, not the file.
#include "optix/atomic_file.hpp"
#include "optix/points_file.hpp"

#include <catch2/catch.hpp>

#include <signal.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <filesystem>
#include <random>
#include <string>

using namespace optix;
namespace fs = std::filesystem;

namespace {

// Version v: v saved positions of 400 features each (a file of a few hundred kB, so a kill often lands inside a
// write), next_segment = v identifies it.
PointsFileContents Version(int v) {
  PointsFileContents c;
  c.calibration_fingerprint = "reliability-test";
  std::mt19937 rng(static_cast<unsigned>(v));
  std::uniform_real_distribution<float> coordinate(-50.0f, 50.0f);
  for (int i = 0; i < 2 + v % 5; ++i) {
    SavedPosition s;
    s.name = "P" + std::to_string(i);
    s.T_world_base = SE2(10.0 * v, -2.0 * i, 0.01 * v);
    s.t_ns = 1000LL * v + i;
    s.descriptors = cv::Mat(400, 32, CV_8U);
    for (int r = 0; r < s.descriptors.rows; ++r) {
      s.points_cam_mm.emplace_back(coordinate(rng), coordinate(rng));
      for (int b = 0; b < 32; ++b) s.descriptors.at<unsigned char>(r, b) = static_cast<unsigned char>(rng());
    }
    c.saved_positions.push_back(s);
  }
  c.active_target = v % 2 ? "P0" : "";
  c.next_segment = v;
  return c;
}

void SleepUs(long us) {
  timespec t{us / 1000000, (us % 1000000) * 1000};
  ::nanosleep(&t, nullptr);
}

// Forks a child that writes versions first, first + 1, ... with write(version) until killed; kills it delay_us
// after its first write completed (so every kill lands in a later write or between writes whatever the machine's
// speed: under a sanitizer on a loaded machine a fixed delay from the fork often killed the child before its first
// write) and reaps it.
template <typename Write>
void KillWriterAfter(long delay_us, int first, Write write) {
  int ready[2];
  REQUIRE(::pipe(ready) == 0);
  const pid_t pid = ::fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    ::close(ready[0]);
    try {
      for (int v = first;; ++v) {
        write(v);
        if (v == first) {
          const char byte = 1;
          if (::write(ready[1], &byte, 1) != 1) ::_exit(4);
          ::close(ready[1]);
        }
      }
    } catch (...) {
      ::_exit(3);
    }
  }
  ::close(ready[1]);
  char byte = 0;
  const bool wrote = ::read(ready[0], &byte, 1) == 1;  // 0: the child ended before its first write completed
  ::close(ready[0]);
  if (wrote) SleepUs(delay_us);
  ::kill(pid, SIGKILL);
  int status = 0;
  ::waitpid(pid, &status, 0);
  // A child that stopped on its own (an exception) is a failure of the write, not of atomicity.
  REQUIRE(WIFSIGNALED(status));
  REQUIRE(WTERMSIG(status) == SIGKILL);
}

int LeftoverTemporaries(const fs::path& dir) {
  int n = 0;
  for (const auto& entry : fs::directory_iterator(dir))
    if (entry.path().filename().string().find(".tmp.") != std::string::npos) ++n;
  return n;
}

}  // namespace

TEST_CASE("kill -9 during WritePointsFile leaves the previous or the new complete file", "[reliability][kill]") {
  const fs::path dir = fs::temp_directory_path() / ("optix_rel_kill_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string path = (dir / "points.json").string();
  WritePointsFile(path, Version(0));

  std::mt19937 rng(20261213);
  std::uniform_int_distribution<long> delay_us(0, 80000);
  int last = 0, changed = 0;
  constexpr int kKills = 25;
  for (int k = 0; k < kKills; ++k) {
    KillWriterAfter(delay_us(rng), last + 1, [&](int v) { WritePointsFile(path, Version(v)); });
    const std::string text = ReadFileToString(path);
    REQUIRE(!text.empty());
    PointsFileContents read;
    REQUIRE_NOTHROW(read = ParsePointsFile(text, path, "reliability-test"));
    // Exactly the bytes of one version, not older than the one seen before the kill.
    INFO("kill " << k << ": file holds version " << read.next_segment << ", before the kill " << last);
    REQUIRE(read.next_segment >= last);
    REQUIRE(text == SerializePointsFile(Version(read.next_segment)));
    if (read.next_segment != last) ++changed;
    last = read.next_segment;
  }
  // The child did get to write (the test exercised replacements, not only kills before the first write).
  CHECK(changed > 0);
  // A killed writer may leave its temporary file; never more than one per kill.
  CHECK(LeftoverTemporaries(dir) <= kKills);
  fs::remove_all(dir);
}

TEST_CASE("kill -9 during WriteFileAtomically never exposes a partial file", "[reliability][kill]") {
  const fs::path dir = fs::temp_directory_path() / ("optix_rel_kill_raw_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string path = (dir / "blob.bin").string();
  // Version v: a header line and 1 MB of one byte value, so a torn write would show as a wrong size or byte.
  const auto bytes = [](int v) {
    return "version " + std::to_string(v) + "\n" + std::string(1 << 20, static_cast<char>('a' + v % 26));
  };
  WriteFileAtomically(path, bytes(0));
  std::mt19937 rng(7);
  std::uniform_int_distribution<long> delay_us(0, 60000);
  int last = 0;
  for (int k = 0; k < 20; ++k) {
    KillWriterAfter(delay_us(rng), last + 1, [&](int v) { WriteFileAtomically(path, bytes(v)); });
    const std::string text = ReadFileToString(path);
    REQUIRE(text.rfind("version ", 0) == 0);
    const int v = std::stoi(text.substr(8));
    INFO("kill " << k << ": version " << v);
    REQUIRE(v >= last);
    REQUIRE(text == bytes(v));
    last = v;
  }
  fs::remove_all(dir);
}
