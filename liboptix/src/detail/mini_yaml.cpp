// A small YAML subset reader for ROS camera_info files (see mini_yaml.hpp).
#include "detail/mini_yaml.hpp"

#include <cstdio>
#include <cstdlib>
#include <sstream>

namespace optix {
namespace detail {
namespace {

struct Line {
  int indent = 0;
  std::string text;  // without indentation and comment, right-trimmed
  int number = 0;    // 1-based
};

std::string TrimRight(const std::string& s) {
  std::string::size_type end = s.find_last_not_of(" \t\r");
  return end == std::string::npos ? std::string() : s.substr(0, end + 1);
}

std::string Trim(const std::string& s) {
  const std::string::size_type begin = s.find_first_not_of(" \t\r");
  if (begin == std::string::npos) return std::string();
  return TrimRight(s.substr(begin));
}

// Removes a '#' comment that is not inside quotes (YAML: '#' starts a comment at line start or after a space).
std::string StripComment(const std::string& s) {
  char quote = 0;
  for (std::string::size_type i = 0; i < s.size(); ++i) {
    const char c = s[i];
    if (quote != 0) {
      if (c == quote) quote = 0;
    } else if (c == '"' || c == '\'') {
      quote = c;
    } else if (c == '#' && (i == 0 || s[i - 1] == ' ' || s[i - 1] == '\t')) {
      return s.substr(0, i);
    }
  }
  return s;
}

int BracketBalance(const std::string& s) {
  int depth = 0;
  char quote = 0;
  for (char c : s) {
    if (quote != 0) {
      if (c == quote) quote = 0;
    } else if (c == '"' || c == '\'') {
      quote = c;
    } else if (c == '[') {
      ++depth;
    } else if (c == ']') {
      --depth;
    }
  }
  return depth;
}

std::vector<Line> SplitLines(const std::string& text) {
  std::vector<Line> lines;
  std::istringstream in(text);
  std::string raw;
  int number = 0;
  while (std::getline(in, raw)) {
    ++number;
    const std::string::size_type first_non_space = raw.find_first_not_of(' ');
    if (first_non_space != std::string::npos && raw[first_non_space] == '\t' && !Trim(StripComment(raw)).empty()) {
      throw YamlError(number, "tab used for indentation");
    }
    std::string content = TrimRight(StripComment(raw));
    const std::string::size_type first = content.find_first_not_of(' ');
    if (first == std::string::npos) continue;
    const std::string body = content.substr(first);
    if (first == 0 && (body[0] == '%' || body == "---" || body.rfind("--- ", 0) == 0 || body == "...")) continue;
    Line line;
    line.indent = static_cast<int>(first);
    line.text = body;
    line.number = number;
    // A flow sequence may continue over several lines: join them.
    while (BracketBalance(line.text) > 0) {
      if (!std::getline(in, raw)) throw YamlError(line.number, "unterminated '['");
      ++number;
      line.text += " " + Trim(StripComment(raw));
    }
    if (BracketBalance(line.text) < 0) throw YamlError(line.number, "unbalanced ']'");
    lines.push_back(line);
  }
  return lines;
}

std::string Unquote(const std::string& s, int line) {
  if (s.size() >= 2 && (s.front() == '"' || s.front() == '\'')) {
    if (s.back() != s.front()) throw YamlError(line, "unterminated quoted string");
    return s.substr(1, s.size() - 2);
  }
  if (!s.empty() && (s.front() == '"' || s.front() == '\'')) throw YamlError(line, "unterminated quoted string");
  return s;
}

// Drops a leading tag such as "!!float" or "!!opencv-matrix".
std::string DropTag(const std::string& s) {
  if (s.empty() || s[0] != '!') return s;
  const std::string::size_type space = s.find(' ');
  return space == std::string::npos ? std::string() : Trim(s.substr(space + 1));
}

YamlNode ParseInline(const std::string& raw_text, int line);

YamlNode ParseFlowSequence(const std::string& text, int line) {
  // text starts with '[' and ends with ']'.
  YamlNode node;
  node.kind = YamlNode::Kind::kSequence;
  node.line = line;
  const std::string inner = Trim(text.substr(1, text.size() - 2));
  if (inner.empty()) return node;
  int depth = 0;
  char quote = 0;
  std::string current;
  for (char c : inner) {
    if (quote != 0) {
      if (c == quote) quote = 0;
      current += c;
      continue;
    }
    if (c == '"' || c == '\'') quote = c;
    if (c == '[') ++depth;
    if (c == ']') --depth;
    if (c == ',' && depth == 0) {
      if (Trim(current).empty()) throw YamlError(line, "empty element in flow sequence");
      node.items.push_back(ParseInline(Trim(current), line));
      current.clear();
      continue;
    }
    current += c;
  }
  if (Trim(current).empty()) throw YamlError(line, "empty element in flow sequence");
  node.items.push_back(ParseInline(Trim(current), line));
  return node;
}

YamlNode ParseInline(const std::string& raw_text, int line) {
  const std::string text = DropTag(raw_text);
  YamlNode node;
  node.line = line;
  if (text.empty() || text == "~" || text == "null") return node;
  if (text[0] == '[') {
    if (text.back() != ']') throw YamlError(line, "text after flow sequence");
    return ParseFlowSequence(text, line);
  }
  if (text[0] == '{') throw YamlError(line, "flow mappings are not supported");
  if (text[0] == '&' || text[0] == '*') throw YamlError(line, "anchors and aliases are not supported");
  if (text[0] == '|' || text[0] == '>') throw YamlError(line, "block scalars are not supported");
  node.kind = YamlNode::Kind::kScalar;
  node.scalar = Unquote(text, line);
  return node;
}

// Splits "key: value" / "key:"; returns false when the line is not a mapping entry.
bool SplitKey(const std::string& text, std::string* key, std::string* value) {
  char quote = 0;
  for (std::string::size_type i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (quote != 0) {
      if (c == quote) quote = 0;
      continue;
    }
    if (c == '"' || c == '\'') {
      quote = c;
      continue;
    }
    if (c == '[') return false;
    if (c == ':' && (i + 1 == text.size() || text[i + 1] == ' ')) {
      *key = Trim(text.substr(0, i));
      *value = i + 1 < text.size() ? Trim(text.substr(i + 1)) : std::string();
      return !key->empty();
    }
  }
  return false;
}

bool IsSequenceItem(const std::string& text) { return text == "-" || text.rfind("- ", 0) == 0; }

class Parser {
 public:
  explicit Parser(std::vector<Line> lines) : lines_(std::move(lines)) {}

  YamlNode ParseDocument() {
    if (lines_.empty()) return YamlNode();
    YamlNode root = ParseBlock(lines_[0].indent);
    if (pos_ < lines_.size()) throw YamlError(lines_[pos_].number, "unexpected indentation");
    return root;
  }

 private:
  YamlNode ParseBlock(int indent) {
    if (IsSequenceItem(lines_[pos_].text)) return ParseSequence(indent);
    return ParseMap(indent);
  }

  YamlNode ParseSequence(int indent) {
    YamlNode node;
    node.kind = YamlNode::Kind::kSequence;
    node.line = lines_[pos_].number;
    while (pos_ < lines_.size() && lines_[pos_].indent == indent && IsSequenceItem(lines_[pos_].text)) {
      const Line& line = lines_[pos_];
      const std::string rest = line.text.size() > 1 ? Trim(line.text.substr(2)) : std::string();
      ++pos_;
      std::string key, value;
      if (rest.empty()) {
        if (pos_ < lines_.size() && lines_[pos_].indent > indent) {
          node.items.push_back(ParseBlock(lines_[pos_].indent));
        } else {
          node.items.push_back(YamlNode());
        }
      } else if (SplitKey(rest, &key, &value)) {
        throw YamlError(line.number, "mappings inside sequences are not supported");
      } else {
        node.items.push_back(ParseInline(rest, line.number));
      }
    }
    return node;
  }

  YamlNode ParseMap(int indent) {
    YamlNode node;
    node.kind = YamlNode::Kind::kMap;
    node.line = lines_[pos_].number;
    while (pos_ < lines_.size() && lines_[pos_].indent == indent) {
      const Line& line = lines_[pos_];
      std::string key, value;
      if (!SplitKey(line.text, &key, &value)) throw YamlError(line.number, "expected 'key: value'");
      key = Unquote(key, line.number);
      if (node.Find(key) != nullptr) throw YamlError(line.number, "duplicate key '" + key + "'");
      ++pos_;
      YamlNode child;
      if (!DropTag(value).empty()) {
        child = ParseInline(value, line.number);
      } else if (pos_ < lines_.size() && lines_[pos_].indent > indent) {
        child = ParseBlock(lines_[pos_].indent);
      } else if (pos_ < lines_.size() && lines_[pos_].indent == indent && IsSequenceItem(lines_[pos_].text)) {
        child = ParseSequence(indent);  // YAML allows "key:\n- a\n- b" at the key's own indentation
      } else {
        child.line = line.number;
      }
      node.map.emplace_back(key, std::move(child));
    }
    if (pos_ < lines_.size() && lines_[pos_].indent > indent) {
      throw YamlError(lines_[pos_].number, "unexpected indentation");
    }
    return node;
  }

  std::vector<Line> lines_;
  std::size_t pos_ = 0;
};

}  // namespace

const YamlNode* YamlNode::Find(const std::string& key) const {
  if (kind != Kind::kMap) return nullptr;
  for (const auto& entry : map) {
    if (entry.first == key) return &entry.second;
  }
  return nullptr;
}

YamlNode ParseYaml(const std::string& text) { return Parser(SplitLines(text)).ParseDocument(); }

std::string FormatDouble(double value) {
  char buffer[64];
  for (int precision = 15; precision <= 17; ++precision) {
    std::snprintf(buffer, sizeof(buffer), "%.*g", precision, value);
    if (std::strtod(buffer, nullptr) == value) break;
  }
  return buffer;
}

}  // namespace detail
}  // namespace optix
