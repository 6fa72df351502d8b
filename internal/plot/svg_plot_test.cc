#include "internal/plot/svg_plot.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>
#include <vector>

namespace vrc::plot {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;

// Counts of `<name` openings and of their closings (`</name>` or a self-closing `/>`), a check
// that the elements nest: every element opened is closed, and the text has no stray '<'.
void ExpectWellFormed(const std::string& svg) {
  ASSERT_EQ(svg.rfind("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n", 0), 0u);
  std::vector<std::string> open;
  size_t at = svg.find("?>") + 2;
  while ((at = svg.find('<', at)) != std::string::npos) {
    const size_t end = svg.find('>', at);
    ASSERT_NE(end, std::string::npos) << "unterminated tag at " << at;
    const std::string tag = svg.substr(at + 1, end - at - 1);
    ASSERT_EQ(tag.find('<'), std::string::npos) << "'<' inside the tag " << tag;
    if (tag[0] == '/') {
      ASSERT_FALSE(open.empty()) << "closing " << tag << " with nothing open";
      EXPECT_EQ("/" + open.back(), tag);
      open.pop_back();
    } else if (tag.back() != '/') {
      open.push_back(tag.substr(0, tag.find(' ')));
    }
    at = end + 1;
  }
  EXPECT_TRUE(open.empty()) << "left open: " << open.back();
}

Panel LinearPanel() {
  Panel p{100, 50,        220,  100, "Throughput", "pods (processes)", "checks per second",
          {},  {0, 1, 2}, false};
  p.series.push_back(Series{"measured", "#1f77b4", false, false, true, 4.5, {{2, 50}, {1, 25}}});
  return p;
}

TEST(SvgDocumentTest, WellFormedWithTitlesAndAxisLabels) {
  const std::string svg = SvgDocument(400, 300, "A & B", "run <1>", {LinearPanel()});
  ExpectWellFormed(svg);
  EXPECT_THAT(svg, HasSubstr("width=\"400\" height=\"300\" viewBox=\"0 0 400 300\""));
  EXPECT_THAT(svg, HasSubstr(">A &amp; B</text>"));
  EXPECT_THAT(svg, HasSubstr(">run &lt;1&gt;</text>"));
  EXPECT_THAT(svg, HasSubstr(">Throughput</text>"));
  EXPECT_THAT(svg, HasSubstr(">pods (processes)</text>"));
  EXPECT_THAT(svg, HasSubstr("rotate(-90"));  // the y label, upright along the axis
  EXPECT_THAT(svg, HasSubstr(">checks per second</text>"));
  EXPECT_THAT(svg, HasSubstr(">measured</text>"));  // the legend
  EXPECT_EQ(svg.substr(svg.size() - 7), "</svg>\n");
}

TEST(SvgDocumentTest, PlacesAPointOnTheLinearScale) {
  const std::string svg = SvgDocument(400, 300, "t", "s", {LinearPanel()});
  // x: 100 + 220 * 2 / (1.1 * 2) = 300. y: the largest 50 -> 1.1 * 50 = 55 in steps of 20 -> axis
  // 0..60, so 50 sits at 50 + 100 - 100 * 50 / 60 = 66.7.
  EXPECT_THAT(svg, HasSubstr("<circle cx=\"300.0\" cy=\"66.7\" r=\"4.5\" fill=\"#1f77b4\""));
  // (1, 25): x 200, y 150 - 100 * 25 / 60 = 108.3; the line joins the points sorted by x.
  EXPECT_THAT(svg, HasSubstr("<polyline points=\"200.0,108.3 300.0,66.7 \""));
  // The ticks of the y axis: 0, 20, 40, 60.
  for (const char* label : {">0</text>", ">20</text>", ">40</text>", ">60</text>"}) {
    EXPECT_THAT(svg, HasSubstr(label));
  }
  EXPECT_THAT(svg, Not(HasSubstr(">80</text>")));
}

TEST(SvgDocumentTest, PlacesPointsOnTheLogScaleAndSkipsNonFinite) {
  Panel p = LinearPanel();
  p.log_y = true;
  p.series[0].hollow = true;
  p.series[0].xy = {{1, 1}, {2, 100}, {0, std::numeric_limits<double>::quiet_NaN()}};
  const std::string svg = SvgDocument(400, 300, "t", "s", {p});
  ExpectWellFormed(svg);
  // Decades 1..100: 1 at the bottom (150), 100 at the top (50).
  EXPECT_THAT(svg, HasSubstr("<circle cx=\"200.0\" cy=\"150.0\" r=\"4.5\" fill=\"white\""));
  EXPECT_THAT(svg, HasSubstr("<circle cx=\"300.0\" cy=\"50.0\""));
  EXPECT_THAT(svg, Not(HasSubstr("cx=\"100.0\"")));  // the NaN at x = 0 is not drawn
  for (const char* label : {">1</text>", ">2</text>", ">5</text>", ">10</text>", ">100</text>"}) {
    EXPECT_THAT(svg, HasSubstr(label));
  }
}

TEST(SvgDocumentTest, AnEmptyPanelStillHasItsAxes) {
  const std::string svg =
      SvgDocument(400, 300, "t", "s", {Panel{100, 50, 220, 100, "Empty", "x", "y", {}, {}, false}});
  ExpectWellFormed(svg);
  EXPECT_THAT(svg, HasSubstr(">Empty</text>"));
  EXPECT_THAT(svg, HasSubstr("<polyline points=\"100.0,50.0 100.0,150.0 320.0,150.0\""));
  EXPECT_THAT(svg, Not(HasSubstr("<circle")));
}

TEST(XmlEscapeTest, EscapesTheFourSpecialCharacters) {
  EXPECT_EQ(XmlEscape("a<b>&\"c'"), "a&lt;b&gt;&amp;&quot;c'");
}

}  // namespace
}  // namespace vrc::plot
