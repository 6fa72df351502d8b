// planner: serves vrc.v1.PlannerService (Plan, PlanStream, GetPlannerInfo) for one robot or
// several (--robots FILE.yaml, cli/robot_list.h: each with its name, model, TCP and machine box; a
// request names its robot, PlanRequest.robot_name), with
// collision checking in-process (--collision none) or on collisiond pods (links, arm, angles,
// batch against --collision-target).
//
// The robot: the bundled Pick & Place arm by default (powercube6 with the pick-place scenario's
// tip link and TCP, the model `hmi plan --scenario pick-place` plans with), a scenario's
// (--scenario: robot, tip link, TCP and its workspace as the default scene), or any URDF
// (--robot, --tip-link, --tcp). A request naming another model hash is refused, so the hmi and
// the planner must load the robot the same way.
//
// With --machinebox HOST:PORT a PlanRequest may ask to execute the plan there (whole after
// planning, or streamed as setpoints); planning then starts from the arm's measured joints.
//
// Exit codes: 0 after SIGTERM/SIGINT (graceful stop), 1 when it cannot start (a pod with another
// model, an address in use), 2 bad flags or input files.
#include <cstdio>
#include <iostream>
#include <iterator>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "internal/cli/flags.h"
#include "internal/cli/problem.h"
#include "internal/cli/robot_list.h"
#include "internal/collision/allowed_collision_matrix.h"
#include "internal/collision/fcl_checker.h"
#include "internal/collision_service/remote_checker.h"
#include "internal/geometry/geometry.h"
#include "internal/model/robot_model.h"
#include "internal/planner_service/machinebox_adapter.h"
#include "internal/planner_service/planner_service.h"
#include "internal/rpc/server.h"
#include "internal/scene/scenario.h"
#include "internal/scene/scene.h"

namespace vrc {
namespace {

constexpr char kUsage[] =
    "planner [--listen HOST:PORT] [--metrics-listen HOST:PORT|none] [--threads N]\n"
    "        [--scenario NAME|YAML | --robot URDF [--tip-link LINK] [--tcp x,y,z,rx,ry,rz]]\n"
    "        [--srdf SRDF [--group NAME] [--held-joints NAME=VALUE,...]] [--package-path DIR]\n"
    "        [--scene YAML] [--collision none|links|arm|angles|batch --collision-target TARGET]\n"
    "        [--padding M] [--machinebox HOST:PORT] [--max-concurrent-plans N]\n"
    "        [--robots ROBOTS.yaml (instead of the robot flags and --machinebox)]";

int Fail(int code, const absl::Status& status) {
  std::fprintf(stderr, "planner: %s\n", std::string(status.message()).c_str());
  return code;
}

int Main(const std::vector<std::string>& args) {
  cli::FlagSet flags(kUsage);
  rpc::ServerFlags server_flags;
  // poll: the plan's checks go out and come back on the plan's own thread (see server.h).
  server_flags.poll_strategy = "poll";
  server_flags.listen = "127.0.0.1:50052";
  server_flags.metrics_listen = "127.0.0.1:9152";
  server_flags.Register(&flags);
  cli::RobotFlags robot_flags;
  std::string scene_file, collision = "none", collision_target;
  std::string machinebox, robots_file;
  // The flags that configure the service write straight into its options, which validate them.
  rpc::PlannerServiceOptions options;
  flags.Add("robots", &robots_file,
            "YAML list of robots to serve (name, urdf, srdf, group, tip_link, tcp, package_path, "
            "held_joints, machinebox, collision_target; see the README); instead of --scenario, "
            "--robot, --tip-link, --tcp, --package-path, --srdf, --group, --held-joints and "
            "--machinebox");
  flags.Add("scenario", &robot_flags.scenario,
            "take the robot, tip link, TCP and default scene from a scenario (name or YAML); "
            "empty, without --robot: the bundled pick-place robot and no default scene");
  flags.Add("robot", &robot_flags.urdf, "URDF file of the robot (instead of --scenario)");
  flags.Add("tip-link", &robot_flags.tip_link,
            "end-effector link (empty: the end of the chain, or the scenario's)");
  flags.Add("tcp", &robot_flags.tcp,
            "tool centre point x,y,z,rx,ry,rz in the tip link's frame (m, rad, URDF rpy)");
  flags.Add("package-path", &robot_flags.package_paths, "directory searched for package:// URIs");
  robot_flags.RegisterMoveIt(&flags);
  flags.Add("scene", &scene_file,
            "workspace YAML used when a request carries no scene (empty: no obstacles)");
  flags.Add("collision", &collision,
            "collision checking: none (in-process FCL) | links | arm | angles | batch (pods)");
  flags.Add("collision-target", &collision_target,
            "gRPC target of the collisiond pods (dns:///collisiond:50051, "
            "ipv4:127.0.0.1:50061,127.0.0.1:50062), balanced round-robin");
  flags.Add("padding", &options.padding_m, "robot link padding for collision checks (m)");
  flags.Add("max-concurrent-plans", &options.max_concurrent_plans,
            "plan requests in progress at once; one more is refused at once (RESOURCE_EXHAUSTED)");
  flags.Add("progress-every", &options.progress_every,
            "PlanStream: one progress event every this many RRT iterations");
  flags.Add("machinebox", &machinebox,
            "machine box (HOST:PORT) that executes plans whose request asks for it; empty: none");
  flags.Add("stream-lead-cycles", &options.stream_lead_cycles,
            "streamed execution: setpoints sent ahead of the one the box plays");
  if (std::optional<int> exit_code = rpc::ParseServerArgs("planner", &flags, server_flags, args)) {
    return *exit_code;
  }
  if (absl::Status s = rpc::ValidatePlannerServiceOptions(options); !s.ok()) return Fail(2, s);
  std::optional<rpc::RemoteMode> remote_mode;
  if (collision != "none") {
    absl::StatusOr<rpc::RemoteMode> mode = rpc::ParseRemoteMode(collision);
    if (!mode.ok()) {
      return Fail(2, absl::InvalidArgumentError(absl::StrCat(
                         "--collision: ", mode.status().message(), " (or none: in-process)")));
    }
    if (collision_target.empty() && robots_file.empty()) {
      return Fail(2, absl::InvalidArgumentError(
                         absl::StrCat("--collision ", collision, " needs --collision-target")));
    }
    remote_mode = *mode;
  } else if (!collision_target.empty()) {
    return Fail(2, absl::InvalidArgumentError(
                       "--collision-target needs --collision links, arm, angles or batch"));
  }
  // The robots: the list's (--robots), else the one the single-robot flags name, called by its
  // model's name, with --machinebox as its box.
  std::vector<cli::ListedRobot> robots;
  if (!robots_file.empty()) {
    for (const char* flag : {"scenario", "robot", "tip-link", "tcp", "package-path", "srdf",
                             "group", "held-joints", "machinebox"}) {
      if (flags.WasSet(flag)) {
        return Fail(
            2, absl::InvalidArgumentError(absl::StrCat(
                   "--robots ", robots_file, " and --", flag,
                   " both given: the robot list names every robot (its ", flag, " in the file)")));
      }
    }
    absl::StatusOr<std::vector<cli::ListedRobot>> listed = cli::LoadRobotList(robots_file);
    if (!listed.ok()) return Fail(2, listed.status());
    robots = *std::move(listed);
  } else {
    absl::StatusOr<cli::LoadedRobot> loaded = cli::LoadRobot(robot_flags);
    if (!loaded.ok()) return Fail(2, loaded.status());
    const std::string name = loaded->robot->name();
    robots.push_back(cli::ListedRobot{.name = name,
                                      .loaded = *std::move(loaded),
                                      .machinebox = machinebox,
                                      .collision_target = "",
                                      .X_WB = Eigen::Isometry3d::Identity(),
                                      .cell = ""});
  }
  for (const cli::ListedRobot& r : robots) {
    if (!r.collision_target.empty() && !remote_mode.has_value()) {
      return Fail(2, absl::InvalidArgumentError(absl::StrCat(
                         "robot ", r.name, " has collision_target ", r.collision_target,
                         ": it needs --collision links, arm, angles or batch")));
    }
  }
  // The default scene: --scene, else the --scenario's workspace; the bundled robot that neither
  // flag names comes without one, and so do the robots of a list.
  scene::Scene default_scene;
  if (!robot_flags.scenario.empty()) default_scene = robots[0].loaded.scenario->scene;
  if (!scene_file.empty()) {
    absl::StatusOr<scene::Scene> scene = scene::LoadSceneFile(scene_file);
    if (!scene.ok()) return Fail(2, scene.status());
    default_scene = *std::move(scene);
  }

  auto registry = std::make_shared<prometheus::Registry>();
  auto metrics = std::make_shared<planner::PlannerMetrics>(*registry);
  // One connection per pod target and model: robots of the same model share it. (Pods that hold
  // any robot will make every robot's entry the same pool: --collision-target.)
  std::map<std::pair<std::string, std::string>, std::shared_ptr<const rpc::CollisionPods>> pods_of;
  std::vector<rpc::PlannerRobotOptions> robot_options;
  // The shared cells (the list's `cell:`): one planner::Cell for the robots naming it, which checks
  // their motions against each other at the planner's padding.
  std::map<std::string, std::shared_ptr<planner::Cell>> cells;
  for (cli::ListedRobot& r : robots) {
    const std::shared_ptr<const model::RobotModel> robot = r.loaded.robot;
    collision::FclOptions fcl;
    fcl.padding_m = options.padding_m;
    fcl.acm = collision::ComputeAllowedCollisionMatrix(*robot);
    const std::string model_hash = collision::CollisionModelHash(*robot, fcl.padding_m, *fcl.acm);
    rpc::PlannerRobotOptions o;
    // The flags' session settings (progress, stream lead, rest), the same for every robot.
    static_cast<planner::PlanningSessionOptions&>(o) = options;
    o.robot = robot;
    o.robot_name = r.name;
    o.collision_model_hash = model_hash;
    o.default_scene = default_scene;
    o.metrics = metrics;
    if (!r.cell.empty()) {
      std::shared_ptr<planner::Cell>& cell = cells[r.cell];
      if (cell == nullptr) cell = std::make_shared<planner::Cell>(r.cell, options.padding_m);
      o.cell = cell;
      o.X_WB = r.X_WB;
    }
    if (!r.machinebox.empty()) {
      // Not contacted now: the box may start after the planner; each executing request asks it.
      o.machinebox = std::make_shared<rpc::MachineBoxAdapter>(r.machinebox);
    }
    if (!remote_mode.has_value()) {
      // Built now, so that the first plan in the default scene does not pay for the BVHs.
      o.checker_factory = planner::MakeInProcessCheckerFactory(robot, fcl, 16, metrics, r.name);
      const std::string default_hash = scene::SceneHash(default_scene);
      if (auto warm = o.checker_factory(default_scene, default_hash); !warm.ok()) {
        return Fail(2, warm.status());
      }
    } else {
      const std::string target = r.collision_target.empty() ? collision_target : r.collision_target;
      if (target.empty()) {
        return Fail(2, absl::InvalidArgumentError(absl::StrCat(
                           "--collision ", collision, " needs --collision-target (robot ", r.name,
                           " names no collision_target)")));
      }
      // Pods that lack the robot's model get it inline (its package) with the first check; every
      // check names it by hash (the kinematics Service_angles runs).
      absl::StatusOr<model::RobotPackage> package = cli::ReadRobotPackage(r.loaded);
      if (!package.ok()) return Fail(2, package.status());
      std::shared_ptr<const rpc::CollisionPods>& shared_pods = pods_of[{target, model_hash}];
      if (shared_pods == nullptr) {
        absl::StatusOr<std::shared_ptr<rpc::CollisionPods>> pods =
            rpc::CollisionPods::Connect(target, model_hash, 0, 10000, /*model_is_sent=*/true);
        if (!pods.ok()) {
          // With several robots the message says whose pods they are.
          if (robots.size() == 1) return Fail(1, pods.status());
          return Fail(1, absl::Status(pods.status().code(), absl::StrCat("robot ", r.name, ": ",
                                                                         pods.status().message())));
        }
        shared_pods = *std::move(pods);
      }
      rpc::RemoteOptions remote;
      remote.mode = *remote_mode;
      remote.model_package = std::make_shared<const model::RobotPackage>(*std::move(package));
      remote.observe_call = [metrics, name = r.name](absl::string_view method, double seconds) {
        metrics->ObserveRemoteCall(name, method, seconds);
      };
      o.collision_target = target;
      o.pod_model_hashes = shared_pods->pod_model_hashes();
      o.checker_factory = [shared_pods, robot, fcl, remote](const scene::Scene& scene,
                                                            const std::string& /*scene_hash*/)
          -> absl::StatusOr<std::unique_ptr<collision::CollisionChecker>> {
        absl::StatusOr<std::unique_ptr<rpc::RemoteCollisionChecker>> checker =
            rpc::MakeRemoteChecker(shared_pods, robot, scene, fcl, remote);
        if (!checker.ok()) return checker.status();
        return std::unique_ptr<collision::CollisionChecker>(*std::move(checker));
      };
    }
    std::fprintf(
        stderr, "planner: robot %s (%s, %d joints), model %s, collision %s%s%s%s\n", r.name.c_str(),
        robot->name().c_str(), robot->num_positions(), model_hash.c_str(), collision.c_str(),
        o.collision_target.empty() ? "" : absl::StrCat(" via ", o.collision_target).c_str(),
        r.machinebox.empty() ? "" : absl::StrCat(", machine box ", r.machinebox).c_str(),
        r.cell.empty() ? "" : absl::StrCat(", cell ", r.cell).c_str());
    robot_options.push_back(std::move(o));
  }
  options.collision = collision;
  static_cast<rpc::PlannerRobotOptions&>(options) = std::move(robot_options[0]);
  options.more_robots.assign(std::make_move_iterator(robot_options.begin() + 1),
                             std::make_move_iterator(robot_options.end()));
  if (absl::Status s = rpc::ValidatePlannerServiceOptions(options); !s.ok()) return Fail(2, s);

  rpc::PlannerServiceImpl service(std::move(options));
  rpc::ServerOptions server_options;
  server_options.name = "planner";
  server_options.flags = server_flags;
  server_options.registry = registry;
  server_options.services.push_back({&service, v1::PlannerService::service_full_name()});
  if (absl::Status s = rpc::RunServer(std::move(server_options)); !s.ok()) {
    return Fail(s.code() == absl::StatusCode::kInvalidArgument ? 2 : 1, s);
  }
  return 0;
}

}  // namespace
}  // namespace vrc

int main(int argc, char** argv) {
  return vrc::Main(std::vector<std::string>(argv + 1, argv + argc));
}
