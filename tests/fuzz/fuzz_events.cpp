// libFuzzer target: the events-file and live-command parsers.
#include "optix/events.hpp"

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  std::vector<optix::ScheduledCommand> events;
  std::string error;
  optix::ParseEvents(text, "fuzz.txt", &events, &error);
  optix::Command command;
  optix::ParseCommandLine(text.substr(0, text.find('\n')), &command, &error);
  return 0;
}
