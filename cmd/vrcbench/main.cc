// vrcbench: the paper's experiments on this machine.
//
//   vrcbench paper [--services none,links,arm,angles,batch,connect,ompl-rrt,ompl-rrtconnect]
//                  [--constraints 0,1] [--runs 20] [--pods K | --collision-target T] [--json]
//       Tables I/II of the paper: per service variant and constraint, N runs with seeds 1..N,
//       process time, real time, tree size and CD queries (mean and standard deviation); remote
//       rows also remote calls per plan and bytes on the wire per query; RRT rows the time spent
//       inside the collision checker (check_s: local checks, or the remote calls). Remote rows
//       start K collisiond processes on loopback (or use the pods at --collision-target).
//   vrcbench concurrent [--plans 4] [--pods 0,1,2] [--mode batch] [--json]
//       Several RRT plans at once (threads of this process), in-process (0 pods) and against K
//       collisiond pods: wall time, plans per second, CD queries per second.
//   vrcbench roundtrip [--samples 5000] [--json]
//       One free configuration checked in-process, by a unary CheckAngles and by a CheckStream
//       message on one pod: the per-call overhead of each transport.
//   vrcbench query [--samples 20000] [--json] [problem flags: --robot, --srdf, --scene, ...]
//       The cost of one whole-robot collision query (Service_none), free and in collision, on
//       uniform samples and at the problem's start (each on a fresh checker).
//   vrcbench setpoints [--cycles-ms 25,4,1] [--seconds 10] [--lead-ms 25] [--json]
//       The machine box's setpoint latency (transport, queueing), cycle jitter and missed cycles
//       at each cycle time: one `machinebox --can virtual` per cycle on loopback, streamed a
//       smooth motion (see setpoints.h).
//   vrcbench elasticity [--pods 1,2,4] [--threads 1] [--seconds 10] [--plans 4] [--json]
//                       [--plot elasticity.svg]
//       Checks per second, p50/p99 query latency and planning time against the number of
//       collisiond pods, read back from a real Prometheus server scraping them and cross-checked
//       against the bench's own counts; an SVG plot (see elasticity.h).
//   vrcbench robots [--robots 2] [--pods 1,2] [--seconds 5] [--type connect|rrt] [--json]
//       R robots planning at once through one planner on K `collisiond --robot none` pods:
//       plans per second and p50/p99 planning time read back from Prometheus, per robot too
//       (see robots.h).
//   vrcbench mbm --robot URDF --srdf SRDF --group GROUP --package-path DIR --problems DIR
//                [--families a,b] [--problems-per-family N] [--planners connect,ompl-rrtconnect]
//                [--time-limit S] [--json] [--ompl-log FILE]
//       MotionBenchMaker's problems planned by CONNECT and OMPL on the same checker (see mbm.h).
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <iostream>
#include <map>
#include <string>
#include <thread>
#include <type_traits>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "cmd/vrcbench/elasticity.h"
#include "cmd/vrcbench/mbm.h"
#include "cmd/vrcbench/robots.h"
#include "cmd/vrcbench/setpoints.h"
#include "internal/cli/flags.h"
#include "internal/cli/plan_command.h"
#include "internal/cli/problem.h"
#include "internal/collision/fcl_checker.h"
#include "internal/collision_service/remote_checker.h"
#include "internal/common/cpu_clock.h"
#include "internal/common/rng.h"
#include "internal/common/status_macros.h"
#include "internal/peers/ompl_planner.h"
#include "internal/planning/connect.h"
#include "internal/planning/rrt.h"
#include "internal/process/child_process.h"
#include "internal/rpc/process.h"
#include "internal/rpc/tls.h"
#include "internal/statistics/statistics.h"

namespace vrc {
namespace {

constexpr char kUsage[] =
    "vrcbench <experiment> [flags]\n\nexperiments:\n"
    "  paper   the paper's Tables I/II: service variants x constraints x runs\n"
    "  query   cost of one whole-robot collision query\n"
    "  concurrent  several plans at once, in-process and against 1..K collisiond pods\n"
    "  roundtrip   one check: in-process, unary call, stream message (per-call overhead)\n"
    "  setpoints   machine box setpoint latency, cycle jitter, missed cycles at 25/4/1 ms\n"
    "  elasticity  checks/s and latency against 1..K pods, read back from a real Prometheus\n"
    "  robots      R robots planning at once on one planner and K pods (see robots.h)\n"
    "  mbm         MotionBenchMaker problems: CONNECT beside OMPL on the same checker (see "
    "mbm.h)\n";

// Forwards to a checker and adds the wall-clock time spent inside it to *seconds: for the split of
// a run's real time into the planner's own work and its collision checks (local or remote). Two
// clock reads per call (well under a microsecond); the planners make one call per expansion step.
class TimedChecker final : public collision::CollisionChecker {
 public:
  TimedChecker(collision::CollisionChecker& inner, double* seconds)
      : CollisionChecker(&inner.robot()), inner_(inner), seconds_(seconds) {}
  std::string checker_hash() const override { return inner_.checker_hash(); }
  collision::TransportStats transport_stats() const override { return inner_.transport_stats(); }
  int preferred_batch_size() const override { return inner_.preferred_batch_size(); }
  bool answers_expansion_step_whole() const override {
    return inner_.answers_expansion_step_whole();
  }

 protected:
  // Every hook is the inner checker's own entry point, so that this checker's counts (the base
  // class's) equal the inner one's.
  absl::StatusOr<bool> DoIsLinkPoseFree(int link, const Eigen::Isometry3d& X_WL) override {
    return Timed([&] { return inner_.IsLinkPoseFree(link, X_WL); });
  }
  absl::StatusOr<bool> DoAreLinkPosesFree(absl::Span<const Eigen::Isometry3d> X_WL) override {
    return Timed([&] { return inner_.AreLinkPosesFree(X_WL); });
  }
  absl::StatusOr<bool> DoIsConfigurationFree(const ConfigurationRef& q) override {
    return Timed([&] { return inner_.IsConfigurationFree(q); });
  }
  absl::Status DoAreConfigurationsFree(const BatchRef& q, std::vector<bool>* free) override {
    absl::StatusOr<std::vector<bool>> verdicts =
        Timed([&] { return inner_.AreConfigurationsFree(q); });
    if (!verdicts.ok()) return verdicts.status();
    *free = *std::move(verdicts);
    return absl::OkStatus();
  }
  absl::StatusOr<int> DoFirstFreeConfiguration(const BatchRef& q) override {
    return Timed([&] { return inner_.FirstFreeConfiguration(q); });
  }
  absl::StatusOr<int> DoFirstCollidingMotionSample(const Eigen::VectorXd& q0,
                                                   const Eigen::VectorXd& q1, double max_step,
                                                   int /*steps*/) override {
    const uint64_t before = inner_.stats().configurations;
    absl::StatusOr<bool> free = Timed([&] { return inner_.IsMotionFree(q0, q1, max_step); });
    if (!free.ok()) return free.status();
    return *free ? 0 : static_cast<int>(inner_.stats().configurations - before);
  }
  absl::StatusOr<int> DoFirstFreeConfigurationWithMotion(const Eigen::VectorXd& q_from,
                                                         const BatchRef& q_batch, double max_step,
                                                         std::vector<int>* blocked,
                                                         uint64_t* configurations) override {
    const uint64_t before = inner_.stats().configurations;
    absl::StatusOr<int> first = Timed([&] {
      return inner_.FirstFreeConfigurationWithMotion(q_from, q_batch, max_step, blocked);
    });
    *configurations = inner_.stats().configurations - before;
    return first;
  }
  absl::StatusOr<collision::Contact> DoFindContact(const ConfigurationRef& q) override {
    return Timed([&] { return inner_.FindContact(q); });
  }

 private:
  template <typename F>
  std::invoke_result_t<F&> Timed(F&& f) {
    const auto t0 = std::chrono::steady_clock::now();
    auto result = f();
    *seconds_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return result;
  }
  collision::CollisionChecker& inner_;
  double* seconds_;
};

struct RunResult {
  bool solved = false;
  double check_s = 0;  // wall-clock time inside the checker (TimedChecker)
  double process_s = 0, real_s = 0;
  double tree_size = 0, cd_queries = 0, checker_calls = 0;
  double remote_calls = 0, bytes = 0, speculative = 0;
};

// One row of the table: a way to run the planning problem. New service variants (remote
// checkers) add entries here: a checker factory plus the planner that uses it.
struct Variant {
  std::string name;
  std::function<absl::StatusOr<RunResult>(
      const cli::Problem&, const std::optional<planning::HorizontalConstraint>&, uint64_t seed)>
      run;
};

struct RemoteModeEntry {
  rpc::RemoteMode mode;
};
constexpr RemoteModeEntry kRemoteModes[] = {{rpc::RemoteMode::kLinks},
                                            {rpc::RemoteMode::kArm},
                                            {rpc::RemoteMode::kAngles},
                                            {rpc::RemoteMode::kBatch}};

// The bench's transport (--tls-cert/--tls-key/--tls-ca, or plaintext): its channels use it, and
// the pods it starts get the same files (they then present the bench's certificate).
rpc::TlsFlags g_transport;
// paper --pods-robot none: the loopback pods start with no robot; the checkers send its package.
bool g_model_less_pods = false;

// A loopback collisiond's flags: the bench's transport, the problem's robot (cli::RobotArgs) and
// the padding.
std::vector<std::string> PodArgs(const cli::Problem& problem, const collision::FclOptions& fcl) {
  std::vector<std::string> args = {"--listen", "127.0.0.1:0", "--metrics-listen", "none"};
  for (std::string& arg : g_transport.ServerArgs()) args.push_back(std::move(arg));
  if (g_model_less_pods) {
    args.insert(args.end(), {"--robot", "none"});
  } else {
    for (std::string& arg : cli::RobotArgs(problem)) args.push_back(std::move(arg));
  }
  args.insert(args.end(), {"--padding", absl::StrCat(fcl.padding_m)});
  return args;
}

// Pods for the remote rows: `target` when given, else `pods` collisiond processes started on
// loopback with the problem's robot (kept alive in *processes).
absl::StatusOr<std::shared_ptr<rpc::CollisionPods>> ConnectPods(
    const cli::Problem& problem, const collision::FclOptions& fcl, std::string target, int pods,
    std::string collisiond, std::vector<std::unique_ptr<process::ChildProcess>>* processes) {
  if (target.empty()) {
    if (pods < 1) return absl::InvalidArgumentError("--pods must be >= 1");
    if (collisiond.empty()) collisiond = absl::StrCat(cli::ExecutableDir(), "/collisiond");
    target = "ipv4:";
    for (int k = 0; k < pods; ++k) {
      VRC_ASSIGN_OR_RETURN(std::unique_ptr<process::ChildProcess> pod,
                           process::ChildProcess::Start(collisiond, PodArgs(problem, fcl)));
      absl::StrAppend(&target, k == 0 ? "" : ",", pod->address());
      processes->push_back(std::move(pod));
    }
    std::fprintf(stderr, "vrcbench: %d collisiond pod(s) at %s\n", pods, target.c_str());
  }
  return rpc::CollisionPods::Connect(
      target, collision::CollisionModelHash(*problem.robot, fcl.padding_m, *fcl.acm), 0, 10000,
      /*model_is_sent=*/g_model_less_pods);
}

int Fail(int code, const absl::Status& s) {
  std::fprintf(stderr, "vrcbench: %s\n", std::string(s.message()).c_str());
  return code;
}

int Paper(const std::vector<std::string>& args) {
  cli::FlagSet flags("vrcbench paper [flags]");
  std::string services = "none,ompl-rrt,ompl-rrtconnect", constraints = "0,1";
  int runs = 20;
  bool json = false;
  double ompl_time_limit_s = 60;
  int pods = 1;
  int links_runs = 0;
  int remote_chunk = rpc::RemoteOptions().chunk_configurations;
  std::string collision_target, collisiond;
  cli::ProblemFlags problem_flags;
  problem_flags.scenario = "pick-place";
  cli::PlannerFlags planner_flags;
  flags.Add("services", &services,
            "comma-separated rows: none, links, arm, angles, batch, connect, ompl-rrt, "
            "ompl-rrtconnect");
  flags.Add("pods", &pods, "collisiond processes the remote rows start on loopback");
  flags.Add("collision-target", &collision_target,
            "gRPC target of running collisiond pods for the remote rows (then --pods is unused)");
  flags.Add("collisiond", &collisiond, "collisiond binary (default: beside vrcbench)");
  std::string pods_robot;
  flags.Add("pods-robot", &pods_robot,
            "none: the loopback pods start with --robot none and get the robot's package inline "
            "with the first check; empty: they load the problem's robot");
  flags.Add("remote-chunk", &remote_chunk, "batch rows: candidates per call (the RRT's chunk)");
  flags.Add("links-runs", &links_runs,
            "runs of the links rows (one round trip per link and query); 0: --runs");
  flags.Add("constraints", &constraints, "comma-separated Con values: 0 (free), 1 (box level)");
  flags.Add("runs", &runs, "runs per row, seeds 1..N");
  flags.Add("json", &json, "print JSON instead of the table");
  flags.Add("ompl-time-limit", &ompl_time_limit_s, "time limit of one OMPL run (s)");
  problem_flags.Register(&flags);
  g_transport.Register(&flags);
  planner_flags.Register(&flags);
  if (absl::Status s = flags.Parse(args); !s.ok()) return Fail(2, s);
  if (absl::Status s = rpc::ConfigureClientTransport(g_transport); !s.ok()) return Fail(2, s);
  if (flags.help_requested()) {
    std::cout << flags.Help();
    return 0;
  }
  if (runs <= 0) return Fail(2, absl::InvalidArgumentError("--runs must be > 0"));
  if (!pods_robot.empty() && pods_robot != "none") {
    return Fail(2, absl::InvalidArgumentError(
                       absl::StrCat("--pods-robot is empty or none, got '", pods_robot, "'")));
  }
  g_model_less_pods = pods_robot == "none";
  problem_flags.constraint = "none";
  absl::StatusOr<cli::Problem> problem = cli::LoadProblem(problem_flags);
  if (!problem.ok()) return Fail(2, problem.status());
  std::shared_ptr<const model::RobotPackage> package;
  if (g_model_less_pods) {
    absl::StatusOr<model::RobotPackage> read = cli::ReadRobotPackage(*problem);
    if (!read.ok()) return Fail(2, read.status());
    package = std::make_shared<const model::RobotPackage>(*std::move(read));
  }
  if (!problem->q_goal.has_value()) {
    return Fail(2, absl::InvalidArgumentError("vrcbench paper needs a goal configuration"));
  }
  // The horizontal constraint of the scenario, used for Con=1 rows.
  cli::ProblemFlags con_flags = problem_flags;
  con_flags.constraint = "horizontal";
  absl::StatusOr<cli::Problem> con_problem = cli::LoadProblem(con_flags);
  if (!con_problem.ok()) return Fail(2, con_problem.status());
  planner_flags.type = "rrt";
  absl::StatusOr<planning::PlanRequest> base_request = cli::BuildRequest(*problem, planner_flags);
  if (!base_request.ok()) return Fail(2, base_request.status());
  collision::FclOptions fcl_options;
  fcl_options.padding_m = planner_flags.padding_m;
  // Computed once: every checker of this run, local or remote, uses the same matrix.
  fcl_options.acm = collision::ComputeAllowedCollisionMatrix(*problem->robot, {});
  auto checker =
      collision::FclCollisionChecker::Create(*problem->robot, problem->scene, fcl_options);
  if (!checker.ok()) return Fail(2, checker.status());
  peers::SeedOmplOnce(1);
  // A run counts as solved only when its path, checked apart from the planner on a separate
  // checker (whose queries are not counted), connects start and goal through free space within
  // the constraint at the check resolution.
  auto validator = (*checker)->Clone();
  auto PathIsValid = [&](const cli::Problem& p,
                         const std::optional<planning::HorizontalConstraint>& con,
                         const std::vector<Eigen::VectorXd>& path) -> absl::StatusOr<bool> {
    if (path.size() < 2 || !path.front().isApprox(p.q_start) || !path.back().isApprox(*p.q_goal)) {
      return false;
    }
    for (size_t k = 0; k + 1 < path.size(); ++k) {
      VRC_ASSIGN_OR_RETURN(
          bool free, planning::IsMotionFeasible(*p.robot, *validator, path[k], path[k + 1], con,
                                                base_request->check_resolution));
      if (!free) return false;
    }
    return true;
  };

  // What one planner run reports, whatever planner it was.
  struct Outcome {
    bool solved = false;
    std::vector<Eigen::VectorXd> path;
    int tree_size = 0;
    uint64_t cd_queries = 0, checker_calls = 0;
    collision::TransportStats remote;  // transport counters of a remote checker during the run
    double check_s = 0;                // time inside the checker (RRT rows)
  };
  // Times one run (process and wall clock around the planner alone, as the paper does) and
  // validates its path.
  auto measure =
      [&](const cli::Problem& p, const std::optional<planning::HorizontalConstraint>& con,
          const std::function<absl::StatusOr<Outcome>()>& plan) -> absl::StatusOr<RunResult> {
    const double cpu0 = ProcessCpuSeconds();
    const auto t0 = std::chrono::steady_clock::now();
    VRC_ASSIGN_OR_RETURN(Outcome outcome, plan());
    RunResult out;
    out.real_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    out.process_s = ProcessCpuSeconds() - cpu0;
    if (outcome.solved) {
      VRC_ASSIGN_OR_RETURN(out.solved, PathIsValid(p, con, outcome.path));
    }
    out.tree_size = outcome.tree_size;
    out.cd_queries = static_cast<double>(outcome.cd_queries);
    out.checker_calls = static_cast<double>(outcome.checker_calls);
    out.remote_calls = static_cast<double>(outcome.remote.remote_calls);
    out.bytes = static_cast<double>(outcome.remote.bytes_sent + outcome.remote.bytes_received);
    out.speculative = static_cast<double>(outcome.remote.speculative_configurations);
    out.check_s = outcome.check_s;
    return out;
  };

  std::map<std::string, Variant> variants;
  variants["none"] = Variant{
      "none", [&](const cli::Problem& p, const std::optional<planning::HorizontalConstraint>& con,
                  uint64_t seed) {
        return measure(p, con, [&]() -> absl::StatusOr<Outcome> {
          planning::RrtOptions options = base_request->rrt;
          options.seed = seed;
          double check_s = 0;
          TimedChecker timed(**checker, &check_s);
          VRC_ASSIGN_OR_RETURN(planning::RrtResult r, planning::PlanRrt(*p.robot, timed, p.q_start,
                                                                        *p.q_goal, con, options));
          return Outcome{
              r.solved, std::move(r.path), r.tree_size, r.cd_queries, r.checker_calls, {}, check_s};
        });
      }};
  // Our bidirectional planner on the same checker as the OMPL rows, the search alone (as they).
  variants["connect"] = Variant{
      "connect", [&](const cli::Problem& p,
                     const std::optional<planning::HorizontalConstraint>& con, uint64_t seed) {
        return measure(p, con, [&]() -> absl::StatusOr<Outcome> {
          planning::ConnectOptions options = base_request->connect;
          options.seed = seed;
          options.motion_resolution = base_request->check_resolution;
          double check_s = 0;
          TimedChecker timed(**checker, &check_s);
          VRC_ASSIGN_OR_RETURN(
              planning::ConnectResult r,
              planning::PlanConnect(*p.robot, timed, p.q_start, *p.q_goal, con, options));
          return Outcome{r.solved,     std::move(r.path), r.start_tree_size + r.goal_tree_size,
                         r.cd_queries, r.checker_calls,   {},
                         check_s};
        });
      }};
  for (peers::OmplAlgorithm algorithm :
       {peers::OmplAlgorithm::kRrt, peers::OmplAlgorithm::kRrtConnect}) {
    const std::string name = peers::OmplAlgorithmName(algorithm);
    variants[name] = Variant{
        name, [&, algorithm](const cli::Problem& p,
                             const std::optional<planning::HorizontalConstraint>& con, uint64_t) {
          return measure(p, con, [&]() -> absl::StatusOr<Outcome> {
            peers::OmplOptions options;
            options.algorithm = algorithm;
            options.time_limit_s = ompl_time_limit_s;
            options.motion_resolution = base_request->check_resolution;
            const uint64_t calls_before = (*checker)->stats().calls;
            VRC_ASSIGN_OR_RETURN(
                peers::OmplResult r,
                peers::PlanWithOmpl(*p.robot, **checker, p.q_start, *p.q_goal, con, options));
            return Outcome{r.solved,
                           std::move(r.path),
                           r.tree_size,
                           r.cd_queries,
                           (*checker)->stats().calls - calls_before,
                           {},
                           0};
          });
        }};
  }

  // Remote rows: the paper's service variants on collisiond pods, started here unless a target is
  // given. The pods load the problem's robot file, so their model hash must equal ours.
  std::vector<std::string> service_list = absl::StrSplit(services, ',', absl::SkipEmpty());
  std::vector<std::unique_ptr<process::ChildProcess>> pod_processes;
  std::shared_ptr<rpc::CollisionPods> collision_pods;
  bool any_remote = false;
  for (const std::string& s : service_list) any_remote |= rpc::ParseRemoteMode(s).ok();
  if (any_remote) {
    absl::StatusOr<std::shared_ptr<rpc::CollisionPods>> connected =
        ConnectPods(*problem, fcl_options, collision_target, pods, collisiond, &pod_processes);
    if (!connected.ok()) return Fail(1, connected.status());
    collision_pods = *std::move(connected);
  }
  for (RemoteModeEntry entry : kRemoteModes) {
    const std::string name = rpc::RemoteModeName(entry.mode);
    variants[name] = Variant{
        name, [&, entry](const cli::Problem& p,
                         const std::optional<planning::HorizontalConstraint>& con, uint64_t seed) {
          rpc::RemoteOptions remote_options;
          remote_options.mode = entry.mode;
          remote_options.chunk_configurations = remote_chunk;
          remote_options.model_package = package;
          // The checker (its streams) is made outside the timed part, as the in-process one is.
          absl::StatusOr<std::unique_ptr<rpc::RemoteCollisionChecker>> remote =
              rpc::MakeRemoteChecker(collision_pods, p.robot, p.scene, fcl_options, remote_options);
          if (!remote.ok()) return absl::StatusOr<RunResult>(remote.status());
          return measure(p, con, [&]() -> absl::StatusOr<Outcome> {
            planning::RrtOptions options = base_request->rrt;
            options.seed = seed;
            const collision::TransportStats before = (*remote)->transport_stats();
            double check_s = 0;
            TimedChecker timed(**remote, &check_s);
            VRC_ASSIGN_OR_RETURN(
                planning::RrtResult r,
                planning::PlanRrt(*p.robot, timed, p.q_start, *p.q_goal, con, options));
            collision::TransportStats transport = (*remote)->transport_stats();
            transport.remote_calls -= before.remote_calls;
            transport.bytes_sent -= before.bytes_sent;
            transport.bytes_received -= before.bytes_received;
            transport.speculative_configurations -= before.speculative_configurations;
            return Outcome{r.solved,        std::move(r.path), r.tree_size, r.cd_queries,
                           r.checker_calls, transport,         check_s};
          });
        }};
  }
  std::vector<int> constraint_list;
  for (absl::string_view c : absl::StrSplit(constraints, ',', absl::SkipEmpty())) {
    if (c != "0" && c != "1") {
      return Fail(
          2, absl::InvalidArgumentError(absl::StrCat("--constraints: '", c, "' is not 0 or 1")));
    }
    constraint_list.push_back(c == "1");
  }
  for (const std::string& s : service_list) {
    if (!variants.contains(s)) {
      return Fail(2,
                  absl::InvalidArgumentError(absl::StrCat(
                      "--services: unknown '", s,
                      "' (none, links, arm, angles, batch, connect, ompl-rrt, ompl-rrtconnect)")));
    }
  }

  nlohmann::json rows = nlohmann::json::array();
  for (const std::string& service : service_list) {
    for (int con : constraint_list) {
      const cli::Problem& p = con ? *con_problem : *problem;
      std::vector<double> process, real, tree, cd, calls, remote_calls, bytes_per_query,
          speculative, check;
      int solved = 0;
      const int row_runs = (service == "links" && links_runs > 0) ? links_runs : runs;
      for (int run = 1; run <= row_runs; ++run) {
        absl::StatusOr<RunResult> r =
            variants[service].run(p, p.constraint, static_cast<uint64_t>(run));
        if (!r.ok()) return Fail(1, r.status());
        solved += r->solved ? 1 : 0;
        process.push_back(r->process_s);
        real.push_back(r->real_s);
        tree.push_back(r->tree_size);
        cd.push_back(r->cd_queries);
        calls.push_back(r->checker_calls);
        remote_calls.push_back(r->remote_calls);
        bytes_per_query.push_back(r->cd_queries > 0 ? r->bytes / r->cd_queries : 0);
        speculative.push_back(r->speculative);
        check.push_back(r->check_s);
        if (!json) {
          std::fprintf(stderr, "  %s Con=%d run %d/%d: %s in %.3f s, tree %.0f, %.0f CD queries\n",
                       service.c_str(), con, run, row_runs, r->solved ? "solved" : "NOT solved",
                       r->real_s, r->tree_size, r->cd_queries);
        }
      }
      auto ms = [](const std::vector<double>& v) {
        const statistics::MeanSd m = statistics::MeanAndSd(v);
        return nlohmann::json{{"mean", m.mean}, {"sd", m.sd}};
      };
      rows.push_back({{"service", service},
                      {"constraint", con},
                      {"runs", row_runs},
                      {"solved", solved},
                      {"process_s", ms(process)},
                      {"real_s", ms(real)},
                      {"real_s_median", statistics::Median(real)},
                      {"tree_size", ms(tree)},
                      {"cd_queries", ms(cd)},
                      {"checker_calls", ms(calls)},
                      {"process_s_median", statistics::Median(process)},
                      {"cd_queries_median", statistics::Median(cd)},
                      {"checker_calls_median", statistics::Median(calls)},
                      {"remote_calls", statistics::MeanAndSd(remote_calls).mean},
                      {"bytes_per_query", statistics::MeanAndSd(bytes_per_query).mean},
                      {"speculative_checks", statistics::MeanAndSd(speculative).mean},
                      {"check_s", ms(check)}});
    }
  }
  nlohmann::json report = {{"experiment", "paper"},
                           {"scenario", problem->name},
                           {"model_hash", (*checker)->checker_hash()},
                           {"e", base_request->rrt.step},
                           {"d_goal", base_request->rrt.goal_distance_m},
                           {"Kmax", base_request->rrt.max_iterations},
                           {"rows", rows}};
  if (json) {
    std::cout << report.dump(1) << "\n";
    return 0;
  }
  // The paper's layout: one column per service, rows per quantity and constraint.
  std::printf("\n%s, %d runs per cell: mean (sd); e=%.3g rad, d_goal=%.3g m, Kmax=%d\n",
              problem->name.c_str(), runs, base_request->rrt.step,
              base_request->rrt.goal_distance_m, base_request->rrt.max_iterations);
  std::printf("%-18s %-4s", "", "Con.");
  for (const std::string& s : service_list) std::printf(" %22s", s.c_str());
  std::printf("\n");
  const std::vector<std::pair<std::string, std::string>> quantities = {
      {"Process time [s]", "process_s"}, {"Real time [s]", "real_s"},
      {"Tree size", "tree_size"},        {"CD queries", "cd_queries"},
      {"Remote calls", "remote_calls"},  {"Bytes per query", "bytes_per_query"},
      {"Check time [s]", "check_s"}};
  for (const auto& [label, key] : quantities) {
    for (int con : constraint_list) {
      std::printf("%-18s %-4d", label.c_str(), con);
      for (const std::string& s : service_list) {
        for (const auto& row : rows) {
          if (row["service"] != s || row["constraint"] != con) continue;
          if (!row[key].is_object()) {  // a mean only
            std::printf(" %22s", absl::StrFormat("%.0f", row[key].get<double>()).c_str());
            continue;
          }
          const double mean = row[key]["mean"], sd = row[key]["sd"];
          const bool counts = key == "tree_size" || key == "cd_queries";
          std::printf(" %22s", (counts ? absl::StrFormat("%.0f (%.0f)", mean, sd)
                                       : absl::StrFormat("%.3f (%.3f)", mean, sd))
                                   .c_str());
        }
      }
      std::printf("\n");
    }
  }
  std::printf("%-18s %-4s", "Solved", "");
  for (const std::string& s : service_list) {
    std::string cell;
    for (const auto& row : rows) {
      if (row["service"] == s)
        absl::StrAppend(&cell, cell.empty() ? "" : " / ", row["solved"].get<int>(), "/",
                        row["runs"].get<int>());
    }
    std::printf(" %22s", cell.c_str());
  }
  std::printf("\n");
  return 0;
}

// Several plans at once against in-process checking and against K pods: where pods win. Each
// plan has its own checker (in-process: a clone; remote: its own streams) and thread.
int Concurrent(const std::vector<std::string>& args) {
  cli::FlagSet flags("vrcbench concurrent [flags]");
  int plans = 4;
  std::string pods_list = "0,1,2", mode_name = "batch", collisiond;
  bool json = false;
  cli::ProblemFlags problem_flags;
  problem_flags.scenario = "pick-place";
  cli::PlannerFlags planner_flags;
  flags.Add("plans", &plans, "plans run at the same time (seeds 1..N)");
  flags.Add("pods", &pods_list, "comma-separated pod counts; 0 is in-process checking");
  flags.Add("mode", &mode_name, "remote variant: links, arm, angles or batch");
  flags.Add("collisiond", &collisiond, "collisiond binary (default: beside vrcbench)");
  flags.Add("json", &json, "print JSON");
  problem_flags.Register(&flags);
  g_transport.Register(&flags);
  planner_flags.Register(&flags);
  if (absl::Status s = flags.Parse(args); !s.ok()) return Fail(2, s);
  if (absl::Status s = rpc::ConfigureClientTransport(g_transport); !s.ok()) return Fail(2, s);
  if (flags.help_requested()) {
    std::cout << flags.Help();
    return 0;
  }
  if (plans < 1) return Fail(2, absl::InvalidArgumentError("--plans must be >= 1"));
  absl::StatusOr<rpc::RemoteMode> mode = rpc::ParseRemoteMode(mode_name);
  if (!mode.ok()) return Fail(2, mode.status());
  absl::StatusOr<cli::Problem> problem = cli::LoadProblem(problem_flags);
  if (!problem.ok()) return Fail(2, problem.status());
  if (!problem->q_goal.has_value()) {
    return Fail(2, absl::InvalidArgumentError("vrcbench concurrent needs a goal configuration"));
  }
  planner_flags.type = "rrt";
  absl::StatusOr<planning::PlanRequest> base_request = cli::BuildRequest(*problem, planner_flags);
  if (!base_request.ok()) return Fail(2, base_request.status());
  collision::FclOptions fcl_options;
  fcl_options.padding_m = planner_flags.padding_m;
  fcl_options.acm = collision::ComputeAllowedCollisionMatrix(*problem->robot, {});
  auto local = collision::FclCollisionChecker::Create(*problem->robot, problem->scene, fcl_options);
  if (!local.ok()) return Fail(2, local.status());

  nlohmann::json rows = nlohmann::json::array();
  for (absl::string_view k_text : absl::StrSplit(pods_list, ',', absl::SkipEmpty())) {
    int k = 0;
    if (!absl::SimpleAtoi(k_text, &k) || k < 0) {
      return Fail(2, absl::InvalidArgumentError(absl::StrCat("--pods: bad count '", k_text, "'")));
    }
    std::vector<std::unique_ptr<process::ChildProcess>> processes;
    std::vector<std::unique_ptr<collision::CollisionChecker>> checkers;
    if (k == 0) {
      for (int i = 0; i < plans; ++i) checkers.push_back((*local)->Clone());
    } else {
      absl::StatusOr<std::shared_ptr<rpc::CollisionPods>> pods =
          ConnectPods(*problem, fcl_options, "", k, collisiond, &processes);
      if (!pods.ok()) return Fail(1, pods.status());
      rpc::RemoteOptions remote_options;
      remote_options.mode = *mode;
      for (int i = 0; i < plans; ++i) {
        auto remote = rpc::MakeRemoteChecker(*pods, problem->robot, problem->scene, fcl_options,
                                             remote_options);
        if (!remote.ok()) return Fail(1, remote.status());
        checkers.push_back(*std::move(remote));
      }
    }
    std::vector<absl::StatusOr<planning::RrtResult>> results(plans, absl::UnknownError("not run"));
    std::vector<double> real(plans);
    const double cpu0 = ProcessCpuSeconds();
    const auto t0 = std::chrono::steady_clock::now();
    std::vector<std::thread> threads;
    for (int i = 0; i < plans; ++i) {
      threads.emplace_back([&, i] {
        planning::RrtOptions options = base_request->rrt;
        options.seed = static_cast<uint64_t>(i + 1);
        const auto start = std::chrono::steady_clock::now();
        results[i] = planning::PlanRrt(*problem->robot, *checkers[i], problem->q_start,
                                       *problem->q_goal, problem->constraint, options);
        real[i] = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      });
    }
    for (std::thread& t : threads) t.join();
    const double wall_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const double process_s = ProcessCpuSeconds() - cpu0;
    double cd = 0;
    nlohmann::json trees = nlohmann::json::array();
    for (int i = 0; i < plans; ++i) {
      if (!results[i].ok()) return Fail(1, results[i].status());
      cd += static_cast<double>(results[i]->cd_queries);
      trees.push_back(results[i]->tree_size);
    }
    nlohmann::json row = {
        {"pods", k},
        {"checker", k == 0 ? "none" : mode_name},
        {"plans", plans},
        {"wall_s", wall_s},
        {"planner_process_s", process_s},
        {"plans_per_s", plans / wall_s},
        {"plan_real_s",
         {{"mean", statistics::MeanAndSd(real).mean}, {"sd", statistics::MeanAndSd(real).sd}}},
        {"cd_queries_per_s", cd / wall_s},
        {"tree_sizes", trees}};
    if (!json) {
      std::printf(
          "%d plan(s) at once, %s, %d pod(s): %.2f s wall, %.2f plans/s, %.0f CD/s, "
          "planner CPU %.2f s, trees %s\n",
          plans, k == 0 ? "in-process" : mode_name.c_str(), k, wall_s, plans / wall_s, cd / wall_s,
          process_s, trees.dump().c_str());
    }
    rows.push_back(row);
  }
  if (json) {
    std::cout << nlohmann::json{{"experiment", "concurrent"}, {"rows", rows}}.dump(1) << "\n";
  }
  return 0;
}

// The cost of one round trip to a pod for one free configuration: a unary CheckAngles (the
// paper's Service_angles) against one message on the CheckStream (the batch variant's transport),
// with the in-process check as the floor. The difference to in-process is the per-call overhead.
int Roundtrip(const std::vector<std::string>& args) {
  cli::FlagSet flags("vrcbench roundtrip [flags]");
  int samples = 5000;
  int batch = 1;
  int think_us = 0;
  std::string only;
  bool json = false;
  std::string collisiond, collision_target;
  cli::ProblemFlags problem_flags;
  problem_flags.scenario = "pick-place";
  flags.Add("samples", &samples, "round trips per variant");
  flags.Add("batch", &batch,
            "configurations per check, copies of the start (an RRT call carries about 26)");
  flags.Add("think-us", &think_us,
            "CPU work between two round trips (us; a planner's iteration is tens of us)");
  flags.Add("only", &only, "one variant: in-process, angles or stream (default: all three)");
  flags.Add("collisiond", &collisiond, "collisiond binary (default: beside vrcbench)");
  flags.Add("collision-target", &collision_target, "a running pod instead of starting one");
  flags.Add("json", &json, "print JSON");
  problem_flags.Register(&flags);
  g_transport.Register(&flags);
  if (absl::Status s = flags.Parse(args); !s.ok()) return Fail(2, s);
  if (absl::Status s = rpc::ConfigureClientTransport(g_transport); !s.ok()) return Fail(2, s);
  if (flags.help_requested()) {
    std::cout << flags.Help();
    return 0;
  }
  if (samples < 1 || batch < 1 || think_us < 0) {
    return Fail(2, absl::InvalidArgumentError(
                       absl::StrCat("--samples and --batch must be >= 1 and --think-us >= 0, got ",
                                    samples, ", ", batch, ", ", think_us)));
  }
  if (!only.empty() && only != "in-process" && only != "angles" && only != "stream") {
    return Fail(2, absl::InvalidArgumentError(absl::StrCat(
                       "--only must be in-process, angles or stream, got '", only, "'")));
  }
  absl::StatusOr<cli::Problem> problem = cli::LoadProblem(problem_flags);
  if (!problem.ok()) return Fail(2, problem.status());
  collision::FclOptions fcl_options;
  fcl_options.acm = collision::ComputeAllowedCollisionMatrix(*problem->robot, {});
  auto local = collision::FclCollisionChecker::Create(*problem->robot, problem->scene, fcl_options);
  if (!local.ok()) return Fail(2, local.status());
  std::vector<std::unique_ptr<process::ChildProcess>> processes;
  absl::StatusOr<std::shared_ptr<rpc::CollisionPods>> pods =
      ConnectPods(*problem, fcl_options, collision_target, 1, collisiond, &processes);
  if (!pods.ok()) return Fail(1, pods.status());
  nlohmann::json rows = nlohmann::json::array();
  Eigen::MatrixXd q_batch(problem->q_start.size(), batch);
  for (int i = 0; i < q_batch.cols(); ++i) q_batch.col(i) = problem->q_start;
  auto time_one = [&](const std::string& name,
                      collision::CollisionChecker& checker) -> absl::Status {
    std::vector<double> us;
    for (int i = 0; i < samples + samples / 10; ++i) {
      const auto t0 = std::chrono::steady_clock::now();
      bool free = true;
      if (batch <= 1) {
        VRC_ASSIGN_OR_RETURN(free, checker.IsConfigurationFree(problem->q_start));
      } else {
        VRC_ASSIGN_OR_RETURN(std::vector<bool> verdicts, checker.AreConfigurationsFree(q_batch));
        for (bool v : verdicts) free = free && v;
      }
      const double dt =
          std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
      if (!free) return absl::InternalError("the start should be free");
      if (i >= samples / 10) us.push_back(dt);  // the first tenth warms up connections
      const auto think_end = std::chrono::steady_clock::now() + std::chrono::microseconds(think_us);
      while (std::chrono::steady_clock::now() < think_end) {
      }
    }
    rows.push_back({{"variant", name},
                    {"median_us", statistics::Median(us)},
                    {"mean_us", statistics::MeanAndSd(us).mean}});
    if (!json)
      std::printf("  %-24s median %8.1f us, mean %8.1f us\n", name.c_str(), statistics::Median(us),
                  statistics::MeanAndSd(us).mean);
    return absl::OkStatus();
  };
  if (!json)
    std::printf("%d free configuration(s) per check of %s, %d us between checks, %d samples each\n",
                batch, problem->name.c_str(), think_us, samples);
  if (only.empty() || only == "in-process") {
    if (absl::Status s = time_one("in-process", **local); !s.ok()) return Fail(1, s);
  }
  for (rpc::RemoteMode mode : {rpc::RemoteMode::kAngles, rpc::RemoteMode::kBatch}) {
    if (!only.empty() && only != (mode == rpc::RemoteMode::kAngles ? "angles" : "stream")) continue;
    rpc::RemoteOptions options;
    options.mode = mode;
    auto remote =
        rpc::MakeRemoteChecker(*pods, problem->robot, problem->scene, fcl_options, options);
    if (!remote.ok()) return Fail(1, remote.status());
    const std::string name =
        mode == rpc::RemoteMode::kAngles ? "unary CheckAngles" : "CheckStream message";
    if (absl::Status s = time_one(name, **remote); !s.ok()) return Fail(1, s);
  }
  if (json) {
    std::cout << nlohmann::json{{"experiment", "roundtrip"}, {"rows", rows}}.dump(1) << "\n";
  }
  return 0;
}

int Query(const std::vector<std::string>& args) {
  cli::FlagSet flags("vrcbench query [flags]");
  int samples = 20000;
  bool json = false;
  cli::ProblemFlags problem_flags;
  problem_flags.scenario = "pick-place";
  flags.Add("samples", &samples, "random configurations to time");
  flags.Add("json", &json, "print JSON");
  problem_flags.Register(&flags);
  g_transport.Register(&flags);
  if (absl::Status s = flags.Parse(args); !s.ok()) return Fail(2, s);
  if (absl::Status s = rpc::ConfigureClientTransport(g_transport); !s.ok()) return Fail(2, s);
  if (flags.help_requested()) {
    std::cout << flags.Help();
    return 0;
  }
  absl::StatusOr<cli::Problem> problem = cli::LoadProblem(problem_flags);
  if (!problem.ok()) return Fail(2, problem.status());
  auto checker = collision::FclCollisionChecker::Create(*problem->robot, problem->scene);
  if (!checker.ok()) return Fail(2, checker.status());
  const model::RobotModel& robot = *problem->robot;
  Rng rng(1);
  std::vector<Eigen::VectorXd> qs;
  for (int k = 0; k < samples; ++k) {
    Eigen::VectorXd q(robot.num_positions());
    for (int j = 0; j < q.size(); ++j)
      q[j] = rng.Uniform(robot.limits()[j].lower, robot.limits()[j].upper);
    qs.push_back(q);
  }
  std::vector<double> free_us, hit_us;
  for (const Eigen::VectorXd& q : qs) {
    const auto t0 = std::chrono::steady_clock::now();
    const bool free = *(*checker)->IsConfigurationFree(q);
    const double us =
        std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
    (free ? free_us : hit_us).push_back(us);
  }
  // The problem's start (e.g. --start-joints ready), each query on a fresh clone: a checker
  // remembers self-pair verdicts under their joint values, and the same q asked again would only
  // time that memory.
  std::vector<std::unique_ptr<collision::FclCollisionChecker>> clones;
  for (int k = 0; k < std::min(samples, 2000); ++k) clones.push_back((*checker)->Clone());
  std::vector<double> start_us;
  bool start_free = true;
  for (auto& clone : clones) {
    const auto t0 = std::chrono::steady_clock::now();
    start_free = *clone->IsConfigurationFree(problem->q_start);
    start_us.push_back(
        std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count());
  }
  std::vector<Eigen::Isometry3d> X_WL;
  const auto t0 = std::chrono::steady_clock::now();
  for (const Eigen::VectorXd& q : qs) robot.CalcLinkPoses(q, &X_WL);
  const double fk_us =
      std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count() /
      samples;
  nlohmann::json report = {{"experiment", "query"},
                           {"scenario", problem->name},
                           {"samples", samples},
                           {"free",
                            {{"count", free_us.size()},
                             {"median_us", statistics::Median(free_us)},
                             {"mean_us", statistics::MeanAndSd(free_us).mean}}},
                           {"in_collision",
                            {{"count", hit_us.size()},
                             {"median_us", statistics::Median(hit_us)},
                             {"mean_us", statistics::MeanAndSd(hit_us).mean}}},
                           {"start",
                            {{"free", start_free},
                             {"count", start_us.size()},
                             {"median_us", statistics::Median(start_us)},
                             {"mean_us", statistics::MeanAndSd(start_us).mean}}},
                           {"forward_kinematics_us", fk_us}};
  if (json) {
    std::cout << report.dump(1) << "\n";
  } else {
    std::printf("whole-robot collision query (%s, %d uniform samples)\n", problem->name.c_str(),
                samples);
    std::printf("  free          %6zu samples, median %.2f us, mean %.2f us\n", free_us.size(),
                statistics::Median(free_us), statistics::MeanAndSd(free_us).mean);
    std::printf("  in collision  %6zu samples, median %.2f us, mean %.2f us\n", hit_us.size(),
                statistics::Median(hit_us), statistics::MeanAndSd(hit_us).mean);
    std::printf("  start (%s)  %6zu fresh checkers, median %.2f us, mean %.2f us\n",
                start_free ? "free" : "in collision", start_us.size(), statistics::Median(start_us),
                statistics::MeanAndSd(start_us).mean);
    std::printf("  forward kinematics of all links: %.3f us\n", fk_us);
  }
  return 0;
}

}  // namespace
}  // namespace vrc

int main(int argc, char** argv) {
  (void)vrc::rpc::ConfigureProcess();  // with no poll strategy it cannot fail
  std::vector<std::string> args(argv + 1, argv + argc);
  if (args.empty() || args[0] == "--help" || args[0] == "-h") {
    std::cout << vrc::kUsage;
    return args.empty() ? 2 : 0;
  }
  const std::string experiment = args[0];
  args.erase(args.begin());
  if (experiment == "paper") return vrc::Paper(args);
  if (experiment == "query") return vrc::Query(args);
  if (experiment == "concurrent") return vrc::Concurrent(args);
  if (experiment == "roundtrip") return vrc::Roundtrip(args);
  if (experiment == "setpoints") return vrc::bench::Setpoints(args);
  if (experiment == "elasticity") return vrc::bench::Elasticity(args);
  if (experiment == "robots") return vrc::bench::Robots(args);
  if (experiment == "mbm") return vrc::bench::Mbm(args);
  std::fprintf(stderr, "vrcbench: unknown experiment '%s'\n%s", experiment.c_str(), vrc::kUsage);
  return 2;
}
