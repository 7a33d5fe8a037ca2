// Event files and live commands (events.hpp).
#include "optix/events.hpp"

#include <catch2/catch.hpp>

#include <cstdio>
#include <fstream>
#include <string>

using namespace optix;

TEST_CASE("live command lines parse into commands", "[events]") {
  Command command;
  std::string error;
  REQUIRE(ParseCommandLine("save bed_head", &command, &error) == 1);
  CHECK(command.type == CommandType::kSave);
  CHECK(command.name == "bed_head");
  REQUIRE(ParseCommandLine("  TARGET\tA.1  # go back", &command, &error) == 1);
  CHECK(command.type == CommandType::kTarget);
  CHECK(command.name == "A.1");
  REQUIRE(ParseCommandLine("untarget", &command, &error) == 1);
  CHECK(command.type == CommandType::kUntarget);
  CHECK(command.name.empty());
  REQUIRE(ParseCommandLine("delete x-2\r", &command, &error) == 1);
  CHECK(command.type == CommandType::kDelete);
  CHECK(command.name == "x-2");
  REQUIRE(ParseCommandLine("reset", &command, &error) == 1);
  CHECK(command.type == CommandType::kReset);
  REQUIRE(ParseCommandLine("Quit", &command, &error) == 1);
  CHECK(command.type == CommandType::kQuit);
  CHECK(ParseCommandLine("", &command, &error) == 0);
  CHECK(ParseCommandLine("   # only a comment", &command, &error) == 0);
}

TEST_CASE("malformed live commands are rejected with a reason", "[events][errors]") {
  Command command;
  std::string error;
  CHECK(ParseCommandLine("jump A", &command, &error) == -1);
  CHECK(error.find("unknown command 'jump'") != std::string::npos);
  CHECK(ParseCommandLine("save", &command, &error) == -1);
  CHECK(error.find("exactly one NAME") != std::string::npos);
  CHECK(ParseCommandLine("save a b", &command, &error) == -1);
  CHECK(ParseCommandLine("reset now", &command, &error) == -1);
  CHECK(error.find("takes no argument") != std::string::npos);
  CHECK(ParseCommandLine("save bad/name", &command, &error) == -1);
  CHECK(error.find("invalid name") != std::string::npos);
  CHECK(ParseCommandLine("save a,b", &command, &error) == -1);  // would break a CSV column
}

TEST_CASE("position names", "[events]") {
  CHECK(IsValidPositionName("A"));
  CHECK(IsValidPositionName("bed_head.2:left-1"));
  CHECK_FALSE(IsValidPositionName(""));
  CHECK_FALSE(IsValidPositionName("with space"));
  CHECK_FALSE(IsValidPositionName(std::string(65, 'a')));
  CHECK(IsValidPositionName(std::string(64, 'a')));
}

TEST_CASE("event files parse, keep file order per frame and sort by frame", "[events]") {
  const std::string text =
      "# OPTIX events\n"
      "\n"
      "120 target A\n"
      "0 save A   # start\n"
      "120 untarget\n"
      "30\tsave B\n"
      "500 quit\n";
  std::vector<ScheduledCommand> events;
  std::string error;
  REQUIRE(ParseEvents(text, "events.txt", &events, &error));
  REQUIRE(events.size() == 5);
  CHECK(events[0].frame == 0);
  CHECK(events[0].command.name == "A");
  CHECK(events[0].line == 4);
  CHECK(events[1].frame == 30);
  CHECK(events[2].frame == 120);
  CHECK(events[2].command.type == CommandType::kTarget);
  CHECK(events[3].command.type == CommandType::kUntarget);  // same frame: file order kept
  CHECK(events[4].command.type == CommandType::kQuit);
}

TEST_CASE("malformed event lines name the file and the line", "[events][errors]") {
  std::vector<ScheduledCommand> events;
  std::string error;
  CHECK_FALSE(ParseEvents("0 save A\nsave B\n", "ev.txt", &events, &error));
  CHECK(error.rfind("ev.txt:2: ", 0) == 0);
  CHECK(error.find("frame number") != std::string::npos);
  CHECK_FALSE(ParseEvents("-3 save A\n", "ev.txt", &events, &error));
  CHECK(error.rfind("ev.txt:1: ", 0) == 0);
  CHECK_FALSE(ParseEvents("1.5 reset\n", "ev.txt", &events, &error));
  CHECK_FALSE(ParseEvents("# c\n\n7 fly\n", "ev.txt", &events, &error));
  CHECK(error.rfind("ev.txt:3: unknown command 'fly'", 0) == 0);
  CHECK_FALSE(ParseEvents("7\n", "ev.txt", &events, &error));
  CHECK(error.find("missing command") != std::string::npos);
  CHECK_FALSE(ParseEvents("99999999999999999999999 reset\n", "ev.txt", &events, &error));
}

TEST_CASE("LoadEventsFile reads a file and reports a missing one", "[events][errors]") {
  const std::string path = "test_events_tmp.txt";
  {
    std::ofstream file(path);
    file << "5 save P\n10 target P\n";
  }
  std::vector<ScheduledCommand> events;
  std::string error;
  REQUIRE(LoadEventsFile(path, &events, &error));
  CHECK(events.size() == 2);
  std::remove(path.c_str());
  CHECK_FALSE(LoadEventsFile(path, &events, &error));
  CHECK(error == path + ": cannot open event file");
}

TEST_CASE("EventSchedule hands out due commands once, late rather than never", "[events]") {
  std::vector<ScheduledCommand> events(3);
  events[0].frame = 10;
  events[0].command = {CommandType::kSave, "A"};
  events[1].frame = 2;
  events[1].command = {CommandType::kSave, "B"};
  events[2].frame = 10;
  events[2].command = {CommandType::kTarget, "A"};
  EventSchedule schedule(events);
  std::vector<Command> due;
  CHECK(schedule.TakeDue(0, &due) == 0);
  CHECK(schedule.TakeDue(5, &due) == 1);  // frame 2 was skipped (dropped frame): applied at 5
  REQUIRE(due.size() == 1);
  CHECK(due[0].name == "B");
  due.clear();
  CHECK(schedule.TakeDue(10, &due) == 2);
  CHECK(due[0].type == CommandType::kSave);
  CHECK(due[1].type == CommandType::kTarget);
  CHECK(schedule.TakeDue(11, &due) == 0);
  CHECK(schedule.remaining() == 0);
  CHECK(std::string(CommandName(CommandType::kDelete)) == "delete");
}
