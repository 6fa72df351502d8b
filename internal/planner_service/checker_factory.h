// How the planner gets a collision checker for one plan: a CheckerFactory, the in-process FCL one
// (MakeInProcessCheckerFactory) or the remote one cmd/planner builds over collisiond pods, so
// that both serve the same planning code.
#pragma once

#include <functional>
#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "internal/collision/collision_checker.h"
#include "internal/collision/fcl_checker.h"
#include "internal/model/robot_model.h"
#include "internal/planner_service/planner_metrics.h"
#include "internal/scene/scene.h"

namespace vrc::planner {

// Makes the checker for one plan in `scene` (scene_hash == scene::SceneHash(scene)). Called once
// per request, from many threads at once. Its errors end the request (UNAVAILABLE when no pod
// answers, FAILED_PRECONDITION for a pod with another model, ...).
// planning::Plan reports the checker's counts in PlanStats, a remote checker's transport counters
// (TransportStats) included.
using CheckerFactory = std::function<absl::StatusOr<std::unique_ptr<collision::CollisionChecker>>(
    const scene::Scene& scene, const std::string& scene_hash)>;

// --collision none: an FclCollisionChecker per scene hash, built on first use (at most
// `max_scenes` kept, the least recently used dropped) and Clone()d for every plan. `options`
// should carry the allowed-collision matrix, computed once per process. `metrics` (may be null)
// counts the checker builds under robot=`robot_label` ("": the model's name). Errors:
// FclCollisionChecker::Create's for a new scene.
// Thread-safe.
CheckerFactory MakeInProcessCheckerFactory(std::shared_ptr<const model::RobotModel> robot,
                                           collision::FclOptions options, int max_scenes = 16,
                                           std::shared_ptr<PlannerMetrics> metrics = nullptr,
                                           std::string robot_label = "");

}  // namespace vrc::planner
