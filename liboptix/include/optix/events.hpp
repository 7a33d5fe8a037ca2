// Commands to the tracker (save a position, target one, reset, quit, ...) as text: one command per line.
//
//   live commands (optix-track --commands -):   COMMAND [NAME]          e.g. "save bed_head"
//   event files   (optix-track --events FILE):  FRAME COMMAND [NAME]    e.g. "120 target bed_head"
//
// FRAME is the 0-based input frame index the command belongs to; optix-track applies it once that frame is
// tracked and before its output row is written, so "0 save A" stores the pose and view of frame 0. '#' starts a comment; blank lines
// are ignored; words are separated by spaces or tabs; commands are case-insensitive, names are not.
// Commands: save NAME, target NAME, untarget, delete NAME, reset, quit.
// A malformed line is an error naming the file (or "commands") and the line number.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace optix {

enum class CommandType {
  kSave,      ///< save NAME: store the current pose (and its view) under NAME, replacing an older one
  kTarget,    ///< target NAME: guide back to saved position NAME (absolute mode near it)
  kUntarget,  ///< untarget: stop guiding
  kDelete,    ///< delete NAME: forget saved position NAME
  kReset,     ///< reset: restart tracking at the world origin (saved positions are kept)
  kQuit,      ///< quit: stop processing
};

/// "save", "target", "untarget", "delete", "reset", "quit".
const char* CommandName(CommandType type);

struct Command {
  CommandType type = CommandType::kUntarget;
  /// Saved-position name for save, target and delete; empty for the others.
  std::string name;
};

/// A command scheduled before a given frame (event files).
struct ScheduledCommand {
  std::int64_t frame = 0;  ///< 0-based input frame index the command belongs to
  Command command;
  int line = 0;  ///< 1-based line in the file it came from
};

/// True when name is usable as a saved-position name: 1-64 characters of [A-Za-z0-9_.:-] (no spaces, so it fits
/// a CSV column and a command line unquoted).
bool IsValidPositionName(const std::string& name);

/// Parses one live command line ("save NAME", ...). Returns:
///   1 and *command when the line holds a command,
///   0 for a blank or comment-only line,
///  -1 with a reason in *error when the line is malformed (unknown command, missing or extra argument, bad name).
int ParseCommandLine(const std::string& line, Command* command, std::string* error);

/// Parses an event file's text ("FRAME COMMAND [NAME]" lines). source_name names the file in messages. Returns
/// false with "SOURCE:LINE: reason" in *error on the first malformed line. The result is sorted by frame;
/// commands for the same frame keep their file order.
bool ParseEvents(const std::string& text, const std::string& source_name, std::vector<ScheduledCommand>* events,
                 std::string* error);

/// Reads and parses an event file. Returns false with a one-line reason naming the file when it cannot be read or
/// holds a malformed line.
bool LoadEventsFile(const std::string& path, std::vector<ScheduledCommand>* events, std::string* error);

/// Hands out scheduled commands frame by frame.
class EventSchedule {
 public:
  EventSchedule() = default;
  explicit EventSchedule(std::vector<ScheduledCommand> events);

  /// Appends to *due all commands with frame <= frame_index not handed out yet (so commands for frames that were
  /// dropped or skipped are still applied, late rather than never). Returns the number appended.
  int TakeDue(std::int64_t frame_index, std::vector<Command>* due);
  /// Commands not handed out yet.
  std::size_t remaining() const { return events_.size() - next_; }

 private:
  std::vector<ScheduledCommand> events_;
  std::size_t next_ = 0;
};

}  // namespace optix
