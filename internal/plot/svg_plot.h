// Line charts as SVG text: panels of series against integer x ticks, a linear or log y axis,
// markers and a legend under each panel, in one document with a title and subtitle.
//
// Thread-safety: pure functions of their arguments.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "absl/strings/string_view.h"

namespace vrc::plot {

// One line of a panel: its points (x, y) in data units, drawn sorted by x; points with a
// non-finite y are left out (a gap in the data, not a zero).
struct Series {
  std::string name;   // the legend's text
  std::string color;  // an SVG colour ("#1f77b4")
  bool dashed = false;
  bool hollow = false;  // hollow markers (white fill)
  bool markers = true;  // a marker at every point
  double radius = 4.5;  // of the markers (px); larger for a series another may cover
  std::vector<std::pair<double, double>> xy;
};

// One chart, placed at (left, top) with a plot area of width x height px (y grows downwards).
// The x axis runs from 0 to 1.1 x the largest tick (at least 1), ticks labelled as integers. A
// linear y axis runs from 0 to a 1-2-5 step above 1.1 x the largest y; a log one over the whole
// decades around the positive y values, ticks at 1, 2 and 5 of each (y below the lowest decade
// is drawn at its bottom). A panel without finite y values is scaled as if its largest were 1.
struct Panel {
  double left = 0, top = 0, width = 0, height = 0;
  std::string title, x_label, y_label;
  std::vector<Series> series;
  std::vector<int> x_ticks;
  bool log_y = false;
};

// An SVG document (UTF-8) of width x height px: `title` and `subtitle` centred at the top, then
// the panels. Text is XML-escaped.
std::string SvgDocument(double width, double height, const std::string& title,
                        const std::string& subtitle, const std::vector<Panel>& panels);

// `text` with & < > " replaced by their XML entities.
std::string XmlEscape(absl::string_view text);

}  // namespace vrc::plot
