// vrcbench robots: R robots planning at once through one planner on one pool of K collisiond
// pods that serve any robot (issue 15).
//
// For each (R, K) of --robots x --pods: K `collisiond --robot none --plaintext` processes on
// loopback (no model until the planner registers one), one `planner --robots LIST --collision
// batch` whose list names R robots, and R client threads of this process, thread r planning robot
// r (PlanRequest.robot_name) in a closed loop for --seconds: the --scenario problem (default the
// bundled pick-place), --type connect or rrt, seeds 1, 2, ... per robot. The R robots are copies
// of the scenario's robot (the bundled PowerCube arm) under the names arm_0..arm_{R-1}, each with
// the scenario's tip link and TCP: the same model hash, so the pods build one model and the
// figures measure concurrency on the pool, not model variety (the Panda plans another problem,
// whose times would not compare). Each robot plans once before the load (the pods learn the
// model and scene then, not during the load).
//
// Per row, read back from a real Prometheus server scraping the planner's /metrics (as
// elasticity.h): plans = the exact increase of vrc_planner_plans_total{result="ok"} over the load
// (scrapes after the warm-up and after the last answer), plans_per_s = that / the load's wall
// time, p50/p99 = the quantiles of vrc_planner_planning_duration_seconds's exact bucket
// differences between those two scrapes, interpolated as histogram_quantile does (the planner's
// buckets 1 ms x 2^i: coarse), all per robot too. The
// clients' own count, errors and round-trip quantiles are printed beside them; Prometheus's count
// must equal the clients' successes (else exit 1 naming both). Without a prometheus binary (none
// on PATH, no --prometheus) the bench says so on stderr and in "source", and the figures are the
// clients' own.
//
// Thread-safety: Robots runs on the calling thread (it starts its client threads itself).
#pragma once

#include <string>
#include <vector>

namespace vrc::bench {

// `vrcbench robots [flags]`; the process exit code (0 every plan succeeded and the counts agree,
// 1 a plan failed, a process did not start or a cross-check failed, 2 bad usage).
int Robots(const std::vector<std::string>& args);

}  // namespace vrc::bench
