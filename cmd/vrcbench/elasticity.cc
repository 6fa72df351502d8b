#include "cmd/vrcbench/elasticity.h"

#include <stdlib.h>

#include <Eigen/Core>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "absl/time/clock.h"
#include "internal/cli/flags.h"
#include "internal/cli/plan_command.h"
#include "internal/cli/problem.h"
#include "internal/collision/fcl_checker.h"
#include "internal/collision_service/remote_checker.h"
#include "internal/common/cpu_clock.h"
#include "internal/common/rng.h"
#include "internal/metrics/prometheus_server.h"
#include "internal/planning/rrt.h"
#include "internal/plot/svg_plot.h"
#include "internal/process/child_process.h"
#include "internal/process/cpu_usage.h"
#include "internal/statistics/statistics.h"

namespace vrc::bench {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

int Fail(int code, const absl::Status& s) {
  std::fprintf(stderr, "vrcbench elasticity: %s\n", std::string(s.message()).c_str());
  return code;
}

// CPU seconds process `pid` has used; 0 once it is gone (a difference then counts what it used
// while it ran).
double CpuSecondsOf(pid_t pid) { return process::ProcessCpuSeconds(pid).value_or(0); }

std::string Json(const nlohmann::json& j) { return j.dump(); }

}  // namespace

std::string ElasticitySvg(const std::vector<ElasticityPoint>& points, const std::string& subtitle,
                          int machine_cores) {
  std::vector<int> x_ticks = {0};
  int min_pods = 0;
  double min_pods_rate = 0;
  for (const ElasticityPoint& p : points) {
    if (std::find(x_ticks.begin(), x_ticks.end(), p.pods) == x_ticks.end()) {
      x_ticks.push_back(p.pods);
    }
    if (min_pods == 0 || p.pods < min_pods) {
      min_pods = p.pods;
      min_pods_rate = p.checks_per_s;
    }
  }
  std::sort(x_ticks.begin(), x_ticks.end());
  // Drawn first and larger: the bench's figures usually fall on top of Prometheus's.
  plot::Series prom{
      "Prometheus: sum(rate(configurations_total))", "#1f77b4", false, false, true, 7, {}};
  plot::Series bench{"bench's own count / wall time", "#ff7f0e", false, true, true, 3.5, {}};
  plot::Series ideal{machine_cores > 0 ? absl::StrCat("linear scaling from the fewest pods, up to ",
                                                      machine_cores, " cores")
                                       : std::string("linear scaling from the fewest pods"),
                     "#999999",
                     true,
                     false,
                     false,
                     4.5,
                     {}};
  plot::Series p50{"p50, pods' handler time (Prometheus)", "#2ca02c", false, false, true, 4.5, {}};
  plot::Series p99{"p99, pods' handler time (Prometheus)", "#d62728", false, false, true, 4.5, {}};
  plot::Series c50{"p50, client round trip (bench)", "#2ca02c", true, true, true, 4.5, {}};
  plot::Series c99{"p99, client round trip (bench)", "#d62728", true, true, true, 4.5, {}};
  for (const ElasticityPoint& p : points) {
    const double x = p.pods;
    prom.xy.push_back({x, p.checks_per_s});
    bench.xy.push_back({x, p.bench_checks_per_s});
    // A pod with --threads 1 keeps about one core busy: past the machine's cores, more pods
    // cannot add throughput.
    const int useful =
        machine_cores > 0 ? std::min(p.pods, std::max(machine_cores, min_pods)) : p.pods;
    if (min_pods > 0) ideal.xy.push_back({x, min_pods_rate * useful / min_pods});
    p50.xy.push_back({x, p.p50_ms});
    p99.xy.push_back({x, p.p99_ms});
    c50.xy.push_back({x, p.client_p50_ms});
    c99.xy.push_back({x, p.client_p99_ms});
  }
  return plot::SvgDocument(
      1000, 560, "vrcbench elasticity: collision checking against collisiond pods", subtitle,
      {{95,
        100,
        360,
        290,
        "Throughput",
        "collisiond pods (processes)",
        "checks per second (configurations/s)",
        {prom, bench, ideal},
        x_ticks,
        false},
       {600,
        100,
        360,
        290,
        "Query latency",
        "collisiond pods (processes)",
        "latency per CheckBatch message (ms, log scale)",
        {p50, p99, c50, c99},
        x_ticks,
        true}});
}

// --- the experiment ---------------------------------------------------------------------------

namespace {

struct Config {
  std::vector<int> pod_counts;
  int threads = 1;
  int clients = 0;
  int batch = 32;
  double seconds = 10;
  int plans = 4;
  // One stream per plan: the same work at every pod count. Split across K streams (the planner's
  // default) the RRT's first-free batches check their later parts speculatively, which costs CPU
  // the pods and the planners share on a small machine (Pick & Place, 4 plans, 4 pods: +47% CD
  // queries, 3.8x the calls, twice the planning time; 1 stream: 0.75x the 1-pod time).
  int plan_split_streams = 1;
  double scrape_interval_s = 1;
  double count_tolerance = 0.01;
  double rate_tolerance = 0.25;
  std::string collisiond, prometheus;
  std::string collision_target;
  std::vector<std::string> collision_metrics;
};

// What one client thread did during the timed load.
struct ClientResult {
  int64_t messages = 0;
  int64_t configurations = 0;
  int64_t pod_configurations = 0;  // what the pods said they checked (configurations_checked)
  std::vector<double> round_trip_s;
  absl::Status status;
};

struct Shared {
  const Config& config;
  const cli::Problem& problem;
  const collision::FclOptions& fcl;
  const planning::PlanRequest& request;
  const std::vector<Eigen::MatrixXd>& batches;
  const metrics::PrometheusServer& prom;
  std::string targets_path;
};

// One pod count: pods, load, Prometheus read-back, cross-checks, plans. The row, with
// "cross_check_errors" listing any disagreement beyond the tolerances.
absl::StatusOr<nlohmann::json> RunRow(const Shared& s, int row_index, int pod_count) {
  const Config& config = s.config;
  std::vector<std::unique_ptr<process::ChildProcess>> processes;
  std::string target = config.collision_target;
  std::vector<std::string> metrics = config.collision_metrics;
  if (target.empty()) {
    target = "ipv4:";
    for (int k = 0; k < pod_count; ++k) {
      std::vector<std::string> args = {"--plaintext",
                                       "--listen",
                                       "127.0.0.1:0",
                                       "--metrics-listen",
                                       "127.0.0.1:0",
                                       "--threads",
                                       absl::StrCat(config.threads)};
      for (std::string& arg : cli::RobotArgs(s.problem)) args.push_back(std::move(arg));
      args.insert(args.end(), {"--padding", absl::StrCat(s.fcl.padding_m)});
      absl::StatusOr<std::unique_ptr<process::ChildProcess>> pod =
          process::ChildProcess::Start(config.collisiond, args);
      if (!pod.ok()) return pod.status();
      absl::StrAppend(&target, k == 0 ? "" : ",", (*pod)->address());
      metrics.push_back((*pod)->metrics_address());
      processes.push_back(*std::move(pod));
    }
  }
  std::fprintf(stderr, "vrcbench elasticity: %d pod(s) at %s, metrics %s\n", pod_count,
               target.c_str(), absl::StrJoin(metrics, ",").c_str());
  if (absl::Status st =
          WriteFileSdTargets(s.targets_path, metrics,
                             {{"row", absl::StrCat(row_index)}, {"pods", absl::StrCat(pod_count)}});
      !st.ok()) {
    return st;
  }
  const std::string selector =
      absl::StrCat("vrc_collisiond_configurations_total{job=\"collisiond\",method=\"CheckStream\",",
                   "row=\"", row_index, "\"}");
  const std::string latency_selector = absl::StrCat(
      "vrc_collisiond_query_latency_seconds_bucket{job=\"collisiond\",method=\"CheckStream\",",
      "row=\"", row_index, "\"}");
  const double scrape_wait_s = 10 * config.scrape_interval_s + 20;

  absl::StatusOr<std::shared_ptr<rpc::CollisionPods>> pods = rpc::CollisionPods::Connect(
      target, collision::CollisionModelHash(*s.problem.robot, s.fcl.padding_m, *s.fcl.acm));
  if (!pods.ok()) return pods.status();

  // The clients' checkers, one CheckStream each. Round robin places stream k on the pods in
  // turn once all are connected; the warm-up (which also registers the scene on every pod) shows
  // where each went, and an uneven spread (a pod connected late) is retried.
  rpc::RemoteOptions remote_options;
  remote_options.mode = rpc::RemoteMode::kBatch;
  remote_options.split_streams = 1;  // one message per batch: the load is C streams, no more
  std::vector<std::unique_ptr<rpc::RemoteCollisionChecker>> checkers;
  std::map<std::string, int> streams_per_pod;
  bool balanced = false;
  const int batches = static_cast<int>(s.batches.size());
  for (int attempt = 1; attempt <= 5 && !balanced; ++attempt) {
    checkers.clear();
    streams_per_pod.clear();
    for (int c = 0; c < config.clients; ++c) {
      absl::StatusOr<std::unique_ptr<rpc::RemoteCollisionChecker>> checker =
          rpc::MakeRemoteChecker(*pods, s.problem.robot, s.problem.scene, s.fcl, remote_options);
      if (!checker.ok()) return checker.status();
      absl::StatusOr<std::vector<bool>> warm =
          (*checker)->AreConfigurationsFree(s.batches[static_cast<size_t>(c % batches)]);
      if (!warm.ok()) return warm.status();
      for (const std::string& peer : (*checker)->stream_peers()) ++streams_per_pod[peer];
      checkers.push_back(*std::move(checker));
    }
    if (!config.collision_target.empty()) break;  // the pods' addresses are not known here
    int lo = config.clients, hi = 0;
    for (const auto& p : processes) {
      int n = 0;
      for (const auto& [peer, count] : streams_per_pod) {
        if (absl::EndsWith(peer, p->address())) n += count;
      }
      lo = std::min(lo, n);
      hi = std::max(hi, n);
    }
    balanced = hi - lo <= 1;
    if (!balanced) absl::SleepFor(absl::Milliseconds(500));
  }
  if (!balanced && config.collision_target.empty()) {
    std::fprintf(stderr, "vrcbench elasticity: streams unevenly spread over the pods: %s\n",
                 Json(streams_per_pod).c_str());
  }

  // Baseline: every pod scraped after the warm-up; nothing is checked until the load starts.
  const absl::Time warm_end = absl::Now();
  if (absl::Status st = s.prom.WaitForScrapesAfter(selector, pod_count, warm_end, scrape_wait_s);
      !st.ok()) {
    return st;
  }
  absl::StatusOr<double> before = s.prom.QueryValue(absl::StrCat("sum(", selector, ")"));
  if (!before.ok()) return before.status();

  // The timed load: C closed-loop clients for D seconds.
  std::vector<ClientResult> results(static_cast<size_t>(config.clients));
  const double self_cpu0 = vrc::ProcessCpuSeconds();
  std::vector<double> pod_cpu0;
  for (const auto& p : processes) pod_cpu0.push_back(CpuSecondsOf(p->pid()));
  const double prom_cpu0 = CpuSecondsOf(s.prom.pid());
  const process::MachineCpu machine0 = process::ReadMachineCpu().value_or(process::MachineCpu{});
  std::atomic<bool> go{false};
  std::vector<std::thread> threads;
  for (int c = 0; c < config.clients; ++c) {
    threads.emplace_back([&, c] {
      while (!go.load()) std::this_thread::yield();
      ClientResult& r = results[static_cast<size_t>(c)];
      const auto end = std::chrono::steady_clock::now() +
                       std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                           std::chrono::duration<double>(config.seconds));
      // Each client starts at its own place in the pool, so they do not check in lockstep.
      int next = static_cast<int>((static_cast<int64_t>(c) * batches) / config.clients);
      rpc::RemoteCollisionChecker& checker = *checkers[static_cast<size_t>(c)];
      while (std::chrono::steady_clock::now() < end) {
        const Eigen::MatrixXd& q = s.batches[static_cast<size_t>(next)];
        next = (next + 1) % batches;
        const uint64_t pod_count_before = checker.stats().configurations;
        const auto t0 = std::chrono::steady_clock::now();
        absl::StatusOr<std::vector<bool>> free = checker.AreConfigurationsFree(q);
        const double dt =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        if (!free.ok()) {
          r.status = free.status();
          return;
        }
        ++r.messages;
        r.configurations += q.cols();
        r.pod_configurations +=
            static_cast<int64_t>(checker.stats().configurations - pod_count_before);
        r.round_trip_s.push_back(dt);
      }
    });
  }
  const absl::Time t0 = absl::Now();
  const auto steady0 = std::chrono::steady_clock::now();
  go.store(true);
  for (std::thread& t : threads) t.join();
  const absl::Time t1 = absl::Now();
  const double wall_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - steady0).count();
  const double self_cpu_s = vrc::ProcessCpuSeconds() - self_cpu0;
  double pods_cpu_s = 0;
  for (size_t k = 0; k < processes.size(); ++k) {
    pods_cpu_s += CpuSecondsOf(processes[k]->pid()) - pod_cpu0[k];
  }
  const double prom_cpu_s = CpuSecondsOf(s.prom.pid()) - prom_cpu0;
  const process::MachineCpu machine1 = process::ReadMachineCpu().value_or(process::MachineCpu{});

  int64_t bench_checks = 0, pod_reported = 0, messages = 0;
  std::vector<double> round_trips;
  for (ClientResult& r : results) {
    if (!r.status.ok()) return r.status;
    bench_checks += r.configurations;
    pod_reported += r.pod_configurations;
    messages += r.messages;
    round_trips.insert(round_trips.end(), r.round_trip_s.begin(), r.round_trip_s.end());
  }

  // Read back: the exact increase once every pod was scraped after the last answer, and rate()
  // and histogram_quantile() over the load's window, evaluated at its end.
  if (absl::Status st = s.prom.WaitForScrapesAfter(selector, pod_count, t1, scrape_wait_s);
      !st.ok()) {
    return st;
  }
  absl::StatusOr<double> after = s.prom.QueryValue(absl::StrCat("sum(", selector, ")"));
  if (!after.ok()) return after.status();
  const std::string window =
      absl::StrCat("[", std::max<int64_t>(1, absl::ToInt64Milliseconds(t1 - t0)), "ms]");
  absl::StatusOr<double> rate =
      s.prom.QueryValue(absl::StrCat("sum(rate(", selector, window, "))"), t1);
  if (!rate.ok()) return rate.status();
  absl::StatusOr<std::vector<metrics::PrometheusServer::Sample>> per_pod =
      s.prom.Query(absl::StrCat("sum by (instance) (rate(", selector, window, "))"), t1);
  if (!per_pod.ok()) return per_pod.status();
  double quantile_s[2] = {kNaN, kNaN};
  const double quantiles[2] = {0.5, 0.99};
  for (int i = 0; i < 2; ++i) {
    absl::StatusOr<double> v =
        s.prom.QueryValue(absl::StrFormat("histogram_quantile(%g, sum by (le) (rate(%s%s)))",
                                          quantiles[i], latency_selector, window),
                          t1);
    if (!v.ok()) return v.status();
    quantile_s[i] = *v;
  }

  const double prom_checks = *after - *before;
  const double bench_rate = static_cast<double>(bench_checks) / wall_s;
  nlohmann::json errors = nlohmann::json::array();
  if (std::abs(prom_checks - static_cast<double>(bench_checks)) >
      config.count_tolerance * static_cast<double>(bench_checks)) {
    errors.push_back(absl::StrFormat(
        "%d pod(s): Prometheus counted %.0f configurations checked during the load (increase of "
        "sum(vrc_collisiond_configurations_total{method=\"CheckStream\"})), the clients %lld: "
        "more than %.3g%% apart",
        pod_count, prom_checks, static_cast<long long>(bench_checks),
        config.count_tolerance * 100));
  }
  if (!(std::abs(*rate - bench_rate) <= config.rate_tolerance * bench_rate)) {
    errors.push_back(absl::StrFormat(
        "%d pod(s): Prometheus's sum(rate(...%s)) is %.1f checks/s, the bench's own count / wall "
        "time %.1f checks/s: more than %.3g%% apart",
        pod_count, window, *rate, bench_rate, config.rate_tolerance * 100));
  }
  nlohmann::json pod_rates = nlohmann::json::object();
  for (const metrics::PrometheusServer::Sample& p : *per_pod) {
    pod_rates[p.labels.count("instance") ? p.labels.at("instance") : "?"] = p.value;
  }
  const double machine_total = machine1.total_s - machine0.total_s;
  nlohmann::json row = {
      {"pods", pod_count},
      {"checks_per_s", *rate},
      {"p50_ms", quantile_s[0] * 1e3},
      {"p99_ms", quantile_s[1] * 1e3},
      {"planning_s", nullptr},
      {"bench_checks_per_s", bench_rate},
      {"prometheus_checks", prom_checks},
      {"bench_checks", bench_checks},
      {"pod_reported_checks", pod_reported},
      {"messages", messages},
      {"wall_s", wall_s},
      {"prometheus_window", window},
      {"client_p50_ms", statistics::NearestRankQuantile(round_trips, 0.5) * 1e3},
      {"client_p99_ms", statistics::NearestRankQuantile(round_trips, 0.99) * 1e3},
      {"pod_checks_per_s", pod_rates},
      {"streams_per_pod", streams_per_pod},
      // Unknown for pods given from outside (their addresses behind the target are not known).
      {"streams_balanced",
       config.collision_target.empty() ? nlohmann::json(balanced) : nlohmann::json()},
      {"cpu_cores",
       {{"bench", self_cpu_s / wall_s},
        {"pods", processes.empty() ? nlohmann::json() : nlohmann::json(pods_cpu_s / wall_s)},
        {"prometheus", prom_cpu_s / wall_s},
        {"machine_busy", machine_total > 0
                             ? (machine1.busy_s - machine0.busy_s) / machine_total *
                                   static_cast<double>(std::thread::hardware_concurrency())
                             : 0.0},
        {"machine_cores", std::thread::hardware_concurrency()}}},
      {"cross_check_errors", errors}};
  // Checks per CPU second the pods used: flat across rows when the pods' share of the cores, not
  // the pods themselves, limits the throughput.
  if (!processes.empty() && pods_cpu_s > 0) {
    row["checks_per_pod_cpu_s"] = static_cast<double>(bench_checks) / pods_cpu_s;
  }

  // The planning load: P plans at once through the batch checker, after the check load (their
  // checks are not part of the figures above).
  if (config.plans > 0) {
    checkers.clear();
    std::vector<std::unique_ptr<rpc::RemoteCollisionChecker>> plan_checkers;
    rpc::RemoteOptions plan_options;  // the planner's defaults, but for the split
    plan_options.split_streams = config.plan_split_streams;
    for (int i = 0; i < config.plans; ++i) {
      absl::StatusOr<std::unique_ptr<rpc::RemoteCollisionChecker>> checker =
          rpc::MakeRemoteChecker(*pods, s.problem.robot, s.problem.scene, s.fcl, plan_options);
      if (!checker.ok()) return checker.status();
      plan_checkers.push_back(*std::move(checker));
    }
    std::vector<absl::StatusOr<planning::RrtResult>> plans(static_cast<size_t>(config.plans),
                                                           absl::UnknownError("not run"));
    std::vector<double> plan_s(static_cast<size_t>(config.plans));
    const double plan_self_cpu0 = vrc::ProcessCpuSeconds();
    double plan_pods_cpu0 = 0;
    for (const auto& p : processes) plan_pods_cpu0 += CpuSecondsOf(p->pid());
    const auto plans0 = std::chrono::steady_clock::now();
    std::vector<std::thread> plan_threads;
    for (int i = 0; i < config.plans; ++i) {
      plan_threads.emplace_back([&, i] {
        planning::RrtOptions options = s.request.rrt;
        options.seed = static_cast<uint64_t>(i + 1);
        const auto start = std::chrono::steady_clock::now();
        plans[static_cast<size_t>(i)] =
            planning::PlanRrt(*s.problem.robot, *plan_checkers[static_cast<size_t>(i)],
                              s.problem.q_start, *s.problem.q_goal, s.problem.constraint, options);
        plan_s[static_cast<size_t>(i)] =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      });
    }
    for (std::thread& t : plan_threads) t.join();
    const double plans_wall_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - plans0).count();
    int solved = 0;
    double sum = 0;
    uint64_t cd_queries = 0, speculative = 0, remote_calls = 0;
    for (int i = 0; i < config.plans; ++i) {
      if (!plans[static_cast<size_t>(i)].ok()) return plans[static_cast<size_t>(i)].status();
      solved += plans[static_cast<size_t>(i)]->solved ? 1 : 0;
      sum += plan_s[static_cast<size_t>(i)];
      cd_queries += plans[static_cast<size_t>(i)]->cd_queries;
      const collision::TransportStats stats =
          plan_checkers[static_cast<size_t>(i)]->transport_stats();
      speculative += stats.speculative_configurations;
      remote_calls += stats.remote_calls;
    }
    // A first-free batch split across several streams checks the later parts speculatively:
    // work that pays off with idle cores and competes with the useful checks without them.
    row["plan_cd_queries"] = cd_queries;
    row["plan_speculative_configurations"] = speculative;
    row["plan_remote_calls"] = remote_calls;
    row["planning_s"] = sum / config.plans;
    row["plans"] = config.plans;
    row["plans_solved"] = solved;
    row["plans_wall_s"] = plans_wall_s;
    // The planners (RRT, forward kinematics of the tree, the streams) run in this process.
    double plan_pods_cpu = -plan_pods_cpu0;
    for (const auto& p : processes) plan_pods_cpu += CpuSecondsOf(p->pid());
    row["plan_cpu_cores"] = {
        {"bench", (vrc::ProcessCpuSeconds() - plan_self_cpu0) / plans_wall_s},
        {"pods",
         processes.empty() ? nlohmann::json() : nlohmann::json(plan_pods_cpu / plans_wall_s)}};
  }
  return row;
}

std::string Cell(double v, int decimals) {
  if (!std::isfinite(v)) return "-";
  return absl::StrFormat("%.*f", decimals, v);
}

}  // namespace

absl::Status WriteFileSdTargets(const std::string& path, const std::vector<std::string>& addresses,
                                const std::map<std::string, std::string>& labels) {
  const nlohmann::json targets =
      nlohmann::json::array({{{"targets", addresses}, {"labels", labels}}});
  // Written aside and renamed: Prometheus's file watcher must never read half a file.
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp);
    out << targets.dump(1) << "\n";
    if (!out) return absl::InternalError(absl::StrCat("cannot write ", tmp));
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    return absl::InternalError(absl::StrCat("cannot rename ", tmp, " to ", path));
  }
  return absl::OkStatus();
}

absl::Status CheckScrapeInterval(double scrape_interval_s) {
  if (!(scrape_interval_s >= 0.1) || scrape_interval_s > 60) {
    return absl::InvalidArgumentError(
        absl::StrCat("--scrape-interval-s ", scrape_interval_s, " is not in 0.1..60"));
  }
  return absl::OkStatus();
}

absl::StatusOr<std::unique_ptr<metrics::PrometheusServer>> StartFileSdPrometheus(
    const std::string& binary, const std::string& dir, const std::string& job,
    const std::string& targets_path, double scrape_interval_s, const std::string& writer) {
  const int interval_ms = static_cast<int>(std::lround(scrape_interval_s * 1e3));
  const std::string config_yaml = absl::StrFormat(
      "# written by %s\n"
      "global:\n"
      "  scrape_interval: %dms\n"
      "  scrape_timeout: %dms\n"
      "  evaluation_interval: %dms\n"
      "scrape_configs:\n"
      "  - job_name: %s\n"
      "    file_sd_configs:\n"
      "      - files: ['%s']\n"
      "        refresh_interval: 1s\n",
      writer, interval_ms, interval_ms, interval_ms, job, targets_path);
  absl::StatusOr<std::unique_ptr<metrics::PrometheusServer>> prom =
      metrics::PrometheusServer::Start(binary, dir, config_yaml);
  if (!prom.ok()) return prom.status();
  std::fprintf(stderr, "%s: prometheus %s at %s (dir %s)\n", writer.c_str(), binary.c_str(),
               (*prom)->address().c_str(), dir.c_str());
  return prom;
}

absl::StatusOr<std::vector<int>> ParseCounts(const std::string& flag, const std::string& text) {
  std::vector<int> out;
  for (absl::string_view entry : absl::StrSplit(text, ',', absl::SkipEmpty())) {
    int k = 0;
    if (!absl::SimpleAtoi(entry, &k) || k < 1 || k > 64) {
      return absl::InvalidArgumentError(absl::StrCat(
          "--", flag, ": '", entry, "' is not a ", flag == "pods" ? "pod " : "", "count of 1..64"));
    }
    out.push_back(k);
  }
  if (out.empty()) return absl::InvalidArgumentError(absl::StrCat("--", flag, " is empty"));
  return out;
}

absl::StatusOr<std::string> FindPrometheus(const std::string& flag) {
  if (!flag.empty()) return flag;
  absl::StatusOr<std::string> found = process::FindOnPath("prometheus");
  if (found.ok()) return found;
  return absl::NotFoundError(
      "no prometheus on PATH (Debian package prometheus, see scripts/install-deps.sh; or give "
      "--prometheus PATH)");
}

TempDir::~TempDir() {
  if (path.empty() || keep) return;
  std::error_code ec;
  std::filesystem::remove_all(path, ec);
}

absl::StatusOr<std::string> MakeTempDir(const std::string& prefix) {
  const char* base = std::getenv("TMPDIR");
  std::string templ = absl::StrCat(base && *base ? base : "/tmp", "/", prefix, "-XXXXXX");
  if (mkdtemp(templ.data()) == nullptr) {
    return absl::InternalError(absl::StrCat("mkdtemp ", templ, " failed"));
  }
  return templ;
}

int Elasticity(const std::vector<std::string>& args) {
  cli::FlagSet flags("vrcbench elasticity [flags]");
  Config config;
  std::string pods_text = "1,2,4", metrics_text, plot = "elasticity.svg";
  bool json = false, keep_tmp = false;
  cli::ProblemFlags problem_flags;
  problem_flags.scenario = "pick-place";
  cli::PlannerFlags planner_flags;
  flags.Add("pods", &pods_text, "comma-separated collisiond pod counts, one row each");
  flags.Add("threads", &config.threads, "collisiond --threads of every pod (checks at once)");
  flags.Add("clients", &config.clients,
            "closed-loop clients (threads, one CheckStream each), the same for every row; 0: "
            "2 x the largest pod count");
  flags.Add("batch", &config.batch, "configurations per CheckBatch message");
  flags.Add("seconds", &config.seconds, "length of the check load per row (s)");
  flags.Add("plans", &config.plans,
            "RRT plans run at once after the check load of each row (planning_s: their mean "
            "wall time); 0: none (planning_s null)");
  flags.Add("plan-split-streams", &config.plan_split_streams,
            "streams a plan's large first-free batch is split across (RemoteOptions::"
            "split_streams); 1: none, the same work for every pod count; 0: one per pod, as the "
            "planner does");
  flags.Add("scrape-interval-s", &config.scrape_interval_s, "Prometheus scrape interval (s)");
  flags.Add("count-tolerance", &config.count_tolerance,
            "largest relative difference between Prometheus's and the bench's check counts");
  flags.Add("rate-tolerance", &config.rate_tolerance,
            "largest relative difference between Prometheus's rate() and the bench's checks/s");
  flags.Add("collisiond", &config.collisiond, "collisiond binary (default: beside vrcbench)");
  flags.Add("prometheus", &config.prometheus, "prometheus binary (default: the one on PATH)");
  flags.Add("collision-target", &config.collision_target,
            "gRPC target of running collisiond pods (one row; --pods is then unused)");
  flags.Add("collision-metrics", &metrics_text,
            "with --collision-target: the pods' metrics HOST:PORT, comma-separated (the row's "
            "pod count)");
  flags.Add("plot", &plot, "SVG file written with the figures; 'none': no plot");
  flags.Add("json", &json, "print the rows as one JSON object");
  flags.Add("keep-tmp", &keep_tmp, "keep Prometheus's temp directory (config, log, TSDB)");
  problem_flags.Register(&flags);
  planner_flags.Register(&flags);
  if (absl::Status st = flags.Parse(args); !st.ok()) return Fail(2, st);
  if (flags.help_requested()) {
    std::cout << flags.Help();
    return 0;
  }
  if (absl::Status st = flags.ExpectNoPositional(); !st.ok()) return Fail(2, st);
  if (config.collision_target.empty()) {
    absl::StatusOr<std::vector<int>> counts = ParseCounts("pods", pods_text);
    if (!counts.ok()) return Fail(2, counts.status());
    config.pod_counts = *counts;
    if (!metrics_text.empty()) {
      return Fail(2, absl::InvalidArgumentError("--collision-metrics needs --collision-target"));
    }
  } else {
    config.collision_metrics = absl::StrSplit(metrics_text, ',', absl::SkipEmpty());
    if (config.collision_metrics.empty()) {
      return Fail(2, absl::InvalidArgumentError(absl::StrCat(
                         "--collision-target ", config.collision_target,
                         " needs --collision-metrics HOST:PORT,... (Prometheus scrapes them)")));
    }
    config.pod_counts = {static_cast<int>(config.collision_metrics.size())};
  }
  const int max_pods = *std::max_element(config.pod_counts.begin(), config.pod_counts.end());
  if (config.threads < 1) {
    return Fail(
        2, absl::InvalidArgumentError(absl::StrCat("--threads ", config.threads, " must be >= 1")));
  }
  if (config.clients == 0) config.clients = std::max(2, 2 * max_pods);
  if (config.clients < 2 * max_pods) {
    return Fail(2, absl::InvalidArgumentError(absl::StrCat("--clients ", config.clients,
                                                           " is fewer than 2 x ", max_pods,
                                                           " pods: every pod must be kept busy")));
  }
  if (config.batch < 1 || config.batch > 65536) {
    return Fail(2, absl::InvalidArgumentError(
                       absl::StrCat("--batch ", config.batch, " is not in 1..65536")));
  }
  if (absl::Status st = CheckScrapeInterval(config.scrape_interval_s); !st.ok()) {
    return Fail(2, st);
  }
  // rate() needs at least two scrapes inside the window.
  if (!(config.seconds >= 3 * config.scrape_interval_s)) {
    return Fail(2, absl::InvalidArgumentError(absl::StrCat("--seconds ", config.seconds,
                                                           " must be >= 3 scrape intervals (",
                                                           3 * config.scrape_interval_s, " s)")));
  }
  if (config.plan_split_streams < 0) {
    return Fail(2, absl::InvalidArgumentError(absl::StrCat(
                       "--plan-split-streams ", config.plan_split_streams, " must be >= 0")));
  }
  if (config.plans < 0) {
    return Fail(
        2, absl::InvalidArgumentError(absl::StrCat("--plans ", config.plans, " must be >= 0")));
  }
  if (!(config.count_tolerance >= 0) || !(config.rate_tolerance >= 0)) {
    return Fail(2,
                absl::InvalidArgumentError("--count-tolerance and --rate-tolerance must be >= 0"));
  }
  absl::StatusOr<std::string> prometheus = FindPrometheus(config.prometheus);
  if (!prometheus.ok()) return Fail(2, prometheus.status());
  config.prometheus = *prometheus;
  if (config.collisiond.empty()) config.collisiond = cli::ExecutableDir() + "/collisiond";

  absl::StatusOr<cli::Problem> problem = cli::LoadProblem(problem_flags);
  if (!problem.ok()) return Fail(2, problem.status());
  if (!problem->q_goal.has_value() && config.plans > 0) {
    return Fail(2, absl::InvalidArgumentError(
                       "--plans needs a goal configuration (the scenario has none; --plans 0)"));
  }
  planner_flags.type = "rrt";
  absl::StatusOr<planning::PlanRequest> request = cli::BuildRequest(*problem, planner_flags);
  if (!request.ok()) return Fail(2, request.status());
  collision::FclOptions fcl;
  fcl.padding_m = planner_flags.padding_m;
  fcl.acm = collision::ComputeAllowedCollisionMatrix(*problem->robot, {});

  // The fixed work: 4096 configurations (at least one batch) uniform within the joint limits.
  const model::RobotModel& robot = *problem->robot;
  Rng rng(1);
  const int num_batches = std::max(1, 4096 / config.batch);
  std::vector<Eigen::MatrixXd> batches;
  for (int b = 0; b < num_batches; ++b) {
    Eigen::MatrixXd q(robot.num_positions(), config.batch);
    for (int c = 0; c < config.batch; ++c) {
      for (int j = 0; j < q.rows(); ++j) {
        q(j, c) = rng.Uniform(robot.limits()[j].lower, robot.limits()[j].upper);
      }
    }
    batches.push_back(std::move(q));
  }

  TempDir tmp;
  tmp.keep = keep_tmp;
  {
    absl::StatusOr<std::string> dir = MakeTempDir("vrcbench-elasticity");
    if (!dir.ok()) return Fail(1, dir.status());
    tmp.path = *dir;
  }
  const std::string targets_path = tmp.path + "/collisiond-targets.json";
  if (absl::Status st = WriteFileSdTargets(targets_path, {}, {{"row", "-1"}, {"pods", "0"}});
      !st.ok())
    return Fail(1, st);
  absl::StatusOr<std::unique_ptr<metrics::PrometheusServer>> prom =
      StartFileSdPrometheus(config.prometheus, tmp.path, "collisiond", targets_path,
                            config.scrape_interval_s, "vrcbench elasticity");
  if (!prom.ok()) return Fail(1, prom.status());

  Shared shared{config, *problem, fcl, *request, batches, **prom, targets_path};
  nlohmann::json rows = nlohmann::json::array();
  std::vector<ElasticityPoint> points;
  std::vector<std::string> cross_check_errors;
  for (size_t i = 0; i < config.pod_counts.size(); ++i) {
    absl::StatusOr<nlohmann::json> row = RunRow(shared, static_cast<int>(i), config.pod_counts[i]);
    if (!row.ok()) return Fail(1, row.status());
    for (const nlohmann::json& e : (*row)["cross_check_errors"]) {
      cross_check_errors.push_back(e.get<std::string>());
    }
    auto number = [](const nlohmann::json& v) { return v.is_number() ? v.get<double>() : kNaN; };
    points.push_back(ElasticityPoint{(*row)["pods"].get<int>(), number((*row)["checks_per_s"]),
                                     number((*row)["bench_checks_per_s"]), number((*row)["p50_ms"]),
                                     number((*row)["p99_ms"]), number((*row)["client_p50_ms"]),
                                     number((*row)["client_p99_ms"])});
    rows.push_back(*std::move(row));
  }
  prom->reset();  // stops Prometheus before its directory goes

  const std::string what = absl::StrFormat(
      "%s: %d clients x CheckBatch of %d configurations, closed loop, %.3g s per row; %s; "
      "%d-core machine",
      problem->name, config.clients, config.batch, config.seconds,
      config.collision_target.empty() ? absl::StrCat("collisiond --threads ", config.threads)
                                      : absl::StrCat("pods at ", config.collision_target),
      std::thread::hardware_concurrency());
  if (plot != "none" && !plot.empty()) {
    std::ofstream out(plot);
    out << ElasticitySvg(points, what,
                         config.threads == 1 && config.collision_target.empty()
                             ? static_cast<int>(std::thread::hardware_concurrency())
                             : 0);
    if (!out) return Fail(1, absl::InternalError(absl::StrCat("cannot write --plot ", plot)));
    std::fprintf(stderr, "vrcbench elasticity: plot written to %s\n", plot.c_str());
  }
  const std::string source =
      "checks_per_s: Prometheus sum(rate(vrc_collisiond_configurations_total{method="
      "\"CheckStream\"}[load window])); p50/p99_ms: histogram_quantile over the pods' CheckStream "
      "handler latency buckets (1-2-5, interpolated); prometheus_checks: the counter's increase "
      "over the load; bench_*: the clients' own counts and round trips; planning_s: mean wall "
      "time of the --plans RRT plans run at once after the load (bench clock)";
  if (json) {
    std::cout << nlohmann::json{{"experiment", "elasticity"},
                                {"scenario", problem->name},
                                {"threads", config.threads},
                                {"clients", config.clients},
                                {"batch", config.batch},
                                {"seconds", config.seconds},
                                {"plans", config.plans},
                                {"plan_split_streams", config.plan_split_streams},
                                {"scrape_interval_s", config.scrape_interval_s},
                                {"count_tolerance", config.count_tolerance},
                                {"rate_tolerance", config.rate_tolerance},
                                {"plot", plot},
                                {"source", source},
                                {"rows", rows}}
                     .dump(1)
              << "\n";
  } else {
    std::printf("%s\n%s\n", what.c_str(), source.c_str());
    std::printf("%4s %12s %12s %21s %8s %8s %9s %9s %10s | %-28s\n", "pods", "checks/s",
                "bench c/s", "checks prom/bench", "p50 ms", "p99 ms", "cli p50", "cli p99",
                "planning_s", "CPU cores bench/pods/prom/all");
    for (const nlohmann::json& r : rows) {
      auto num = [](const nlohmann::json& v) { return v.is_number() ? v.get<double>() : kNaN; };
      const nlohmann::json& cpu = r["cpu_cores"];
      std::printf(
          "%4d %12s %12s %21s %8s %8s %9s %9s %10s | %s/%s/%s/%s\n", r["pods"].get<int>(),
          Cell(num(r["checks_per_s"]), 0).c_str(), Cell(num(r["bench_checks_per_s"]), 0).c_str(),
          absl::StrCat(Cell(num(r["prometheus_checks"]), 0), "/", Cell(num(r["bench_checks"]), 0))
              .c_str(),
          Cell(num(r["p50_ms"]), 3).c_str(), Cell(num(r["p99_ms"]), 3).c_str(),
          Cell(num(r["client_p50_ms"]), 3).c_str(), Cell(num(r["client_p99_ms"]), 3).c_str(),
          Cell(num(r["planning_s"]), 2).c_str(), Cell(num(cpu["bench"]), 2).c_str(),
          Cell(num(cpu["pods"]), 2).c_str(), Cell(num(cpu["prometheus"]), 2).c_str(),
          Cell(num(cpu["machine_busy"]), 2).c_str());
    }
  }
  for (const std::string& e : cross_check_errors) {
    std::fprintf(stderr, "vrcbench elasticity: cross-check failed: %s\n", e.c_str());
  }
  return cross_check_errors.empty() ? 0 : 1;
}

}  // namespace vrc::bench
