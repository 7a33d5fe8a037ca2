// Slow consumer: optix-track's output writer (tools/optix-track/output_writer.cpp, compiled in here) on a pipe
// nobody reads. Push() must return at once for every line (so capture and tracking never wait on stdout), the
// queue must stay bounded (lines beyond the bound are dropped and counted, so memory cannot grow without limit),
// and once the reader starts it gets every kept line intact and in order.
#include "output_writer.hpp"

#include <catch2/catch.hpp>

#include <unistd.h>

#include <cstdio>
#include <string>
#include <thread>

using optix::track::AsyncLineWriter;

namespace {

std::string Line(int i) {
  std::string line = "frame " + std::to_string(i) + " ";
  line.resize(99, 'x');  // 100 bytes with the newline: the 64 KiB pipe buffer holds ~650 lines
  return line + "\n";
}

}  // namespace

TEST_CASE("A blocked stdout never blocks Push and the queue stays bounded", "[reliability][slow_consumer]") {
  int fds[2];
  REQUIRE(::pipe(fds) == 0);
  std::FILE* write_end = ::fdopen(fds[1], "w");
  REQUIRE(write_end != nullptr);
  constexpr int kLines = 20000;
  constexpr std::size_t kMaxQueued = 1000;
  AsyncLineWriter writer(write_end, true, kMaxQueued);
  // Nobody reads yet: every Push must still return (a blocking Push would hang this test here).
  for (int i = 0; i < kLines; ++i) writer.Push(Line(i));
  // At most kMaxQueued lines wait in memory, one batch of at most kMaxQueued is inside fwrite, and the pipe and the
  // stdio buffer hold well under 2000 lines: the rest was dropped and counted.
  const std::int64_t dropped_while_blocked = writer.lines_dropped();
  CHECK(dropped_while_blocked >= kLines - 2 * static_cast<std::int64_t>(kMaxQueued) - 2000);

  // The consumer wakes up: it reads everything the writer kept.
  std::string received;
  std::thread reader([&] {
    char buffer[65536];
    ssize_t n;
    while ((n = ::read(fds[0], buffer, sizeof(buffer))) > 0) received.append(buffer, static_cast<std::size_t>(n));
  });
  std::string error;
  const bool ok = writer.Finish(&error);
  reader.join();
  ::close(fds[0]);
  CHECK(ok);
  CHECK(writer.lines_dropped() == dropped_while_blocked);
  // Every kept line is complete and they come in push order (dropped lines only leave gaps).
  REQUIRE(received.size() % 100 == 0);
  const std::int64_t kept = static_cast<std::int64_t>(received.size() / 100);
  CHECK(kept + writer.lines_dropped() == kLines);
  CHECK(kept > 0);
  int previous = -1;
  for (std::int64_t i = 0; i < kept; ++i) {
    const std::string line = received.substr(static_cast<std::size_t>(i) * 100, 100);
    REQUIRE(line.rfind("frame ", 0) == 0);
    const int index = std::stoi(line.substr(6));
    REQUIRE(index > previous);
    REQUIRE(line == Line(index));
    previous = index;
  }
}
