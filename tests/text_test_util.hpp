// Text helpers shared by the tool tests: read a whole file, split CSV text into rows of cells. Tests only.
#pragma once

#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace optix::testing {

/// The whole file as a string (empty when it cannot be read).
inline std::string Slurp(const std::string& path) {
  std::ifstream file(path);
  std::stringstream text;
  text << file.rdbuf();
  return text.str();
}

/// Rows of comma-separated cells; a trailing comma gives a trailing empty cell. No quoting (the tools write none).
inline std::vector<std::vector<std::string>> ParseCsv(const std::string& text) {
  std::vector<std::vector<std::string>> rows;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) {
    std::vector<std::string> cells;
    std::string cell;
    std::istringstream fields(line);
    while (std::getline(fields, cell, ',')) cells.push_back(cell);
    if (!line.empty() && line.back() == ',') cells.push_back("");
    rows.push_back(cells);
  }
  return rows;
}

}  // namespace optix::testing
