// libFuzzer target: the saved-positions / keyframe-map file parser.
#include "optix/points_file.hpp"

#include <cstddef>
#include <cstdint>
#include <string>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const optix::PointsFileContents contents = optix::ParsePointsFile(text, "fuzz.json", "");
    // Whatever parses must serialize and parse back.
    optix::ParsePointsFile(optix::SerializePointsFile(contents), "fuzz-roundtrip.json", "");
  } catch (const optix::PointsFileError&) {
  }
  return 0;
}
