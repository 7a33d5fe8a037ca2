// libFuzzer target: optix-eval's CSV and TUM trajectory readers.
#include "fuzz_input_file.hpp"
#include "optix/trajectory_io.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = optix::fuzz::WriteInputFile(data, size, ".txt");
  try {
    optix::ReadTrajectory(path);
  } catch (const optix::TrajectoryIoError&) {
  }
  try {
    optix::ReadTrajectoryCsv(path);
  } catch (const optix::TrajectoryIoError&) {
  }
  try {
    optix::ReadTrajectoryTum(path);
  } catch (const optix::TrajectoryIoError&) {
  }
  return 0;
}
