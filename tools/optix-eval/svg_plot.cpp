// SVG line plots (see svg_plot.hpp).
#include "svg_plot.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <sstream>

namespace optix_eval {
namespace {

std::string Escape(const std::string& text) {
  std::string out;
  for (char c : text) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      default: out += c;
    }
  }
  return out;
}

std::string Num(double v) {
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%.2f", v);
  return buffer;
}

std::string TickLabel(double v, double step) {
  char buffer[32];
  const int decimals = step >= 1.0 ? 0 : static_cast<int>(std::ceil(-std::log10(step) - 1e-9));
  std::snprintf(buffer, sizeof(buffer), "%.*f", std::min(decimals, 6), std::abs(v) < 1e-12 * step ? 0.0 : v);
  return buffer;
}

/// A "nice" tick step (1, 2 or 5 x 10^k) giving about `target` intervals over `span`.
double NiceStep(double span, int target) {
  const double raw = span / target;
  const double magnitude = std::pow(10.0, std::floor(std::log10(raw)));
  const double r = raw / magnitude;
  return magnitude * (r < 1.5 ? 1.0 : r < 3.5 ? 2.0 : r < 7.5 ? 5.0 : 10.0);
}

}  // namespace

std::string SvgPlot::Render() const {
  double x0 = std::numeric_limits<double>::infinity(), x1 = -x0, y0 = x0, y1 = -x0;
  for (std::size_t s = 0; s < series.size(); ++s) {
    if (s < excluded_from_range.size() && excluded_from_range[s]) continue;
    for (std::size_t i = 0; i < series[s].x.size() && i < series[s].y.size(); ++i) {
      if (!std::isfinite(series[s].x[i]) || !std::isfinite(series[s].y[i])) continue;
      x0 = std::min(x0, series[s].x[i]);
      x1 = std::max(x1, series[s].x[i]);
      y0 = std::min(y0, series[s].y[i]);
      y1 = std::max(y1, series[s].y[i]);
    }
  }
  if (!std::isfinite(x0)) x0 = 0.0, x1 = 1.0, y0 = 0.0, y1 = 1.0;
  if (x1 - x0 < 1e-9) x0 -= 0.5, x1 += 0.5;
  if (y1 - y0 < 1e-9) y0 -= 0.5, y1 += 0.5;
  // 5 % margin around the data.
  const double mx = 0.05 * (x1 - x0), my = 0.05 * (y1 - y0);
  x0 -= mx, x1 += mx, y0 -= my, y1 += my;

  const double left = 80, right = 20, top = subtitle.empty() ? 40 : 54, bottom = 60;
  const double pw = width_px - left - right, ph = height_px - top - bottom;
  if (equal_aspect) {
    // Widen the tighter axis so one data unit has the same length on both.
    const double scale = std::max((x1 - x0) / pw, (y1 - y0) / ph);
    const double cx = 0.5 * (x0 + x1), cy = 0.5 * (y0 + y1);
    x0 = cx - 0.5 * scale * pw, x1 = cx + 0.5 * scale * pw;
    y0 = cy - 0.5 * scale * ph, y1 = cy + 0.5 * scale * ph;
  }
  auto px = [&](double x) { return left + (x - x0) / (x1 - x0) * pw; };
  auto py = [&](double y) { return top + (y1 - y) / (y1 - y0) * ph; };

  std::ostringstream svg;
  svg << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << width_px << "\" height=\"" << height_px
      << "\" viewBox=\"0 0 " << width_px << ' ' << height_px << "\" font-family=\"sans-serif\" font-size=\"12\">\n";
  svg << "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
  svg << "<text x=\"" << width_px / 2 << "\" y=\"22\" text-anchor=\"middle\" font-size=\"15\">" << Escape(title)
      << "</text>\n";
  if (!subtitle.empty()) {
    svg << "<text x=\"" << width_px / 2 << "\" y=\"40\" text-anchor=\"middle\" font-size=\"11\" fill=\"#555\">"
        << Escape(subtitle) << "</text>\n";
  }
  // Grid and ticks.
  const double xs = NiceStep(x1 - x0, 8), ys = NiceStep(y1 - y0, 6);
  svg << "<g stroke=\"#e0e0e0\" stroke-width=\"1\">\n";
  for (double x = std::ceil(x0 / xs) * xs; x <= x1; x += xs) {
    svg << "<line x1=\"" << Num(px(x)) << "\" y1=\"" << top << "\" x2=\"" << Num(px(x)) << "\" y2=\"" << top + ph
        << "\"/>\n";
  }
  for (double y = std::ceil(y0 / ys) * ys; y <= y1; y += ys) {
    svg << "<line x1=\"" << left << "\" y1=\"" << Num(py(y)) << "\" x2=\"" << left + pw << "\" y2=\"" << Num(py(y))
        << "\"/>\n";
  }
  svg << "</g>\n<g fill=\"#333\">\n";
  for (double x = std::ceil(x0 / xs) * xs; x <= x1; x += xs) {
    svg << "<text x=\"" << Num(px(x)) << "\" y=\"" << top + ph + 18 << "\" text-anchor=\"middle\">"
        << TickLabel(x, xs) << "</text>\n";
  }
  for (double y = std::ceil(y0 / ys) * ys; y <= y1; y += ys) {
    svg << "<text x=\"" << left - 6 << "\" y=\"" << Num(py(y) + 4) << "\" text-anchor=\"end\">" << TickLabel(y, ys)
        << "</text>\n";
  }
  svg << "</g>\n";
  svg << "<rect x=\"" << left << "\" y=\"" << top << "\" width=\"" << pw << "\" height=\"" << ph
      << "\" fill=\"none\" stroke=\"#333\"/>\n";
  svg << "<text x=\"" << Num(left + pw / 2) << "\" y=\"" << height_px - 15 << "\" text-anchor=\"middle\">"
      << Escape(x_label) << "</text>\n";
  svg << "<text transform=\"translate(18," << Num(top + ph / 2) << ") rotate(-90)\" text-anchor=\"middle\">"
      << Escape(y_label) << "</text>\n";

  // Data, clipped to the plot area.
  svg << "<clipPath id=\"area\"><rect x=\"" << left << "\" y=\"" << top << "\" width=\"" << pw << "\" height=\""
      << ph << "\"/></clipPath>\n<g clip-path=\"url(#area)\">\n";
  for (const SvgSeries& s : series) {
    if (s.points) {
      svg << "<g fill=\"" << s.color << "\">\n";
      for (std::size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
        if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) continue;
        svg << "<circle cx=\"" << Num(px(s.x[i])) << "\" cy=\"" << Num(py(s.y[i])) << "\" r=\"3\"/>\n";
      }
      svg << "</g>\n";
      continue;
    }
    svg << "<polyline fill=\"none\" stroke=\"" << s.color << "\" stroke-width=\"" << s.width_px << "\"";
    if (s.dashed) svg << " stroke-dasharray=\"6,4\"";
    svg << " points=\"";
    for (std::size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) continue;
      svg << Num(px(s.x[i])) << ',' << Num(py(s.y[i])) << ' ';
    }
    svg << "\"/>\n";
  }
  svg << "</g>\n";

  // Legend, top left inside the plot.
  double ly = top + 16;
  for (const SvgSeries& s : series) {
    if (s.label.empty()) continue;
    const double lx = left + 10;
    if (s.points) {
      svg << "<circle cx=\"" << lx + 12 << "\" cy=\"" << Num(ly - 4) << "\" r=\"3\" fill=\"" << s.color << "\"/>\n";
    } else {
      svg << "<line x1=\"" << lx << "\" y1=\"" << Num(ly - 4) << "\" x2=\"" << lx + 24 << "\" y2=\"" << Num(ly - 4)
          << "\" stroke=\"" << s.color << "\" stroke-width=\"2\"" << (s.dashed ? " stroke-dasharray=\"6,4\"" : "")
          << "/>\n";
    }
    svg << "<text x=\"" << lx + 30 << "\" y=\"" << Num(ly) << "\">" << Escape(s.label) << "</text>\n";
    ly += 16;
  }
  svg << "</svg>\n";
  return svg.str();
}

}  // namespace optix_eval
