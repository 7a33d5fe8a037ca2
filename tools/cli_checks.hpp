// Command-line checks shared by the OPTIX tools (header-only; CLI11 stays out of the library).
//
//   FiniteIn(low, high)   validator for a real-valued option: refuses NaN, Inf and values outside [low, high]
//                         (CLI11's own Range lets NaN through, since every comparison with NaN is false)
//   OneLineErrors(app, "optix-x")   command-line errors print as one line, "optix-x: error: PROBLEM (see --help)"
#pragma once

#include <CLI/CLI.hpp>

#include <cmath>
#include <cstdlib>
#include <sstream>
#include <string>

namespace optix::tools {

inline CLI::Validator FiniteIn(double low, double high) {
  return CLI::Validator(
      [low, high](std::string& text) -> std::string {
        char* end = nullptr;
        const double value = std::strtod(text.c_str(), &end);
        if (end == text.c_str()) return std::string();  // not a number at all: CLI11's conversion reports it
        if (!std::isfinite(value)) return "value " + text + " is not a finite number";
        if (value < low || value > high) {
          std::ostringstream range;
          range << "value " << text << " not in range [" << low << ", " << high << "]";
          return range.str();
        }
        return std::string();
      },
      "FINITE");
}

inline void OneLineErrors(CLI::App& app, const std::string& tool) {
  app.failure_message([tool](const CLI::App*, const CLI::Error& e) {
    return tool + ": error: " + e.what() + " (see --help)\n";
  });
}

}  // namespace optix::tools
