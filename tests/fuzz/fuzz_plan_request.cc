// The planner's request conversion (rpc::PlanRequestFromProto, plan_convert.h) on a request parsed
// from the input, for the bundled arm's six joints, and, on the client side, the conversion of a
// planner's response (PlanResultFromProto), which `hmi plan --planner` reads from the network.
// A request that decodes is encoded again (PlanRequestToProto) and must decode again (abort
// otherwise): what the planner accepts, the client library can send.
//
// Handling stops at the conversion: PlannerServiceImpl::Plan runs a planning session (a plan of up
// to seconds, CONNECT or RRT for up to 150000 iterations, and a wait for the machine box), which is
// no work for a fuzzer's per-input budget of milliseconds.
//
// Input: byte 0 even: the rest is a PlanRequest; odd: a PlanResponse.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>

#include "internal/planner_service/plan_convert.h"
#include "tests/fuzz/fuzz_util.h"
#include "vrc/v1/planner.pb.h"

namespace {

constexpr int kJoints = 6;  // the bundled PowerCube arm

void Request(const uint8_t* data, size_t size) {
  vrc::v1::PlanRequest request;
  if (!request.ParseFromArray(data, static_cast<int>(size))) return;
  absl::StatusOr<vrc::rpc::DecodedPlanRequest> decoded =
      vrc::rpc::PlanRequestFromProto(request, kJoints);
  vrc::fuzz::Report("PlanRequestFromProto", decoded.status());
  if (!decoded.ok()) return;
  (void)vrc::rpc::CheckRequestRepresentable(decoded->request);
  vrc::v1::PlanRequest again;
  vrc::rpc::PlanRequestToProto(decoded->request,
                               decoded->scene.has_value() ? &*decoded->scene : nullptr,
                               decoded->model_hash, decoded->robot_hash, &again);
  absl::StatusOr<vrc::rpc::DecodedPlanRequest> redecoded =
      vrc::rpc::PlanRequestFromProto(again, kJoints);
  if (!redecoded.ok()) {
    std::fprintf(stderr, "a decoded request does not decode once encoded again: %s\n",
                 redecoded.status().ToString().c_str());
    std::abort();
  }
}

void Response(const uint8_t* data, size_t size) {
  vrc::v1::PlanResponse response;
  if (!response.ParseFromArray(data, static_cast<int>(size))) return;
  vrc::fuzz::Report("PlanResultFromProto", vrc::rpc::PlanResultFromProto(response).status());
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  if ((data[0] & 1) == 0) {
    Request(data + 1, size - 1);
  } else {
    Response(data + 1, size - 1);
  }
  return 0;
}
