// vrcbench elasticity: collision throughput and latency against the number of collisiond pods,
// read back from a real Prometheus server that scrapes the pods.
//
// For each pod count K (--pods 1,2,4): K `collisiond --threads T` processes on loopback (or the
// pods at --collision-target, scraped at --collision-metrics), a Prometheus child process scraping
// their /metrics every --scrape-interval-s, and a FIXED load: --clients C closed-loop clients
// (threads of this process, the same C for every K, C >= 2 K), each with its own batch-mode
// RemoteCollisionChecker (one CheckStream), sending CheckBatch messages of --batch B
// configurations for --seconds D. The configurations are a fixed pool of uniform samples within
// the robot's joint limits (seed 1), taken in turn, so every K checks the same mix of free and
// colliding configurations. Then --plans P Pick & Place RRT plans (seeds 1..P) run at once
// through the batch checker on the same pods, each on one stream (--plan-split-streams 1, so the
// same work at every K; 0 splits large batches over K streams as the planner does, adding
// speculative checks): planning_s is their mean wall time per plan (the bench's clock, not
// Prometheus: no planner service runs here).
//
// Per K, from Prometheus's HTTP API (/api/v1/query evaluated at the end of the load, over the
// load's window W): checks_per_s = sum(rate(vrc_collisiond_configurations_total{method=
// "CheckStream"}[W])), p50/p99 = histogram_quantile over the pods' summed CheckStream handler
// latency buckets (1-2-5 buckets: interpolated, coarse), and the exact counter increase over the
// load (scrapes after the warm-up and after the last answer). Cross-checks, failing the run
// (exit 1) with both numbers named: that increase against the configurations the clients had
// answered (--count-tolerance, default 1%), and the rate against the bench's own count / wall
// time (--rate-tolerance, default 25%: rate() extrapolates over few scrapes). The clients' own
// round-trip quantiles are printed beside the pods' handler latency, and the CPU used during the
// load by this process, the pods, Prometheus and the whole machine (/proc), since on a small
// machine they share the cores.
//
// Thread-safety: Elasticity runs on the calling thread (it starts its client threads itself);
// ElasticitySvg shares no state.
#pragma once

#include <map>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "internal/metrics/prometheus_server.h"

namespace vrc::bench {

// One pod count's figures for the plot (latencies in ms, rates in configurations/s).
struct ElasticityPoint {
  int pods = 0;
  double checks_per_s = 0;                      // Prometheus
  double bench_checks_per_s = 0;                // the clients' own count / wall time
  double p50_ms = 0, p99_ms = 0;                // Prometheus, the pods' handler time
  double client_p50_ms = 0, client_p99_ms = 0;  // the clients' round trip
};

// An SVG document (UTF-8 text) with two panels: checks per second against pods (Prometheus, the
// bench's own count, and linear scaling from the smallest pod count, see machine_cores) and query
// latency against pods on a log scale (p50/p99 of the pods' handler time and of the clients' round
// trip), the legends under the panels. Axes labelled with units; `subtitle` is printed under the
// title (what was run). Points need not be sorted; an empty list gives empty axes. machine_cores >
// 0 caps the linear-scaling line there (pods of one worker thread on this many cores); 0: no cap.
std::string ElasticitySvg(const std::vector<ElasticityPoint>& points, const std::string& subtitle,
                          int machine_cores = 0);

// Shared with the other Prometheus benches (robots.h):
// "1,2,4" -> {1, 2, 4}; INVALID_ARGUMENT naming --`flag` and a bad entry (not an integer 1..64),
// or an empty list.
absl::StatusOr<std::vector<int>> ParseCounts(const std::string& flag, const std::string& text);
// The prometheus binary: `flag` when set, else the first on PATH; NOT_FOUND saying so.
absl::StatusOr<std::string> FindPrometheus(const std::string& flag);
// A Prometheus file_sd target list at `path`: `addresses` (HOST:PORT) with `labels`, written
// aside and renamed (the watcher never reads half a file). INTERNAL naming the file.
absl::Status WriteFileSdTargets(const std::string& path, const std::vector<std::string>& addresses,
                                const std::map<std::string, std::string>& labels);
// INVALID_ARGUMENT naming --scrape-interval-s unless it is in 0.1..60 s.
absl::Status CheckScrapeInterval(double scrape_interval_s);
// A real Prometheus (metrics::PrometheusServer::Start in `dir`) scraping, as job `job`, the
// file_sd target list at `targets_path` (see WriteFileSdTargets) every scrape_interval_s; its
// address printed on stderr after "`writer`: ". Errors: PrometheusServer::Start's.
absl::StatusOr<std::unique_ptr<metrics::PrometheusServer>> StartFileSdPrometheus(
    const std::string& binary, const std::string& dir, const std::string& job,
    const std::string& targets_path, double scrape_interval_s, const std::string& writer);
// A fresh directory $TMPDIR/PREFIX-XXXXXX (TMPDIR unset: /tmp); INTERNAL when mkdtemp fails.
absl::StatusOr<std::string> MakeTempDir(const std::string& prefix);
// A directory removed with everything in it when destroyed (unless `keep`, or `path` empty).
struct TempDir {
  std::string path;
  bool keep = false;
  ~TempDir();
};

// `vrcbench elasticity [flags]`; the process exit code (0 ok, 1 a run or a cross-check failed,
// 2 bad usage).
int Elasticity(const std::vector<std::string>& args);

}  // namespace vrc::bench
