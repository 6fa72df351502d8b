// hmi: the calling instance of the paper. `hmi plan --local` plans in-process (no services).
//
// Exit codes: 0 success, 1 planning failed (the error is printed, and in the JSON), 2 bad usage.
#include <cstdio>
#include <fstream>
#include <iostream>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "internal/cli/flags.h"
#include "internal/cli/plan_command.h"
#include "internal/cli/problem.h"
#include "internal/collision/fcl_checker.h"
#include "internal/planning/planner.h"

namespace vrc {
namespace {

constexpr char kUsage[] =
    "hmi <command> [flags]\n\ncommands:\n"
    "  plan --local   plan in-process and print the result (see hmi plan --help)\n";

int Fail(int code, const absl::Status& status) {
  std::fprintf(stderr, "hmi: %s\n", std::string(status.message()).c_str());
  return code;
}

int Plan(const std::vector<std::string>& args) {
  cli::FlagSet flags(
      "hmi plan --local (--scenario pick-place | --robot URDF [--scene YAML] --start-joints ... "
      "(--goal-joints ... | --goal-pose x,y,z,rx,ry,rz)) [--type ptp|lin|circ|rrt] [--json]");
  cli::ProblemFlags problem_flags;
  cli::PlannerFlags planner_flags;
  bool local = false, json = false, quiet = false;
  std::string out;
  flags.Add("local", &local, "plan in this process (no planner service)");
  problem_flags.Register(&flags);
  planner_flags.Register(&flags);
  flags.Add("json", &json, "print one JSON object instead of the summary");
  flags.Add("out", &out, "also write the JSON object to this file");
  flags.Add("quiet", &quiet, "no progress lines on stderr");
  if (absl::Status s = flags.Parse(args); !s.ok()) return Fail(2, s);
  if (flags.help_requested()) {
    std::cout << flags.Help();
    return 0;
  }
  if (!local) {
    return Fail(2, absl::InvalidArgumentError(
                       "hmi plan: pass --local (planning through the planner service comes with "
                       "the services; this build plans in-process only)"));
  }
  absl::StatusOr<cli::Problem> problem = cli::LoadProblem(problem_flags);
  if (!problem.ok()) return Fail(2, problem.status());
  absl::StatusOr<planning::PlanRequest> request = cli::BuildRequest(*problem, planner_flags);
  if (!request.ok()) return Fail(2, request.status());
  collision::FclOptions fcl_options;
  fcl_options.padding_m = planner_flags.padding_m;
  auto checker =
      collision::FclCollisionChecker::Create(*problem->robot, problem->scene, fcl_options);
  if (!checker.ok()) return Fail(2, checker.status());

  if (!quiet && !json) {
    request->rrt.progress_every = 5000;
    request->rrt.on_progress = [](const planning::RrtProgress& p) {
      std::fprintf(stderr, "  ... iteration %d: tree %d nodes, %llu CD queries, closest %.3f m\n",
                   p.iteration, p.tree_size, static_cast<unsigned long long>(p.cd_queries),
                   p.best_goal_distance_m);
    };
  }
  const absl::StatusOr<planning::PlanResult> result =
      planning::Plan(*problem->robot, **checker, *request);
  const nlohmann::json report = cli::PlanToJson(*request, result, (*checker)->model_hash());
  if (!out.empty()) {
    std::ofstream file(out);
    file << report.dump(1) << "\n";
    if (!file) return Fail(1, absl::InternalError(absl::StrCat("cannot write --out ", out)));
  }
  if (json) {
    std::cout << report.dump() << "\n";
  } else {
    std::cout << cli::PlanSummary(*problem, *request, result);
  }
  if (!result.ok()) {
    if (json) std::fprintf(stderr, "hmi: %s\n", std::string(result.status().message()).c_str());
    return 1;
  }
  return 0;
}

}  // namespace
}  // namespace vrc

int main(int argc, char** argv) {
  std::vector<std::string> args(argv + 1, argv + argc);
  if (args.empty() || args[0] == "--help" || args[0] == "-h" || args[0] == "help") {
    std::cout << vrc::kUsage;
    return args.empty() ? 2 : 0;
  }
  const std::string command = args[0];
  args.erase(args.begin());
  if (command == "plan") return vrc::Plan(args);
  std::fprintf(stderr, "hmi: unknown command '%s'\n%s", command.c_str(), vrc::kUsage);
  return 2;
}
