// vrcbench mbm: MotionBenchMaker's problems (a folder with one subfolder per family, each with
// sceneNNNN.yaml + requestNNNN.yaml in MoveIt's formats) planned with vrc's CONNECT and with
// OMPL's planners, on the same in-process checker in the same run.
//
// Per problem: the problem is read as `hmi plan --moveit-scene --moveit-request` reads it
// (cli::LoadProblem: the request's start state holds the fingers, goal_constraints[0] is the
// goal), one FclCollisionChecker is built for its scene, and every planner plans on that checker:
//  - connect: planning::Plan with type CONNECT (the search, the shortcut, the time
//    parameterisation and the trajectory's own check: what `hmi plan` returns); the iteration
//    bound is kMaxConnectIterations and --time-limit stops it;
//  - ompl-rrtconnect, ompl-rrt: peers::PlanWithOmpl (OMPL's SimpleSetup::solve at the same motion
//    resolution, no simplification, as the paper rows run it) with --time-limit; its path is then
//    time-parameterised (outside the timing) by interpolation::TimeParameterizePath with the same
//    timing options Plan uses, for the duration column.
// A problem that cannot be read or checked (a pose goal, a group vrc cannot plan, an unsupported
// scene) counts as unsolved for every planner, with the reason, and leaves the time and query
// statistics alone; the bench goes on.
// A run counts as solved only when its joint path starts at the start, ends at the goal and
// every segment checks free at the motion resolution on a second checker built apart for the
// problem (whose queries are not counted).
//
// Reported per family and planner (and over all families): solved / problems; planning time
// (wall clock of the planner call) median, mean and p95 (nearest rank) over every run, solved or
// not; path length (joint-space L2, summed over segments), trajectory duration median over the
// solved runs; CD queries (configurations the checker examined) median over every run. --json
// prints the rows as {family, planner, problems, solved, time_s: {median, mean, p95},
// path_length: {median}, duration_s: {median}, cd_queries: {median}, search_time_s: {median},
// search_cd_queries: {median}} (the search alone: CONNECT without its shortcut and checks)
// and the unsolved runs with their reason. --ompl-log FILE writes OMPL's benchmark log format
// (ompl::tools::Benchmark::saveResultsToStream's), which ompl_benchmark_statistics.py and
// Planner Arena read.
//
// Thread-safety: single-threaded.
#pragma once

#include <string>
#include <vector>

namespace vrc::bench {

// `vrcbench mbm [flags]`; the process exit code (0 ok, 1 a problem could not be run, 2 bad
// usage).
int Mbm(const std::vector<std::string>& args);

}  // namespace vrc::bench
