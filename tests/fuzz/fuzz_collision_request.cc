// collisiond's requests, handled in-process: a request proto parsed from the input
// (ParseFromArray) goes to CollisionServiceImpl's method, on the bundled PowerCube arm with no
// network (a default grpc::ServerContext: no deadline, never cancelled, no peer). The service
// converts it (convert.h), looks up or builds the scene and checks it with FCL.
//
// Input: byte 0 picks the method (bits 0-2: GetModelInfo, RegisterScene, CheckLinkPose,
// CheckLinkPoses, CheckAngles, CheckBatch, CheckMotion, FindContact) and what the target fills in
// for the fuzzer, which cannot guess a SHA-256: bit 3 sets context.model_hash to the pod's, bit 4
// sets context.scene_hash to the hash of the context's inline scene when it converts (else to the
// empty scene's, which the pod always has). The rest is the request message.
//
// Bounds are small so that every input is quick: batches and motions of at most 256
// configurations, scenes of at most 2000 triangles.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <memory>

#include "grpcpp/server_context.h"
#include "internal/collision_service/collision_service.h"
#include "internal/rpc/convert.h"
#include "internal/scene/scene.h"
#include "internal/testing/test_robots.h"
#include "tests/fuzz/fuzz_util.h"
#include "vrc/v1/collision.pb.h"

namespace {

using vrc::rpc::CollisionServiceImpl;

CollisionServiceImpl& Service() {
  static CollisionServiceImpl* service = [] {
    std::shared_ptr<const vrc::model::RobotModel> robot =
        vrc::testing::PickPlaceRobot(vrc::testing::PickPlaceScenario());
    vrc::rpc::CollisionServiceOptions options;
    options.max_batch_configurations = 256;
    options.max_scene_triangles = 2000;
    options.scene_cache_size = 8;
    absl::StatusOr<std::unique_ptr<CollisionServiceImpl>> created =
        CollisionServiceImpl::Create(robot, options, /*registry=*/nullptr);
    if (!created.ok()) std::abort();
    return created->release();
  }();
  return *service;
}

const std::string& EmptySceneHash() {
  static const std::string* hash = new std::string(vrc::scene::SceneHash(vrc::scene::Scene{}));
  return *hash;
}

void Fill(uint8_t flags, vrc::v1::CheckContext* context) {
  if ((flags & 0x08) != 0) context->set_model_hash(Service().model_hash());
  if ((flags & 0x10) == 0) return;
  context->set_scene_hash(EmptySceneHash());
  if (!context->has_scene()) return;
  absl::StatusOr<vrc::scene::Scene> scene = vrc::rpc::SceneFromProto(context->scene());
  if (scene.ok()) context->set_scene_hash(vrc::scene::SceneHash(*scene));
}

template <typename Request, typename Response, typename Method>
void Handle(uint8_t flags, const uint8_t* data, size_t size, Method method) {
  Request request;
  if (!request.ParseFromArray(data, static_cast<int>(size))) return;
  if constexpr (requires { request.mutable_context(); }) Fill(flags, request.mutable_context());
  grpc::ServerContext context;
  Response response;
  const grpc::Status status = (Service().*method)(&context, &request, &response);
  vrc::fuzz::Report(
      Request::descriptor()->name(),
      absl::Status(static_cast<absl::StatusCode>(status.error_code()), status.error_message()));
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const uint8_t flags = data[0];
  ++data;
  --size;
  namespace v1 = vrc::v1;
  switch (flags & 0x07) {
    case 0:
      Handle<v1::GetModelInfoRequest, v1::ModelInfo>(flags, data, size,
                                                     &CollisionServiceImpl::GetModelInfo);
      break;
    case 1:
      Handle<v1::RegisterSceneRequest, v1::RegisterSceneResponse>(
          flags, data, size, &CollisionServiceImpl::RegisterScene);
      break;
    case 2:
      Handle<v1::CheckLinkPoseRequest, v1::CheckResponse>(flags, data, size,
                                                          &CollisionServiceImpl::CheckLinkPose);
      break;
    case 3:
      Handle<v1::CheckLinkPosesRequest, v1::CheckResponse>(flags, data, size,
                                                           &CollisionServiceImpl::CheckLinkPoses);
      break;
    case 4:
      Handle<v1::CheckAnglesRequest, v1::CheckResponse>(flags, data, size,
                                                        &CollisionServiceImpl::CheckAngles);
      break;
    case 5:
      Handle<v1::CheckBatchRequest, v1::CheckBatchResponse>(flags, data, size,
                                                            &CollisionServiceImpl::CheckBatch);
      break;
    case 6:
      Handle<v1::CheckMotionRequest, v1::CheckResponse>(flags, data, size,
                                                        &CollisionServiceImpl::CheckMotion);
      break;
    default:
      Handle<v1::CheckAnglesRequest, v1::FindContactResponse>(flags, data, size,
                                                              &CollisionServiceImpl::FindContact);
      break;
  }
  return 0;
}
