// A minimal SVG line-plot writer (no dependencies): axes with ticks, polylines, dashed reference lines, legend.
#pragma once

#include <string>
#include <vector>

namespace optix_eval {

/// One drawn series in data coordinates.
struct SvgSeries {
  std::vector<double> x, y;
  std::string label;          ///< legend text (empty: not in the legend)
  std::string color = "#1f77b4";
  bool dashed = false;        ///< reference lines (envelopes, bounds) are dashed
  bool points = false;        ///< draw dots instead of a line
  double width_px = 1.5;
};

/// A plot: title, axis labels and series; Render returns the SVG document.
struct SvgPlot {
  std::string title, x_label, y_label;
  std::string subtitle;       ///< smaller second line under the title (conditions); empty: none
  std::vector<SvgSeries> series;
  bool equal_aspect = false;  ///< same scale on both axes (trajectories)
  int width_px = 800, height_px = 560;
  /// Series whose points do not set the axis range (long reference lines would squash the data).
  std::vector<bool> excluded_from_range;

  void Add(const SvgSeries& s, bool sets_range = true) {
    series.push_back(s);
    excluded_from_range.push_back(!sets_range);
  }
  std::string Render() const;
};

}  // namespace optix_eval
