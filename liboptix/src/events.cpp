#include "optix/events.hpp"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <utility>

namespace optix {
namespace {

std::vector<std::string> SplitWords(const std::string& line) {
  std::string content = line.substr(0, line.find('#'));
  for (char& c : content) {
    if (c == '\t' || c == '\r') c = ' ';
  }
  std::istringstream in(content);
  std::vector<std::string> words;
  std::string word;
  while (in >> word) words.push_back(word);
  return words;
}

std::string Lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

bool TakesName(CommandType type) {
  return type == CommandType::kSave || type == CommandType::kTarget || type == CommandType::kDelete;
}

// Parses words[first...] as "COMMAND [NAME]".
bool ParseCommandWords(const std::vector<std::string>& words, std::size_t first, Command* command,
                       std::string* error) {
  static const std::pair<const char*, CommandType> kCommands[] = {
      {"save", CommandType::kSave},   {"target", CommandType::kTarget}, {"untarget", CommandType::kUntarget},
      {"delete", CommandType::kDelete}, {"reset", CommandType::kReset},   {"quit", CommandType::kQuit}};
  if (first >= words.size()) {
    *error = "missing command (expected save, target, untarget, delete, reset or quit)";
    return false;
  }
  const std::string verb = Lower(words[first]);
  const auto it = std::find_if(std::begin(kCommands), std::end(kCommands),
                               [&verb](const auto& entry) { return verb == entry.first; });
  if (it == std::end(kCommands)) {
    *error = "unknown command '" + words[first] + "' (expected save, target, untarget, delete, reset or quit)";
    return false;
  }
  Command parsed;
  parsed.type = it->second;
  const std::size_t num_args = words.size() - first - 1;
  if (TakesName(parsed.type)) {
    if (num_args != 1) {
      *error = std::string("'") + it->first + "' takes exactly one NAME, got " + std::to_string(num_args);
      return false;
    }
    parsed.name = words[first + 1];
    if (!IsValidPositionName(parsed.name)) {
      *error = "invalid name '" + parsed.name + "' (1-64 characters of A-Z a-z 0-9 _ . : -)";
      return false;
    }
  } else if (num_args != 0) {
    *error = std::string("'") + it->first + "' takes no argument, got '" + words[first + 1] + "'";
    return false;
  }
  *command = parsed;
  return true;
}

}  // namespace

const char* CommandName(CommandType type) {
  switch (type) {
    case CommandType::kSave: return "save";
    case CommandType::kTarget: return "target";
    case CommandType::kUntarget: return "untarget";
    case CommandType::kDelete: return "delete";
    case CommandType::kReset: return "reset";
    case CommandType::kQuit: return "quit";
  }
  return "unknown";
}

bool IsValidPositionName(const std::string& name) {
  if (name.empty() || name.size() > 64) return false;
  return std::all_of(name.begin(), name.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '.' || c == ':' || c == '-';
  });
}

int ParseCommandLine(const std::string& line, Command* command, std::string* error) {
  const std::vector<std::string> words = SplitWords(line);
  if (words.empty()) return 0;
  std::string reason;
  if (!ParseCommandWords(words, 0, command, &reason)) {
    if (error) *error = reason;
    return -1;
  }
  return 1;
}

bool ParseEvents(const std::string& text, const std::string& source_name, std::vector<ScheduledCommand>* events,
                 std::string* error) {
  std::vector<ScheduledCommand> parsed;
  std::istringstream in(text);
  std::string line;
  int line_number = 0;
  while (std::getline(in, line)) {
    ++line_number;
    const std::vector<std::string> words = SplitWords(line);
    if (words.empty()) continue;
    const std::string where = source_name + ":" + std::to_string(line_number) + ": ";
    const std::string& frame_word = words[0];
    char* end = nullptr;
    errno = 0;
    const long long frame = std::strtoll(frame_word.c_str(), &end, 10);
    if (end == frame_word.c_str() || *end != '\0' || errno == ERANGE || !std::isdigit(
                                                                            static_cast<unsigned char>(frame_word[0]))) {
      if (error) *error = where + "expected a frame number (0-based integer) first, got '" + frame_word + "'";
      return false;
    }
    ScheduledCommand event;
    event.frame = frame;
    event.line = line_number;
    std::string reason;
    if (!ParseCommandWords(words, 1, &event.command, &reason)) {
      if (error) *error = where + reason;
      return false;
    }
    parsed.push_back(event);
  }
  std::stable_sort(parsed.begin(), parsed.end(),
                   [](const ScheduledCommand& a, const ScheduledCommand& b) { return a.frame < b.frame; });
  *events = std::move(parsed);
  return true;
}

bool LoadEventsFile(const std::string& path, std::vector<ScheduledCommand>* events, std::string* error) {
  std::ifstream file(path, std::ios::binary);
  if (!file) {
    if (error) *error = path + ": cannot open event file";
    return false;
  }
  std::ostringstream text;
  text << file.rdbuf();
  if (file.bad()) {
    if (error) *error = path + ": read error";
    return false;
  }
  return ParseEvents(text.str(), path, events, error);
}

EventSchedule::EventSchedule(std::vector<ScheduledCommand> events) : events_(std::move(events)) {
  std::stable_sort(events_.begin(), events_.end(),
                   [](const ScheduledCommand& a, const ScheduledCommand& b) { return a.frame < b.frame; });
}

int EventSchedule::TakeDue(std::int64_t frame_index, std::vector<Command>* due) {
  int taken = 0;
  while (next_ < events_.size() && events_[next_].frame <= frame_index) {
    due->push_back(events_[next_].command);
    ++next_;
    ++taken;
  }
  return taken;
}

}  // namespace optix
