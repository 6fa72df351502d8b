#include "cmd/vrcbench/robots.h"

#include <grpcpp/grpcpp.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <limits>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/time/clock.h"
#include "cmd/vrcbench/elasticity.h"
#include "internal/cli/flags.h"
#include "internal/cli/plan_command.h"
#include "internal/cli/problem.h"
#include "internal/collision/fcl_checker.h"
#include "internal/metrics/prometheus_server.h"
#include "internal/planner_service/plan_convert.h"
#include "internal/process/child_process.h"
#include "internal/rpc/channel.h"
#include "internal/statistics/statistics.h"
#include "vrc/v1/planner.grpc.pb.h"

namespace vrc::bench {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

int Fail(int code, const absl::Status& s) {
  std::fprintf(stderr, "vrcbench robots: %s\n", std::string(s.message()).c_str());
  return code;
}

struct Config {
  std::vector<int> robot_counts, pod_counts;
  double seconds = 5;
  double scrape_interval_s = 1;
  std::string collisiond, planner, prometheus;  // prometheus "": none (client-side figures)
};

// What one robot's client thread did during the load.
struct ClientResult {
  int64_t ok = 0;
  int64_t errors = 0;
  std::string first_error;
  std::vector<double> plan_s;  // the client's round trip of each successful Plan call
};

std::string RobotName(int r) { return absl::StrCat("arm_", r); }

// The planner's robot list: R copies of the problem's robot (its URDF, tip link and TCP).
std::string RobotList(const cli::Problem& problem, int robots) {
  const Eigen::Isometry3d& X_TipE = problem.robot->X_TipE();
  const Eigen::Vector3d ypr = X_TipE.rotation().eulerAngles(2, 1, 0);  // Rz(y) Ry(p) Rx(r)
  const Eigen::Vector3d p = X_TipE.translation();
  std::string out = "# written by vrcbench robots: copies of one robot under R names\n";
  for (int r = 0; r < robots; ++r) {
    absl::StrAppendFormat(&out,
                          "- name: %s\n  urdf: %s\n  tip_link: %s\n"
                          "  tcp: {xyz: [%.17g, %.17g, %.17g], rpy: [%.17g, %.17g, %.17g]}\n",
                          RobotName(r), problem.robot_urdf,
                          problem.robot->link(problem.robot->tip_link()).name, p.x(), p.y(), p.z(),
                          ypr[2], ypr[1], ypr[0]);
    if (!problem.package_paths.empty()) {
      absl::StrAppend(&out, "  package_path: ", problem.package_paths.front(), "\n");
    }
  }
  return out;
}

// One Plan call; its round trip (s), or the planner's status.
absl::StatusOr<double> PlanOnce(v1::PlannerService::Stub& stub, v1::PlanRequest wire,
                                const std::string& robot, uint64_t seed) {
  wire.set_robot_name(robot);
  wire.set_seed(seed);
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(120));
  v1::PlanResponse response;
  const auto t0 = std::chrono::steady_clock::now();
  const grpc::Status status = stub.Plan(&context, wire, &response);
  const double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (!status.ok()) {
    return absl::Status(static_cast<absl::StatusCode>(status.error_code()),
                        absl::StrCat(robot, " seed ", seed, ": ", status.error_message()));
  }
  if (response.robot_name() != robot) {
    return absl::InternalError(absl::StrCat("asked ", robot, " to plan, the planner answered for ",
                                            response.robot_name()));
  }
  return dt;
}

// The planner's planning-time histograms per robot, and their sum under "" (all robots), from
// one instant query of `sum by (le, robot) (BUCKETS)`.
absl::StatusOr<std::map<std::string, statistics::BucketHistogram>> ReadHistograms(
    const metrics::PrometheusServer& prom, const std::string& bucket_selector, absl::Time at) {
  absl::StatusOr<std::vector<metrics::PrometheusServer::Sample>> samples =
      prom.Query(absl::StrCat("sum by (le, robot) (", bucket_selector, ")"), at);
  if (!samples.ok()) return samples.status();
  std::map<std::string, std::map<double, double>> by_robot;  // robot -> le -> cumulative
  for (const metrics::PrometheusServer::Sample& sample : *samples) {
    const std::string& le_text = sample.labels.at("le");
    double le = std::numeric_limits<double>::infinity();
    if (le_text != "+Inf" && !absl::SimpleAtod(le_text, &le)) {
      return absl::InternalError(absl::StrCat("Prometheus answered a bucket le=\"", le_text, "\""));
    }
    by_robot[sample.labels.at("robot")][le] += sample.value;
    by_robot[""][le] += sample.value;
  }
  std::map<std::string, statistics::BucketHistogram> out;
  for (const auto& [robot, buckets] : by_robot) {
    statistics::BucketHistogram& h = out[robot];
    for (const auto& [le, cumulative] : buckets) {
      h.le.push_back(le);
      h.cumulative.push_back(cumulative);
    }
    h.count = h.cumulative.empty() ? 0 : h.cumulative.back();
  }
  return out;
}

struct Shared {
  const Config& config;
  const v1::PlanRequest& wire;
  const metrics::PrometheusServer* prom;  // null: client-side figures only
  std::string dir, targets_path;
};

double Ms(double s) { return std::isfinite(s) ? s * 1e3 : kNaN; }
nlohmann::json Num(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(); }

absl::StatusOr<nlohmann::json> RunRow(const Shared& s, const cli::Problem& problem, int row,
                                      int robots, int pods) {
  const Config& config = s.config;
  std::vector<std::unique_ptr<process::ChildProcess>> processes;
  std::string target = "ipv4:";
  for (int k = 0; k < pods; ++k) {
    absl::StatusOr<std::unique_ptr<process::ChildProcess>> pod = process::ChildProcess::Start(
        config.collisiond, {"--robot", "none", "--plaintext", "--listen", "127.0.0.1:0",
                            "--metrics-listen", "none", "--threads", "1"});
    if (!pod.ok()) return pod.status();
    absl::StrAppend(&target, k == 0 ? "" : ",", (*pod)->address());
    processes.push_back(*std::move(pod));
  }
  const std::string list_path = absl::StrCat(s.dir, "/robots-", row, ".yaml");
  {
    std::ofstream out(list_path);
    out << RobotList(problem, robots);
    if (!out) return absl::InternalError(absl::StrCat("cannot write ", list_path));
  }
  absl::StatusOr<std::unique_ptr<process::ChildProcess>> planner = process::ChildProcess::Start(
      config.planner,
      {"--plaintext", "--listen", "127.0.0.1:0", "--metrics-listen", "127.0.0.1:0", "--robots",
       list_path, "--collision", "batch", "--collision-target", target});
  if (!planner.ok()) return planner.status();
  std::fprintf(stderr, "vrcbench robots: %d robot(s), %d pod(s) at %s, planner %s (metrics %s)\n",
               robots, pods, target.c_str(), (*planner)->address().c_str(),
               (*planner)->metrics_address().c_str());
  if (s.prom != nullptr) {
    if (absl::Status st = WriteFileSdTargets(s.targets_path, {(*planner)->metrics_address()},
                                             {{"row", absl::StrCat(row)},
                                              {"robots", absl::StrCat(robots)},
                                              {"pods", absl::StrCat(pods)}});
        !st.ok()) {
      return st;
    }
  }
  auto stub = v1::PlannerService::NewStub(rpc::MakeChannel((*planner)->address()));

  // Warm-up: one plan per robot (the pods learn the model and the scene here).
  for (int r = 0; r < robots; ++r) {
    absl::StatusOr<double> warm = PlanOnce(*stub, s.wire, RobotName(r), 1000000 + r);
    if (!warm.ok()) return warm.status();
  }
  const std::string labels = absl::StrCat("job=\"planner\",row=\"", row, "\",result=\"ok\"");
  const std::string count_selector = absl::StrCat("vrc_planner_plans_total{", labels, "}");
  const std::string bucket_selector =
      absl::StrCat("vrc_planner_planning_duration_seconds_bucket{", labels, "}");
  const double scrape_wait_s = 10 * config.scrape_interval_s + 20;
  std::map<std::string, double> before;
  std::map<std::string, statistics::BucketHistogram> histograms_before;
  const absl::Time warm_end = absl::Now();
  if (s.prom != nullptr) {
    if (absl::Status st =
            s.prom->WaitForScrapesAfter(count_selector, robots, warm_end, scrape_wait_s);
        !st.ok()) {
      return st;
    }
    absl::StatusOr<std::vector<metrics::PrometheusServer::Sample>> b =
        s.prom->Query(absl::StrCat("sum by (robot) (", count_selector, ")"));
    if (!b.ok()) return b.status();
    for (const auto& sample : *b) before[sample.labels.at("robot")] = sample.value;
    absl::StatusOr<std::map<std::string, statistics::BucketHistogram>> h =
        ReadHistograms(*s.prom, bucket_selector, absl::Now());
    if (!h.ok()) return h.status();
    histograms_before = *std::move(h);
  }

  std::vector<ClientResult> results(static_cast<size_t>(robots));
  std::atomic<bool> go{false};
  std::vector<std::thread> threads;
  for (int r = 0; r < robots; ++r) {
    threads.emplace_back([&, r] {
      while (!go.load()) std::this_thread::yield();
      ClientResult& result = results[static_cast<size_t>(r)];
      const auto end = std::chrono::steady_clock::now() +
                       std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                           std::chrono::duration<double>(config.seconds));
      for (uint64_t seed = 1; std::chrono::steady_clock::now() < end; ++seed) {
        absl::StatusOr<double> dt = PlanOnce(*stub, s.wire, RobotName(r), seed);
        if (dt.ok()) {
          ++result.ok;
          result.plan_s.push_back(*dt);
        } else {
          if (result.errors++ == 0) result.first_error = std::string(dt.status().message());
        }
      }
    });
  }
  const auto steady0 = std::chrono::steady_clock::now();
  go.store(true);
  for (std::thread& t : threads) t.join();
  const double wall_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - steady0).count();
  const absl::Time t1 = absl::Now();

  // Prometheus's figures per robot and in all: differences between the scrapes after the warm-up
  // and after the last answer, so they hold the load's plans and no warm-up's.
  std::map<std::string, double> prom_plans, prom_p50, prom_p99;
  double all_p50 = kNaN, all_p99 = kNaN;
  if (s.prom != nullptr) {
    if (absl::Status st = s.prom->WaitForScrapesAfter(count_selector, robots, t1, scrape_wait_s);
        !st.ok()) {
      return st;
    }
    const absl::Time at = absl::Now();
    absl::StatusOr<std::vector<metrics::PrometheusServer::Sample>> a =
        s.prom->Query(absl::StrCat("sum by (robot) (", count_selector, ")"), at);
    if (!a.ok()) return a.status();
    for (const auto& sample : *a) {
      const std::string& robot = sample.labels.at("robot");
      prom_plans[robot] = sample.value - before[robot];
    }
    // Exact bucket differences between the two scrapes (increase() would extrapolate each bucket
    // on its own and can put the p99 in a bucket no load plan reached).
    absl::StatusOr<std::map<std::string, statistics::BucketHistogram>> after =
        ReadHistograms(*s.prom, bucket_selector, at);
    if (!after.ok()) return after.status();
    for (const auto& [robot, h] : *after) {
      absl::StatusOr<statistics::BucketHistogram> d = statistics::Difference(
          h, histograms_before.count(robot) ? histograms_before.at(robot) : h);
      if (!d.ok()) return d.status();
      d->count = d->cumulative.empty() ? 0 : d->cumulative.back();
      const double p50 = statistics::BucketQuantile(*d, 0.5);
      const double p99 = statistics::BucketQuantile(*d, 0.99);
      if (robot.empty()) {
        all_p50 = p50;
        all_p99 = p99;
      } else {
        prom_p50[robot] = p50;
        prom_p99[robot] = p99;
      }
    }
  }

  nlohmann::json per_robot = nlohmann::json::array();
  nlohmann::json cross_check_errors = nlohmann::json::array();
  int64_t ok = 0, errors = 0;
  double prom_total = 0;
  std::vector<double> all_plan_s;
  for (int r = 0; r < robots; ++r) {
    const ClientResult& c = results[static_cast<size_t>(r)];
    const std::string name = RobotName(r);
    ok += c.ok;
    errors += c.errors;
    all_plan_s.insert(all_plan_s.end(), c.plan_s.begin(), c.plan_s.end());
    const double client_p50 = statistics::NearestRankQuantile(c.plan_s, 0.5);
    const double client_p99 = statistics::NearestRankQuantile(c.plan_s, 0.99);
    nlohmann::json entry = {{"name", name},
                            {"client_plans", c.ok},
                            {"errors", c.errors},
                            {"first_error", c.first_error},
                            {"client_p50_ms", Num(Ms(client_p50))},
                            {"client_p99_ms", Num(Ms(client_p99))}};
    if (s.prom != nullptr) {
      const double plans = prom_plans.count(name) ? prom_plans[name] : 0;
      prom_total += plans;
      entry["plans"] = plans;
      entry["plans_per_s"] = plans / wall_s;
      entry["p50_ms"] = Num(Ms(prom_p50.count(name) ? prom_p50[name] : kNaN));
      entry["p99_ms"] = Num(Ms(prom_p99.count(name) ? prom_p99[name] : kNaN));
      if (plans != static_cast<double>(c.ok)) {
        cross_check_errors.push_back(absl::StrFormat(
            "%d robot(s), %d pod(s), %s: Prometheus counted %.0f plans (increase of "
            "vrc_planner_plans_total{result=\"ok\"}), the client %lld",
            robots, pods, name, plans, static_cast<long long>(c.ok)));
      }
    } else {
      entry["plans"] = c.ok;
      entry["plans_per_s"] = static_cast<double>(c.ok) / wall_s;
      entry["p50_ms"] = Num(Ms(client_p50));
      entry["p99_ms"] = Num(Ms(client_p99));
    }
    per_robot.push_back(std::move(entry));
  }
  const double client_p50 = statistics::NearestRankQuantile(all_plan_s, 0.5);
  const double client_p99 = statistics::NearestRankQuantile(all_plan_s, 0.99);
  const bool prom = s.prom != nullptr;
  return nlohmann::json{{"robots", robots},
                        {"pods", pods},
                        {"wall_s", wall_s},
                        {"plans", prom ? prom_total : static_cast<double>(ok)},
                        {"plans_per_s", (prom ? prom_total : static_cast<double>(ok)) / wall_s},
                        {"p50_ms", Num(Ms(prom ? all_p50 : client_p50))},
                        {"p99_ms", Num(Ms(prom ? all_p99 : client_p99))},
                        {"client_plans", ok},
                        {"client_p50_ms", Num(Ms(client_p50))},
                        {"client_p99_ms", Num(Ms(client_p99))},
                        {"errors", errors},
                        {"prometheus", prom},
                        {"per_robot", per_robot},
                        {"cross_check_errors", cross_check_errors}};
}

std::string Cell(const nlohmann::json& v, int decimals) {
  if (!v.is_number()) return "-";
  return absl::StrFormat("%.*f", decimals, v.get<double>());
}

}  // namespace

int Robots(const std::vector<std::string>& args) {
  cli::FlagSet flags("vrcbench robots [flags]");
  Config config;
  std::string robots_text = "2", pods_text = "1,2";
  bool json = false, keep_tmp = false;
  cli::ProblemFlags problem_flags;
  problem_flags.scenario = "pick-place";
  cli::PlannerFlags planner_flags;
  flags.Add("robots", &robots_text,
            "comma-separated robot counts R (copies of the scenario's robot, arm_0..), a row each");
  flags.Add("pods", &pods_text, "comma-separated collisiond pod counts K, a row each");
  flags.Add("seconds", &config.seconds, "length of the planning load per row (s)");
  flags.Add("scrape-interval-s", &config.scrape_interval_s, "Prometheus scrape interval (s)");
  flags.Add("collisiond", &config.collisiond, "collisiond binary (default: beside vrcbench)");
  flags.Add("planner", &config.planner, "planner binary (default: beside vrcbench)");
  flags.Add("prometheus", &config.prometheus,
            "prometheus binary (default: the one on PATH; none there: client-side figures)");
  flags.Add("json", &json, "print the rows as one JSON object");
  flags.Add("keep-tmp", &keep_tmp, "keep the temp directory (robot lists, Prometheus's files)");
  problem_flags.Register(&flags);
  planner_flags.Register(&flags);
  if (absl::Status st = flags.Parse(args); !st.ok()) return Fail(2, st);
  if (flags.help_requested()) {
    std::cout << flags.Help();
    return 0;
  }
  if (absl::Status st = flags.ExpectNoPositional(); !st.ok()) return Fail(2, st);
  absl::StatusOr<std::vector<int>> robot_counts = ParseCounts("robots", robots_text);
  if (!robot_counts.ok()) return Fail(2, robot_counts.status());
  absl::StatusOr<std::vector<int>> pod_counts = ParseCounts("pods", pods_text);
  if (!pod_counts.ok()) return Fail(2, pod_counts.status());
  config.robot_counts = *robot_counts;
  config.pod_counts = *pod_counts;
  if (absl::Status st = CheckScrapeInterval(config.scrape_interval_s); !st.ok()) {
    return Fail(2, st);
  }
  if (!(config.seconds > 0) || config.seconds > 3600) {
    return Fail(2, absl::InvalidArgumentError(
                       absl::StrCat("--seconds ", config.seconds, " is not in (0, 3600]")));
  }
  if (planner_flags.type != "connect" && planner_flags.type != "rrt") {
    return Fail(2, absl::InvalidArgumentError(absl::StrCat("--type ", planner_flags.type,
                                                           ": the bench plans connect or rrt")));
  }
  std::string prometheus_note;
  if (absl::StatusOr<std::string> p = FindPrometheus(config.prometheus); p.ok()) {
    config.prometheus = *p;
  } else {
    prometheus_note = absl::StrCat(p.status().message(),
                                   ": figures from the clients' own counts and round trips");
    std::fprintf(stderr, "vrcbench robots: %s\n", prometheus_note.c_str());
  }
  if (config.collisiond.empty()) config.collisiond = cli::ExecutableDir() + "/collisiond";
  if (config.planner.empty()) config.planner = cli::ExecutableDir() + "/planner";

  absl::StatusOr<cli::Problem> problem = cli::LoadProblem(problem_flags);
  if (!problem.ok()) return Fail(2, problem.status());
  if (!problem->q_goal.has_value()) {
    return Fail(2, absl::InvalidArgumentError(
                       absl::StrCat("the problem ", problem->name, " has no goal configuration")));
  }
  absl::StatusOr<planning::PlanRequest> request = cli::BuildRequest(*problem, planner_flags);
  if (!request.ok()) return Fail(2, request.status());
  if (absl::Status st = rpc::CheckRequestRepresentable(*request); !st.ok()) {
    return Fail(2, st);
  }
  const std::string model_hash =
      collision::CollisionModelHash(*problem->robot, planner_flags.padding_m,
                                    collision::ComputeAllowedCollisionMatrix(*problem->robot));
  v1::PlanRequest wire;
  rpc::PlanRequestToProto(*request, &problem->scene, model_hash, problem->robot->content_hash(),
                          &wire);

  TempDir tmp;
  tmp.keep = keep_tmp;
  absl::StatusOr<std::string> dir = MakeTempDir("vrcbench-robots");
  if (!dir.ok()) return Fail(1, dir.status());
  tmp.path = *dir;
  const std::string targets_path = tmp.path + "/planner-targets.json";
  std::unique_ptr<metrics::PrometheusServer> prom;
  if (prometheus_note.empty()) {
    if (absl::Status st = WriteFileSdTargets(targets_path, {}, {{"row", "-1"}}); !st.ok()) {
      return Fail(1, st);
    }
    absl::StatusOr<std::unique_ptr<metrics::PrometheusServer>> started =
        StartFileSdPrometheus(config.prometheus, tmp.path, "planner", targets_path,
                              config.scrape_interval_s, "vrcbench robots");
    if (!started.ok()) return Fail(1, started.status());
    prom = *std::move(started);
  }

  Shared shared{config, wire, prom.get(), tmp.path, targets_path};
  nlohmann::json rows = nlohmann::json::array();
  std::vector<std::string> failures;
  int row_index = 0;
  for (int robots : config.robot_counts) {
    for (int pods : config.pod_counts) {
      absl::StatusOr<nlohmann::json> row = RunRow(shared, *problem, row_index++, robots, pods);
      if (!row.ok()) return Fail(1, row.status());
      for (const nlohmann::json& e : (*row)["cross_check_errors"]) failures.push_back(e);
      for (const nlohmann::json& r : (*row)["per_robot"]) {
        if (r["errors"].get<int64_t>() > 0) {
          failures.push_back(
              absl::StrCat(r["name"].get<std::string>(), ": ", r["errors"].get<int64_t>(),
                           " failed plan(s), the first: ", r["first_error"].get<std::string>()));
        }
      }
      rows.push_back(*std::move(row));
    }
  }
  prom.reset();  // stops Prometheus before its directory goes

  const std::string source =
      prometheus_note.empty()
          ? "plans: the exact increase of the planner's vrc_planner_plans_total{result=\"ok\"} "
            "over the load (Prometheus), plans_per_s: that / wall_s; p50/p99_ms: the quantile "
            "(interpolated as histogram_quantile) of vrc_planner_planning_duration_seconds's "
            "bucket differences between the scrapes before and after the load (buckets 1 ms x "
            "2^i); client_*: the clients' own count "
            "and Plan round trips"
          : absl::StrCat("no Prometheus (", prometheus_note,
                         "): plans, plans_per_s, p50/p99_ms are the clients' own");
  const std::string what = absl::StrFormat(
      "%s, %s, R copies of its robot (arm_0..) planning at once on one planner and K "
      "`collisiond --robot none` pods, %.3g s per row; %d-core machine",
      problem->name, planner_flags.type, config.seconds, std::thread::hardware_concurrency());
  if (json) {
    std::cout << nlohmann::json{{"experiment", "robots"},
                                {"scenario", problem->name},
                                {"type", planner_flags.type},
                                {"seconds", config.seconds},
                                {"scrape_interval_s", config.scrape_interval_s},
                                {"robots_note",
                                 "copies of the scenario's robot under R names (one model hash: "
                                 "the pods build one model)"},
                                {"source", source},
                                {"rows", rows}}
                     .dump(1)
              << "\n";
  } else {
    std::printf("%s\n%s\n", what.c_str(), source.c_str());
    std::printf("%6s %4s %8s %8s %8s %8s %9s %9s %6s | %s\n", "robots", "pods", "plans", "plans/s",
                "p50 ms", "p99 ms", "cli p50", "cli p99", "errors",
                "per robot: plans/s p50/p99 ms");
    for (const nlohmann::json& r : rows) {
      std::vector<std::string> split;
      for (const nlohmann::json& p : r["per_robot"]) {
        split.push_back(absl::StrCat(p["name"].get<std::string>(), " ", Cell(p["plans_per_s"], 2),
                                     " ", Cell(p["p50_ms"], 0), "/", Cell(p["p99_ms"], 0)));
      }
      std::printf(
          "%6d %4d %8s %8s %8s %8s %9s %9s %6lld | %s\n", r["robots"].get<int>(),
          r["pods"].get<int>(), Cell(r["plans"], 0).c_str(), Cell(r["plans_per_s"], 2).c_str(),
          Cell(r["p50_ms"], 1).c_str(), Cell(r["p99_ms"], 1).c_str(),
          Cell(r["client_p50_ms"], 1).c_str(), Cell(r["client_p99_ms"], 1).c_str(),
          static_cast<long long>(r["errors"].get<int64_t>()), absl::StrJoin(split, ", ").c_str());
    }
  }
  for (const std::string& f : failures) std::fprintf(stderr, "vrcbench robots: %s\n", f.c_str());
  return failures.empty() ? 0 : 1;
}

}  // namespace vrc::bench
