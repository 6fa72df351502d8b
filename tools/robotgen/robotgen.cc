// vrc-robotgen: writes the bundled six-module PowerCube-style arm (URDF, binary STL collision
// meshes, MoveIt joint limits, package.xml) into a directory. Deterministic: the build runs it,
// and the same sources always give the same files.
//
//   vrc-robotgen --out build/share/vrc/robots/powercube6
#include <cstdio>
#include <cstring>
#include <string>

#include "tools/robotgen/powercube_design.h"

namespace {

int Usage(const char* argv0) {
  std::fprintf(stderr, "usage: %s --out DIR [--quiet]\n", argv0);
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  std::string out;
  bool quiet = false;
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--out") == 0 && i + 1 < argc) {
      out = argv[++i];
    } else if (std::strcmp(argv[i], "--quiet") == 0) {
      quiet = true;
    } else {
      return Usage(argv[0]);
    }
  }
  if (out.empty()) return Usage(argv[0]);

  const vrc::robotgen::RobotDesign design = vrc::robotgen::PowerCube6();
  const absl::Status status = vrc::robotgen::WriteRobot(design, out);
  if (!status.ok()) {
    std::fprintf(stderr, "vrc-robotgen: %s\n", std::string(status.message()).c_str());
    return 1;
  }
  if (!quiet) {
    size_t total = 0;
    for (const vrc::robotgen::LinkDesign& link : design.links) {
      const size_t n = vrc::robotgen::MeshLink(link).triangles.size();
      total += n;
      std::printf("%-10s %7zu triangles\n", link.name.c_str(), n);
    }
    std::printf("%-10s %7zu triangles -> %s\n", "total", total, out.c_str());
  }
  return 0;
}
