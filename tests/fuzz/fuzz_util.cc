#include "tests/fuzz/fuzz_util.h"

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <vector>

namespace vrc::fuzz {
namespace {

std::string* temp_dir = nullptr;

void RemoveTempDir() {
  if (temp_dir == nullptr) return;
  std::error_code ec;
  std::filesystem::remove_all(*temp_dir, ec);
}

}  // namespace

const std::string& TempDir() {
  if (temp_dir != nullptr) return *temp_dir;
  const char* tmp = std::getenv("TMPDIR");
  std::string pattern =
      std::string(tmp != nullptr && *tmp != '\0' ? tmp : "/tmp") + "/vrc-fuzz-XXXXXX";
  std::vector<char> buffer(pattern.begin(), pattern.end());
  buffer.push_back('\0');
  if (mkdtemp(buffer.data()) == nullptr) {
    std::perror("fuzz: mkdtemp");
    std::abort();
  }
  temp_dir = new std::string(buffer.data());
  std::atexit(RemoveTempDir);
  return *temp_dir;
}

std::string WriteTempFile(const std::string& name, const std::string& content) {
  const std::string path = TempDir() + "/" + name;
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << content;
  out.close();
  if (!out) {
    std::fprintf(stderr, "fuzz: cannot write %s\n", path.c_str());
    std::abort();
  }
  return path;
}

void Report(absl::string_view what, const absl::Status& status) {
  static const bool verbose = std::getenv("VRC_FUZZ_VERBOSE") != nullptr;
  if (verbose) {
    std::fprintf(stderr, "%.*s: %s\n", static_cast<int>(what.size()), what.data(),
                 status.ToString().c_str());
  }
}

void ExerciseModel(const model::RobotModel& model) {
  Eigen::VectorXd q(model.num_positions());
  for (int i = 0; i < model.num_positions(); ++i) {
    const model::JointLimits& limits = model.limits()[static_cast<size_t>(i)];
    q[i] = 0.5 * limits.lower + 0.5 * limits.upper;
  }
  if (!model.CheckConfiguration(q).ok()) return;
  std::vector<Eigen::Isometry3d> X_WL;
  model.CalcLinkPoses(q, &X_WL);
  (void)model.CalcEndEffectorPose(q);
  (void)model.CalcEndEffectorJacobian(q);
  for (const std::string& name : model.NamedConfigurationNames()) {
    (void)model.NamedConfiguration(name);
  }
}

}  // namespace vrc::fuzz
