// A small YAML subset reader, enough for ROS camera_info files (which OpenCV's FileStorage cannot read: they
// have no %YAML:1.0 header and their matrices are plain maps). Supports block mappings and block sequences by
// indentation, flow sequences [a, b, c] (also spanning lines), plain and quoted scalars, comments, and the
// document markers %..., --- and .... Anchors, aliases, flow mappings and multi-line scalars are not supported
// and are reported as errors, never guessed.
#pragma once

#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace optix {
namespace detail {

/// Parse error; line() is 1-based.
class YamlError : public std::runtime_error {
 public:
  YamlError(int line, const std::string& message)
      : std::runtime_error("line " + std::to_string(line) + ": " + message), line_(line) {}
  int line() const { return line_; }

 private:
  int line_;
};

struct YamlNode {
  enum class Kind { kNull, kScalar, kSequence, kMap };
  Kind kind = Kind::kNull;
  std::string scalar;                                  // kScalar
  std::vector<YamlNode> items;                         // kSequence
  std::vector<std::pair<std::string, YamlNode>> map;   // kMap, in file order
  int line = 0;                                        // where the node starts (1-based)

  /// Child of a map by key, or nullptr when absent or when this is not a map.
  const YamlNode* Find(const std::string& key) const;
};

/// Parses a whole document. Throws YamlError.
YamlNode ParseYaml(const std::string& text);

/// Formats a double so that it reads back exactly (shortest of %.17g-style output).
std::string FormatDouble(double value);

}  // namespace detail
}  // namespace optix
