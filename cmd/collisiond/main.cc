// collisiond: a stateless collision pod. Serves vrc.v1.CollisionService with the core's FCL checker
// (plus health, reflection and Prometheus metrics) for any robot: it caches the robot models
// clients send (as packages of bytes) by collision-model hash and their scenes by content hash,
// preloads the robot of --robot (`--robot none`: no robot until one is registered), and stops
// gracefully on SIGTERM.
//
// Exit codes: 0 after a signal-initiated stop, 1 when serving fails (address in use), 2 for bad
// usage or a robot that does not load.
#include <cstdio>
#include <iostream>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "internal/cli/flags.h"
#include "internal/cli/problem.h"
#include "internal/collision_service/collision_service.h"
#include "internal/model/robot_model.h"
#include "internal/rpc/server.h"
#include "internal/scene/scenario.h"
#include "prometheus/registry.h"
#include "vrc/v1/collision.grpc.pb.h"

namespace vrc {
namespace {

int Fail(int code, const absl::Status& status) {
  std::fprintf(stderr, "collisiond: %s\n", std::string(status.message()).c_str());
  return code;
}

int Main(const std::vector<std::string>& args) {
  cli::FlagSet flags(
      "collisiond [--listen HOST:PORT] [--metrics-listen HOST:PORT|none] [--threads N] "
      "[--robot URDF|none [--tip-link LINK] [--srdf SRDF [--group NAME] [--held-joints "
      "NAME=VALUE,...]] "
      "[--package-path DIR]] [--padding M] [--scene-cache N] "
      "[--max-batch N] [--max-streams N] [--max-waiting-checks N] [--scene-cache-mib N] "
      "[--max-scene-mib N] "
      "[--max-scene-triangles N] [--model-cache-mib N] [--max-model-mib N] "
      "[--max-model-triangles N]");
  rpc::ServerFlags server_flags{
      .listen = "127.0.0.1:50051", .metrics_listen = "127.0.0.1:9151", .poll_strategy = "poll"};
  server_flags.Register(&flags);
  cli::RobotFlags robot_flags;
  double padding_m = 0;
  const rpc::CollisionServiceOptions defaults;
  int scene_cache = 64, max_batch = 65536, max_streams = defaults.max_open_streams;
  int max_waiting = defaults.max_waiting_checks;
  uint64_t scene_cache_mib = defaults.scene_cache_bytes >> 20;
  uint64_t max_scene_mib = defaults.max_scene_bytes >> 20;
  uint64_t max_scene_triangles = defaults.max_scene_triangles;
  uint64_t model_cache_mib = defaults.model_cache_bytes >> 20;
  uint64_t max_model_mib = defaults.max_model_bytes >> 20;
  uint64_t max_model_triangles = defaults.max_model_triangles;
  flags.Add("robot", &robot_flags.urdf,
            "URDF of the robot preloaded (pinned: never evicted); empty: the bundled powercube6 "
            "(chain up to the pick-place tool link); none: no robot, clients send theirs "
            "(RegisterModel, or inline on NOT_FOUND)");
  flags.Add("tip-link", &robot_flags.tip_link,
            "end-effector link; empty: the end of the chain (bundled robot: tool)");
  flags.Add("package-path", &robot_flags.package_paths, "directory searched for package:// URIs");
  robot_flags.RegisterMoveIt(&flags);
  flags.Add("padding", &padding_m, "robot links grow by this much (m); part of the model hash");
  flags.Add("scene-cache", &scene_cache, "scenes kept in the cache (least recently used evicted)");
  flags.Add("scene-cache-mib", &scene_cache_mib,
            "estimated memory of the cached scenes' collision geometry (MiB; least recently used "
            "evicted)");
  flags.Add("max-scene-mib", &max_scene_mib,
            "largest scene accepted, as estimated collision geometry (MiB, <= --scene-cache-mib)");
  flags.Add("max-scene-triangles", &max_scene_triangles, "most mesh triangles a scene may have");
  flags.Add("model-cache-mib", &model_cache_mib,
            "package bytes of the robot models clients sent kept in the cache (MiB; least "
            "recently used evicted; the --robot model is not counted)");
  flags.Add("max-model-mib", &max_model_mib,
            "largest robot package accepted: URDF, SRDF, limits and meshes (MiB, <= "
            "--model-cache-mib)");
  flags.Add("max-model-triangles", &max_model_triangles,
            "most collision triangles a robot model sent by a client may have");
  flags.Add("max-streams", &max_streams, "CheckStreams open at once (more are refused)");
  flags.Add(
      "max-waiting-checks", &max_waiting,
      "checks waiting for a worker at once; one more is refused at once (RESOURCE_EXHAUSTED)");
  flags.Add("max-batch", &max_batch,
            "largest CheckBatch (configurations) and longest motion (samples) accepted");
  if (std::optional<int> exit_code =
          rpc::ParseServerArgs("collisiond", &flags, server_flags, args)) {
    return *exit_code;
  }

  std::optional<cli::LoadedRobot> robot;
  if (robot_flags.urdf != "none") {
    absl::StatusOr<cli::LoadedRobot> loaded = cli::LoadRobot(robot_flags);
    if (!loaded.ok()) return Fail(2, loaded.status());
    robot = *std::move(loaded);
  }

  auto registry = std::make_shared<prometheus::Registry>();
  rpc::CollisionServiceOptions options;
  options.padding_m = padding_m;
  options.scene_cache_size = scene_cache;
  options.max_batch_configurations = max_batch;
  options.max_open_streams = max_streams;
  options.max_waiting_checks = max_waiting;
  options.scene_cache_bytes = scene_cache_mib << 20;
  options.max_scene_bytes = max_scene_mib << 20;
  options.max_scene_triangles = max_scene_triangles;
  options.model_cache_bytes = model_cache_mib << 20;
  options.max_model_bytes = max_model_mib << 20;
  options.max_model_triangles = max_model_triangles;
  options.max_concurrent_checks = server_flags.ResolvedThreads();
  absl::StatusOr<std::unique_ptr<rpc::CollisionServiceImpl>> service =
      rpc::CollisionServiceImpl::Create(robot.has_value() ? robot->robot : nullptr, options,
                                        registry.get());
  if (!service.ok()) return Fail(2, service.status());
  if (robot.has_value()) {
    std::fprintf(stderr, "collisiond: robot %s, %d joints, model hash %s, %d threads\n",
                 robot->urdf.c_str(), robot->robot->num_positions(),
                 (*service)->model_hash().c_str(), options.max_concurrent_checks);
  } else {
    std::fprintf(stderr,
                 "collisiond: no robot (--robot none): serving the models clients send, "
                 "%d threads\n",
                 options.max_concurrent_checks);
  }

  rpc::ServerOptions server_options{
      .name = "collisiond", .flags = server_flags, .services = {}, .registry = registry};
  server_options.services.push_back(
      {service->get(), vrc::v1::CollisionService::service_full_name()});
  server_options.async_methods.push_back(service->get());  // CheckStream
  if (absl::Status s = rpc::RunServer(std::move(server_options)); !s.ok()) return Fail(1, s);
  return 0;
}

}  // namespace
}  // namespace vrc

int main(int argc, char** argv) {
  return vrc::Main(std::vector<std::string>(argv + 1, argv + argc));
}
