#include "internal/plot/svg_plot.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include "absl/strings/str_format.h"

namespace vrc::plot {
namespace {

// A tick step of 1, 2 or 5 times a power of ten giving about `ticks` intervals up to max_value.
double NiceStep(double max_value, int ticks) {
  if (!(max_value > 0) || !std::isfinite(max_value)) return 1;
  const double raw = max_value / ticks;
  const double power = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0, 10.0}) {
    if (m * power >= raw) return m * power;
  }
  return 10 * power;
}

std::string TickLabel(double v, double step) {
  if (step >= 1) return absl::StrFormat("%.0f", v);
  const int decimals = static_cast<int>(std::ceil(-std::log10(step)));
  return absl::StrFormat("%.*f", decimals, v);
}

// One panel: axes from 0 to the data maxima, ticks, labels, polylines with markers, legend.
void AppendPanel(const Panel& panel, std::string* svg) {
  const double left = panel.left, top = panel.top, width = panel.width, height = panel.height;
  const std::vector<Series>& series = panel.series;
  const std::vector<int>& x_ticks = panel.x_ticks;
  const bool log_y = panel.log_y;
  double x_max = 1, y_max = 0, y_min_positive = std::numeric_limits<double>::infinity();
  for (int x : x_ticks) x_max = std::max(x_max, static_cast<double>(x));
  for (const Series& s : series) {
    for (const auto& [x, y] : s.xy) {
      if (!std::isfinite(y)) continue;
      y_max = std::max(y_max, y);
      if (y > 0) y_min_positive = std::min(y_min_positive, y);
    }
  }
  if (!(y_max > 0)) y_max = 1;
  if (!std::isfinite(y_min_positive)) y_min_positive = y_max;
  // Linear: 0 to a 1-2-5 step above the maximum. Log: whole decades around the data, ticks at
  // 1, 2 and 5 of each (a p50 of 1 ms stays readable beside a p99 of 100 ms).
  std::vector<double> y_ticks;
  double y_lo = 0, y_hi = 0, y_step = 1;
  if (log_y) {
    y_lo = std::pow(10.0, std::floor(std::log10(y_min_positive)));
    y_hi = std::pow(10.0, std::ceil(std::log10(y_max)));
    if (y_hi <= y_lo) y_hi = 10 * y_lo;
    for (double decade = y_lo; decade < y_hi * 1.001; decade *= 10) {
      for (double m : {1.0, 2.0, 5.0}) {
        if (m * decade <= y_hi * 1.001) y_ticks.push_back(m * decade);
      }
    }
  } else {
    y_step = NiceStep(y_max * 1.1, 5);
    y_hi = std::ceil(y_max * 1.1 / y_step) * y_step;
    for (double y = 0; y <= y_hi * (1 + 1e-9); y += y_step) y_ticks.push_back(y);
  }
  auto px = [&](double x) { return left + width * x / (x_max * 1.1); };
  auto py = [&](double y) {
    if (log_y) {
      const double f = (std::log10(std::max(y, y_lo)) - std::log10(y_lo)) /
                       (std::log10(y_hi) - std::log10(y_lo));
      return top + height - height * f;
    }
    return top + height - height * y / y_hi;
  };
  absl::StrAppendFormat(svg,
                        "<text x=\"%.1f\" y=\"%.1f\" font-size=\"15\" font-weight=\"bold\" "
                        "text-anchor=\"middle\">%s</text>\n",
                        left + width / 2, top - 14, XmlEscape(panel.title));
  // Grid and y ticks.
  for (double y : y_ticks) {
    const std::string label = log_y ? absl::StrFormat("%g", y) : TickLabel(y, y_step);
    absl::StrAppendFormat(
        svg,
        "<line x1=\"%.1f\" y1=\"%.1f\" x2=\"%.1f\" y2=\"%.1f\" stroke=\"#ddd\"/>\n"
        "<text x=\"%.1f\" y=\"%.1f\" font-size=\"12\" text-anchor=\"end\">%s"
        "</text>\n",
        left, py(y), left + width, py(y), left - 6, py(y) + 4, label);
  }
  for (int x : x_ticks) {
    absl::StrAppendFormat(
        svg,
        "<line x1=\"%.1f\" y1=\"%.1f\" x2=\"%.1f\" y2=\"%.1f\" stroke=\"#333\"/>\n"
        "<text x=\"%.1f\" y=\"%.1f\" font-size=\"12\" text-anchor=\"middle\">%d"
        "</text>\n",
        px(x), top + height, px(x), top + height + 5, px(x), top + height + 19, x);
  }
  // Axes.
  absl::StrAppendFormat(svg,
                        "<polyline points=\"%.1f,%.1f %.1f,%.1f %.1f,%.1f\" fill=\"none\" "
                        "stroke=\"#333\"/>\n",
                        left, top, left, top + height, left + width, top + height);
  absl::StrAppendFormat(svg,
                        "<text x=\"%.1f\" y=\"%.1f\" font-size=\"13\" text-anchor=\"middle\">%s"
                        "</text>\n",
                        left + width / 2, top + height + 40, XmlEscape(panel.x_label));
  absl::StrAppendFormat(svg,
                        "<text x=\"%.1f\" y=\"%.1f\" font-size=\"13\" text-anchor=\"middle\" "
                        "transform=\"rotate(-90 %.1f %.1f)\">%s</text>\n",
                        left - 58, top + height / 2, left - 58, top + height / 2,
                        XmlEscape(panel.y_label));
  // Data.
  int legend_row = 0;
  for (const Series& s : series) {
    std::vector<std::pair<double, double>> xy;
    for (const auto& p : s.xy) {
      if (std::isfinite(p.second)) xy.push_back(p);
    }
    std::sort(xy.begin(), xy.end());
    std::string points;
    for (const auto& [x, y] : xy) absl::StrAppendFormat(&points, "%.1f,%.1f ", px(x), py(y));
    const std::string dash = s.dashed ? " stroke-dasharray=\"6,4\"" : "";
    if (xy.size() > 1) {
      absl::StrAppendFormat(
          svg, "<polyline points=\"%s\" fill=\"none\" stroke=\"%s\" stroke-width=\"2\"%s/>\n",
          points, s.color, dash);
    }
    if (s.markers) {
      for (const auto& [x, y] : xy) {
        absl::StrAppendFormat(
            svg,
            "<circle cx=\"%.1f\" cy=\"%.1f\" r=\"%.1f\" fill=\"%s\" stroke=\"%s\" "
            "stroke-width=\"2\"/>\n",
            px(x), py(y), s.radius, s.hollow ? "white" : s.color, s.color);
      }
    }
    // Legend under the panel, clear of the data.
    const double lx = left, ly = top + height + 62 + 18 * legend_row++;
    absl::StrAppendFormat(svg,
                          "<line x1=\"%.1f\" y1=\"%.1f\" x2=\"%.1f\" y2=\"%.1f\" stroke=\"%s\" "
                          "stroke-width=\"2\"%s/>\n"
                          "<circle cx=\"%.1f\" cy=\"%.1f\" r=\"4\" fill=\"%s\" stroke=\"%s\" "
                          "stroke-width=\"2\" visibility=\"%s\"/>\n"
                          "<text x=\"%.1f\" y=\"%.1f\" font-size=\"12\">%s</text>\n",
                          lx, ly, lx + 26, ly, s.color, dash, lx + 13, ly,
                          s.hollow ? "white" : s.color, s.color, s.markers ? "visible" : "hidden",
                          lx + 32, ly + 4, XmlEscape(s.name));
  }
}

}  // namespace

std::string XmlEscape(absl::string_view text) {
  std::string out;
  for (const char c : text) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      default:
        out.push_back(c);
    }
  }
  return out;
}

std::string SvgDocument(double width, double height, const std::string& title,
                        const std::string& subtitle, const std::vector<Panel>& panels) {
  std::string svg = absl::StrFormat(
      "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
      "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"%.0f\" height=\"%.0f\" "
      "viewBox=\"0 0 %.0f %.0f\" font-family=\"DejaVu Sans, Helvetica, Arial, sans-serif\">\n"
      "<rect width=\"100%%\" height=\"100%%\" fill=\"white\"/>\n"
      "<text x=\"%.0f\" y=\"26\" font-size=\"18\" font-weight=\"bold\" text-anchor=\"middle\">"
      "%s</text>\n"
      "<text x=\"%.0f\" y=\"46\" font-size=\"12\" text-anchor=\"middle\" fill=\"#444\">%s"
      "</text>\n",
      width, height, width, height, width / 2, XmlEscape(title), width / 2, XmlEscape(subtitle));
  for (const Panel& panel : panels) AppendPanel(panel, &svg);
  svg += "</svg>\n";
  return svg;
}

}  // namespace vrc::plot
