// For the tests that hold collision checkers against collisiond pods: the bundled Pick & Place
// problem and pods of this build tree serving its robot on loopback.
#pragma once

#include <cstdlib>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/str_cat.h"
#include "internal/cli/problem.h"
#include "internal/collision/allowed_collision_matrix.h"
#include "internal/collision/fcl_checker.h"
#include "internal/testing/service_process.h"

namespace vrc::testing {

// The bundled pick-place problem, with VRC_DATA_DIR set to this build tree's data.
inline absl::StatusOr<cli::Problem> LoadPickPlace() {
  setenv("VRC_DATA_DIR", (std::string(VRC_BINARY_DIR) + "/share/vrc").c_str(), 1);
  cli::ProblemFlags flags;
  flags.scenario = "pick-place";
  return cli::LoadProblem(flags);
}

// A collisiond for the problem's robot on 127.0.0.1 (a free port), metrics off, `threads` worker
// threads, then `extra` flags.
inline absl::StatusOr<std::unique_ptr<ServiceProcess>> StartPod(
    const cli::Problem& problem, int threads, const std::vector<std::string>& extra = {}) {
  std::vector<std::string> args = {"--plaintext",         "--listen",      "127.0.0.1:0",
                                   "--metrics-listen",    "none",          "--threads",
                                   absl::StrCat(threads), "--robot",       problem.robot_urdf,
                                   "--tip-link",          problem.tip_link};
  args.insert(args.end(), extra.begin(), extra.end());
  return ServiceProcess::Start(std::string(VRC_BINARY_DIR) + "/bin/collisiond", args);
}

// What a test suite of remote checkers shares: the problem, the planner's collision set-up (the
// default allowed-collision matrix, no padding) and two pods with 2 threads each.
struct PickPlacePods {
  cli::Problem problem;
  collision::FclOptions fcl;
  std::unique_ptr<ServiceProcess> pods[2];

  static absl::StatusOr<std::unique_ptr<PickPlacePods>> Start() {
    auto env = std::make_unique<PickPlacePods>();
    absl::StatusOr<cli::Problem> problem = LoadPickPlace();
    if (!problem.ok()) return problem.status();
    env->problem = *std::move(problem);
    env->fcl.acm = collision::ComputeAllowedCollisionMatrix(*env->problem.robot, {});
    for (auto& pod : env->pods) {
      absl::StatusOr<std::unique_ptr<ServiceProcess>> started = StartPod(env->problem, 2);
      if (!started.ok()) return started.status();
      pod = *std::move(started);
    }
    return env;
  }
  // The collision model hash the pods report.
  std::string collision_model_hash() const {
    return collision::CollisionModelHash(*problem.robot, fcl.padding_m, *fcl.acm);
  }
  // "ipv4:" and the addresses of the first `count` (1 or 2) pods.
  std::string Target(int count) const {
    std::string target = "ipv4:" + pods[0]->address();
    if (count > 1) absl::StrAppend(&target, ",", pods[1]->address());
    return target;
  }
};

}  // namespace vrc::testing
