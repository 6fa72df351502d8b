#include "cmd/vrcbench/mbm.h"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "internal/cli/flags.h"
#include "internal/cli/plan_command.h"
#include "internal/cli/problem.h"
#include "internal/collision/fcl_checker.h"
#include "internal/common/status_macros.h"
#include "internal/interpolation/ptp.h"
#include "internal/peers/ompl_planner.h"
#include "internal/planning/connect.h"
#include "internal/planning/planner.h"
#include "internal/planning/rrt.h"
#include "internal/statistics/statistics.h"

namespace vrc::bench {
namespace {

int Fail(int code, const absl::Status& s) {
  std::fprintf(stderr, "vrcbench mbm: %s\n", std::string(s.message()).c_str());
  return code;
}

// The planners this bench knows, by their --planners name, with their OMPL log names.
struct PlannerSpec {
  std::string name;      // connect | ompl-rrtconnect | ompl-rrt
  std::string log_name;  // the OMPL log's planner name
  std::optional<peers::OmplAlgorithm> ompl;
};

absl::StatusOr<std::vector<PlannerSpec>> ParsePlanners(const std::string& text) {
  std::vector<PlannerSpec> out;
  for (absl::string_view name : absl::StrSplit(text, ',', absl::SkipEmpty())) {
    if (name == "connect") {
      out.push_back({"connect", "vrc_CONNECT", std::nullopt});
    } else if (name == "ompl-rrtconnect") {
      out.push_back({"ompl-rrtconnect", "geometric_RRTConnect", peers::OmplAlgorithm::kRrtConnect});
    } else if (name == "ompl-rrt") {
      out.push_back({"ompl-rrt", "geometric_RRT", peers::OmplAlgorithm::kRrt});
    } else {
      return absl::InvalidArgumentError(
          absl::StrCat("--planners: unknown '", name, "' (connect, ompl-rrtconnect, ompl-rrt)"));
    }
  }
  if (out.empty()) return absl::InvalidArgumentError("--planners names no planner");
  return out;
}

// One planner run on one problem.
struct Run {
  std::string family;
  std::string problem;  // "request0001"
  int number = 0;       // 1
  std::string planner;
  bool planned = true;          // false: the problem could not be read (see reason)
  bool planner_solved = false;  // the planner says so
  bool solved = false;          // and the path checks out on the second checker
  std::string reason;           // why not solved
  double time_s = 0;            // the planner call, wall clock
  double search_time_s = 0;     // the search alone (CONNECT's rrt_time_s; OMPL: time_s)
  double path_length = 0;       // joint-space L2
  double duration_s = 0;        // trajectory duration
  int waypoints = 0;
  int tree_size = 0;
  uint64_t cd_queries = 0;
  uint64_t search_cd_queries = 0;  // of which the search (CONNECT's rrt_cd_queries; OMPL: all)
};

Run NewRun(const std::string& family, const std::string& number, const PlannerSpec& planner) {
  Run run;
  run.family = family;
  run.problem = "request" + number;
  run.number = std::atoi(number.c_str());
  run.planner = planner.name;
  return run;
}

void ReportUnsolved(const Run& run) {
  std::fprintf(stderr, "vrcbench mbm: %s/%s %s unsolved: %s\n", run.family.c_str(),
               run.problem.c_str(), run.planner.c_str(), run.reason.c_str());
}

double PathLength(const std::vector<Eigen::VectorXd>& path) {
  double length = 0;
  for (size_t k = 0; k + 1 < path.size(); ++k) length += (path[k + 1] - path[k]).norm();
  return length;
}

// "" when `path` runs from the problem's start to its goal through free space at `resolution`
// on `validator`; otherwise why not.
absl::StatusOr<std::string> PathProblem(const cli::Problem& problem,
                                        collision::CollisionChecker& validator,
                                        const std::vector<Eigen::VectorXd>& path,
                                        double resolution) {
  if (path.size() < 2) return std::string("the path has fewer than 2 configurations");
  if ((path.front() - problem.q_start).norm() > 1e-9) return std::string("does not start at start");
  if ((path.back() - *problem.q_goal).norm() > 1e-6) return std::string("does not end at the goal");
  for (size_t k = 0; k + 1 < path.size(); ++k) {
    VRC_ASSIGN_OR_RETURN(bool free,
                         planning::IsMotionFeasible(*problem.robot, validator, path[k], path[k + 1],
                                                    std::nullopt, resolution));
    if (!free) return absl::StrCat("segment ", k, " is not free on the second checker");
  }
  return std::string();
}

struct Summary {
  int problems = 0, solved = 0;
  double time_median = 0, time_mean = 0, time_p95 = 0, search_median = 0;
  double length_median = 0, duration_median = 0, cd_median = 0, search_cd_median = 0;
};

Summary Summarise(const std::vector<const Run*>& runs) {
  std::vector<double> times, search, lengths, durations, cd, search_cd;
  Summary s;
  for (const Run* r : runs) {
    ++s.problems;
    if (!r->planned) continue;  // counted unsolved, but it has no time or queries
    times.push_back(r->time_s);
    search.push_back(r->search_time_s);
    cd.push_back(static_cast<double>(r->cd_queries));
    search_cd.push_back(static_cast<double>(r->search_cd_queries));
    if (r->solved) {
      ++s.solved;
      lengths.push_back(r->path_length);
      durations.push_back(r->duration_s);
    }
  }
  s.time_median = statistics::Median(times);
  s.time_mean = statistics::MeanAndSd(times).mean;
  s.time_p95 = statistics::NearestRankQuantile(times, 0.95);
  s.search_median = statistics::Median(search);
  s.length_median = statistics::Median(lengths);
  s.duration_median = statistics::Median(durations);
  s.cd_median = statistics::Median(cd);
  s.search_cd_median = statistics::Median(search_cd);
  return s;
}

nlohmann::json RowJson(const std::string& family, const std::string& planner, const Summary& s) {
  return {{"family", family},
          {"planner", planner},
          {"problems", s.problems},
          {"solved", s.solved},
          {"time_s", {{"median", s.time_median}, {"mean", s.time_mean}, {"p95", s.time_p95}}},
          {"search_time_s", {{"median", s.search_median}}},
          {"path_length", {{"median", s.length_median}}},
          {"duration_s", {{"median", s.duration_median}}},
          {"cd_queries", {{"median", s.cd_median}}},
          {"search_cd_queries", {{"median", s.search_cd_median}}}};
}

std::string Hostname() {
  char name[256] = {};
  if (gethostname(name, sizeof(name) - 1) != 0) return "UNKNOWN";
  return name;
}

std::string IsoNow() {
  const std::time_t now = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&now, &tm);
  char buffer[32];
  std::strftime(buffer, sizeof(buffer), "%Y-%m-%dT%H:%M:%S", &tm);
  return buffer;
}

// OMPL 1.5's PlannerStatus::asString, in enum order (the log's "status" enum).
constexpr const char* kOmplStatus[] = {
    "Unknown status",         "Invalid start", "Invalid goal",
    "Unrecognized goal type", "Timeout",       "Approximate solution",
    "Exact solution",         "Crash",         "Abort"};
constexpr int kStatusInvalidStart = 1, kStatusTimeout = 4, kStatusExact = 6, kStatusAbort = 8;

// OMPL's benchmark log (ompl::tools::Benchmark::saveResultsToStream, as
// ompl_benchmark_statistics.py reads it): one experiment, one planner block per planner with a
// run per problem; two enums (OMPL's status, and the family).
absl::Status WriteOmplLog(const std::string& path, const std::vector<PlannerSpec>& planners,
                          const std::vector<std::string>& families, const std::vector<Run>& runs,
                          const std::string& setup, const std::string& started, double time_limit_s,
                          double total_s) {
  std::ofstream out(path);
  if (!out) return absl::InvalidArgumentError(absl::StrCat("--ompl-log: cannot write ", path));
  int runs_per_planner = 0;
  for (const Run& r : runs) runs_per_planner += r.planner == planners.front().name ? 1 : 0;
  out << "vrc version 0.1.0\n";
  out << "Experiment MotionBenchMaker_" << absl::StrJoin(families, "_") << "\n";
  out << "Running on " << Hostname() << "\n";
  out << "Starting at " << started << "\n";
  out << "<<<|\n" << setup << "|>>>\n";
  out << "1 is the random seed\n";
  out << time_limit_s << " seconds per run\n";
  out << "0 MB per run\n";
  out << runs_per_planner << " runs per planner\n";
  out << total_s << " seconds spent to collect the data\n";
  out << "2 enum types\n";
  out << "status|" << absl::StrJoin(kOmplStatus, "|") << "\n";
  out << "family|" << absl::StrJoin(families, "|") << "\n";
  out << planners.size() << " planners\n";
  // Property names as OMPL writes them (the last word the type), sorted as OMPL sorts them.
  const std::vector<std::string> properties = {"approximate solution BOOLEAN",
                                               "cd queries INTEGER",
                                               "correct solution BOOLEAN",
                                               "family ENUM",
                                               "graph states INTEGER",
                                               "problem INTEGER",
                                               "solution length REAL",
                                               "solution segments INTEGER",
                                               "solved BOOLEAN",
                                               "status ENUM",
                                               "time REAL",
                                               "trajectory duration REAL"};
  for (const PlannerSpec& planner : planners) {
    out << planner.log_name << "\n";
    out << "0 common properties\n";
    out << properties.size() << " properties for each run\n";
    for (const std::string& p : properties) out << p << "\n";
    std::vector<const Run*> mine;
    for (const Run& r : runs) {
      if (r.planner == planner.name) mine.push_back(&r);
    }
    out << mine.size() << " runs\n";
    for (const Run* r : mine) {
      const int family = static_cast<int>(std::find(families.begin(), families.end(), r->family) -
                                          families.begin());
      int status = kStatusExact;
      if (!r->planner_solved) {
        status =
            absl::StrContains(r->reason, "start") ? kStatusInvalidStart
            : absl::StrContains(r->reason, "time limit") || absl::StrContains(r->reason, "no path")
                ? kStatusTimeout
                : kStatusAbort;
      }
      // Unsolved runs leave the path's fields empty (the script reads them as NULL).
      const std::string length = r->solved ? absl::StrCat(r->path_length) : "";
      const std::string segments = r->solved ? absl::StrCat(r->waypoints - 1) : "";
      const std::string duration = r->solved ? absl::StrCat(r->duration_s) : "";
      out << 0 << "; " << r->cd_queries << "; " << (r->solved ? 1 : 0) << "; " << family << "; "
          << r->tree_size << "; " << r->number << "; " << length << "; " << segments << "; "
          << (r->planner_solved ? 1 : 0) << "; " << status << "; "
          << (r->planned ? absl::StrCat(r->time_s) : "") << "; " << duration << "; \n";
    }
    out << ".\n";
  }
  out.close();
  if (!out) return absl::InternalError(absl::StrCat("--ompl-log: writing ", path, " failed"));
  return absl::OkStatus();
}

}  // namespace

int Mbm(const std::vector<std::string>& args) {
  cli::FlagSet flags(
      "vrcbench mbm --robot URDF --srdf SRDF --group GROUP --package-path DIR --problems DIR "
      "[--families a,b] [--problems-per-family N] [--planners connect,ompl-rrtconnect,ompl-rrt] "
      "[--time-limit S] [--json] [--ompl-log FILE]");
  cli::ProblemFlags problem_flags;
  std::string problems_dir, families_text, planners_text = "connect,ompl-rrtconnect,ompl-rrt";
  std::string ompl_log;
  int per_family = 0;
  double time_limit_s = 10;
  bool json = false;
  flags.Add("robot", &problem_flags.robot, "URDF of the robot");
  flags.Add("package-path", &problem_flags.package_paths, "directory searched for package:// URIs");
  cli::RegisterMoveItFlags(&flags, &problem_flags.srdf, &problem_flags.group,
                           &problem_flags.held_joints);
  flags.Add("problems", &problems_dir,
            "MotionBenchMaker folder: one subfolder per family, sceneNNNN.yaml + requestNNNN.yaml");
  flags.Add("families", &families_text, "comma-separated families (default: every subfolder)");
  flags.Add("problems-per-family", &per_family, "the first N problems of each family (0: all)");
  flags.Add("planners", &planners_text, "comma-separated: connect, ompl-rrtconnect, ompl-rrt");
  flags.Add("time-limit", &time_limit_s, "time limit of one planner run (s)");
  flags.Add("json", &json, "print JSON instead of the table");
  flags.Add("ompl-log", &ompl_log, "also write OMPL's benchmark log format to this file");
  if (absl::Status s = flags.Parse(args); !s.ok()) return Fail(2, s);
  if (flags.help_requested()) {
    std::cout << flags.Help();
    return 0;
  }
  if (problem_flags.robot.empty() || problems_dir.empty()) {
    return Fail(2, absl::InvalidArgumentError("vrcbench mbm needs --robot and --problems"));
  }
  if (per_family < 0) return Fail(2, absl::InvalidArgumentError("--problems-per-family < 0"));
  if (!(time_limit_s > 0) || !std::isfinite(time_limit_s)) {
    return Fail(2, absl::InvalidArgumentError("--time-limit must be > 0"));
  }
  absl::StatusOr<std::vector<PlannerSpec>> planners = ParsePlanners(planners_text);
  if (!planners.ok()) return Fail(2, planners.status());

  std::error_code ec;
  if (!std::filesystem::is_directory(problems_dir, ec)) {
    return Fail(2, absl::NotFoundError(absl::StrCat("--problems: no directory ", problems_dir)));
  }
  std::vector<std::string> families;
  if (families_text.empty()) {
    for (const auto& entry : std::filesystem::directory_iterator(problems_dir, ec)) {
      if (entry.is_directory()) families.push_back(entry.path().filename().string());
    }
    std::sort(families.begin(), families.end());
  } else {
    families = absl::StrSplit(families_text, ',', absl::SkipEmpty());
  }
  // Each family's problems: request*.yaml with their scene*.yaml, in name order.
  std::map<std::string, std::vector<std::string>> numbers;
  for (const std::string& family : families) {
    const std::filesystem::path dir = std::filesystem::path(problems_dir) / family;
    if (!std::filesystem::is_directory(dir, ec)) {
      return Fail(2, absl::NotFoundError(absl::StrCat("--families: no folder ", dir.string())));
    }
    std::vector<std::string>& list = numbers[family];
    for (const auto& entry : std::filesystem::directory_iterator(dir, ec)) {
      const std::string name = entry.path().filename().string();
      if (absl::StartsWith(name, "request") && absl::EndsWith(name, ".yaml")) {
        list.push_back(name.substr(7, name.size() - 7 - 5));
      }
    }
    std::sort(list.begin(), list.end());
    if (per_family > 0 && static_cast<int>(list.size()) > per_family) list.resize(per_family);
    if (list.empty()) {
      return Fail(2, absl::NotFoundError(absl::StrCat("no requestNNNN.yaml in ", dir.string())));
    }
  }

  // The request every CONNECT run uses: hmi plan's defaults, the iteration bound raised so that
  // the time limit is what stops it (as it stops OMPL).
  cli::PlannerFlags planner_flags;
  planner_flags.type = "connect";
  planner_flags.connect_iterations = planning::kMaxConnectIterations;
  peers::SeedOmplOnce(1);
  const auto bench_start = std::chrono::steady_clock::now();
  const std::string started = IsoNow();
  std::vector<Run> runs;
  for (const std::string& family : families) {
    for (const std::string& number : numbers[family]) {
      cli::ProblemFlags f = problem_flags;
      const std::filesystem::path dir = std::filesystem::path(problems_dir) / family;
      f.moveit_scene = (dir / ("scene" + number + ".yaml")).string();
      f.moveit_request = (dir / ("request" + number + ".yaml")).string();
      // A problem that cannot be read or checked (a pose goal, an unsupported scene) is counted
      // unsolved for every planner, with the reason, and the bench goes on.
      absl::StatusOr<cli::Problem> problem = cli::LoadProblem(f);
      absl::Status refused = problem.status();
      if (refused.ok() && !problem->q_goal.has_value()) {
        refused = absl::InvalidArgumentError(
            absl::StrCat(f.moveit_request, ": vrcbench mbm needs a joint goal"));
      }
      absl::StatusOr<planning::PlanRequest> request = absl::UnknownError("not built");
      absl::StatusOr<std::unique_ptr<collision::FclCollisionChecker>> checker = request.status(),
                                                                      validator = request.status();
      if (refused.ok()) {
        request = cli::BuildRequest(*problem, planner_flags);
        if (!request.ok()) return Fail(2, request.status());
        // The planners' checker, and a second one, built apart, that validates their paths.
        checker = collision::FclCollisionChecker::Create(*problem->robot, problem->scene);
        validator = collision::FclCollisionChecker::Create(*problem->robot, problem->scene);
        refused = checker.ok() ? validator.status() : checker.status();
      }
      if (!refused.ok()) {
        for (const PlannerSpec& planner : *planners) {
          Run run = NewRun(family, number, planner);
          run.planned = false;
          run.reason = absl::StrCat("not planned: ", refused.message());
          ReportUnsolved(run);
          runs.push_back(std::move(run));
        }
        continue;
      }
      const double resolution = request->check_resolution;
      for (const PlannerSpec& planner : *planners) {
        Run run = NewRun(family, number, planner);
        std::vector<Eigen::VectorXd> path;
        if (!planner.ompl.has_value()) {
          planning::PlanRequest r = *request;
          const auto deadline =
              std::chrono::steady_clock::now() + std::chrono::duration<double>(time_limit_s);
          r.rrt.should_stop = [deadline] { return std::chrono::steady_clock::now() > deadline; };
          const auto t0 = std::chrono::steady_clock::now();
          absl::StatusOr<planning::PlanResult> result =
              planning::Plan(*problem->robot, **checker, r);
          run.time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
          if (result.ok()) {
            run.planner_solved = true;
            run.search_time_s = result->stats.rrt_time_s;
            run.cd_queries = result->stats.cd_queries;
            run.search_cd_queries = result->stats.rrt_cd_queries;
            run.tree_size = result->stats.tree_size;
            run.duration_s = result->trajectory.duration_s();
            path = result->waypoints;
          } else {
            run.search_time_s = run.time_s;
            run.reason = result.status().code() == absl::StatusCode::kCancelled
                             ? absl::StrCat("time limit ", time_limit_s, " s")
                             : std::string(result.status().message());
          }
        } else {
          peers::OmplOptions options;
          options.algorithm = *planner.ompl;
          options.time_limit_s = time_limit_s;
          options.motion_resolution = resolution;
          const auto t0 = std::chrono::steady_clock::now();
          absl::StatusOr<peers::OmplResult> result =
              peers::PlanWithOmpl(*problem->robot, **checker, problem->q_start, *problem->q_goal,
                                  problem->constraint, options);
          run.time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
          run.search_time_s = run.time_s;
          if (!result.ok()) {
            run.reason = std::string(result.status().message());
          } else {
            run.cd_queries = result->cd_queries;
            run.search_cd_queries = result->cd_queries;
            run.tree_size = result->tree_size;
            if (result->solved) {
              run.planner_solved = true;
              path = result->path;
              absl::StatusOr<interpolation::Trajectory> trajectory =
                  interpolation::TimeParameterizePath(problem->robot->limits(),
                                                      problem->robot->joint_names(), path,
                                                      request->timing);
              if (trajectory.ok()) {
                run.duration_s = trajectory->duration_s();
              } else {
                run.reason = absl::StrCat("time parameterisation: ", trajectory.status().message());
              }
            } else {
              run.reason = absl::StrCat("no path within the time limit ", time_limit_s, " s");
            }
          }
        }
        if (run.planner_solved && run.reason.empty()) {
          absl::StatusOr<std::string> bad = PathProblem(*problem, **validator, path, resolution);
          if (!bad.ok()) return Fail(1, bad.status());
          run.reason = *bad;
          run.solved = bad->empty();
          run.path_length = PathLength(path);
          run.waypoints = static_cast<int>(path.size());
        }
        if (!run.solved) ReportUnsolved(run);
        runs.push_back(std::move(run));
      }
    }
  }
  const double total_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - bench_start).count();

  // Rows per family and planner, then over all families.
  std::vector<std::string> row_families = families;
  if (families.size() > 1) row_families.push_back("all");
  nlohmann::json rows = nlohmann::json::array();
  std::string table = absl::StrFormat(
      "%-16s %-16s %9s %10s %10s %10s %10s %9s %9s %10s %10s\n", "family", "planner", "solved",
      "median ms", "mean ms", "p95 ms", "search ms", "length", "dur. s", "CD queries", "search CD");
  for (const std::string& family : row_families) {
    for (const PlannerSpec& planner : *planners) {
      std::vector<const Run*> mine;
      for (const Run& r : runs) {
        if (r.planner == planner.name && (family == "all" || r.family == family)) {
          mine.push_back(&r);
        }
      }
      const Summary s = Summarise(mine);
      rows.push_back(RowJson(family, planner.name, s));
      absl::StrAppendFormat(
          &table, "%-16s %-16s %4d/%-4d %10.3f %10.3f %10.3f %10.3f %9.3f %9.3f %10.0f %10.0f\n",
          family, planner.name, s.solved, s.problems, s.time_median * 1e3, s.time_mean * 1e3,
          s.time_p95 * 1e3, s.search_median * 1e3, s.length_median, s.duration_median, s.cd_median,
          s.search_cd_median);
    }
  }
  nlohmann::json unsolved = nlohmann::json::array();
  for (const Run& r : runs) {
    if (!r.solved) {
      unsolved.push_back({{"family", r.family},
                          {"problem", r.problem},
                          {"planner", r.planner},
                          {"reason", r.reason}});
    }
  }
  const std::string setup = absl::StrCat(
      "robot ", problem_flags.robot, "\nsrdf ", problem_flags.srdf, "\nproblems ", problems_dir,
      "\nfamilies ", absl::StrJoin(families, ","), "\nproblems per family ", per_family,
      "\nmotion resolution 0.01 rad, in-process FclCollisionChecker per problem\n");
  if (!ompl_log.empty()) {
    if (absl::Status s = WriteOmplLog(ompl_log, *planners, families, runs, setup, started,
                                      time_limit_s, total_s);
        !s.ok()) {
      return Fail(1, s);
    }
  }
  if (json) {
    const nlohmann::json report = {{"experiment", "mbm"},
                                   {"problems_dir", problems_dir},
                                   {"time_limit_s", time_limit_s},
                                   {"total_s", total_s},
                                   {"rows", rows},
                                   {"unsolved", unsolved}};
    std::cout << report.dump(1) << "\n";
  } else {
    std::cout << table;
  }
  return 0;
}

}  // namespace vrc::bench
