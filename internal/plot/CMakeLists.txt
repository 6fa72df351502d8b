# vrc::plot: SVG line charts (the benches' figures).
vrc_library(plot SRCS svg_plot.cc DEPS absl::strings absl::str_format)
vrc_test(plot_test SRCS svg_plot_test.cc DEPS vrc::plot)
