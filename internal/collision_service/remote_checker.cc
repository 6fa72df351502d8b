#include "internal/collision_service/remote_checker.h"

#include <grpcpp/grpcpp.h>

#include <algorithm>
#include <chrono>
#include <map>
#include <mutex>
#include <thread>
#include <utility>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "internal/collision_service/overload.h"
#include "internal/common/check.h"
#include "internal/rpc/channel.h"
#include "internal/rpc/convert.h"
#include "internal/rpc/status.h"
#include "vrc/v1/collision.grpc.pb.h"

namespace vrc::rpc {
namespace {

using Stub = v1::CollisionService::Stub;

// A stream outliving this is reopened before its next message, so that its deadline (which
// bounds a message on a hung pod) never cuts one off.
constexpr std::chrono::seconds kStreamLifetime(120);

std::chrono::system_clock::time_point DeadlineIn(int timeout_ms) {
  return std::chrono::system_clock::now() + std::chrono::milliseconds(timeout_ms);
}

// Errors after which another pod (or the same one after a backoff) may succeed: the pod is gone
// or going (UNAVAILABLE), the stream was cut by the server (its maximum connection age, a
// shutdown: CANCELLED/ABORTED arrive on streams the server closes), or the pod shed the call
// under overload (overload.h).
bool IsPodFailure(const absl::Status& status) {
  const absl::StatusCode code = status.code();
  return code == absl::StatusCode::kUnavailable || code == absl::StatusCode::kCancelled ||
         code == absl::StatusCode::kAborted || IsOverloaded(status);
}

int ListedAddresses(absl::string_view target) {
  if (!absl::StartsWith(target, "ipv4:") && !absl::StartsWith(target, "ipv6:")) return 0;
  return static_cast<int>(
      std::vector<absl::string_view>(absl::StrSplit(target.substr(5), ',', absl::SkipEmpty()))
          .size());
}

void Backoff(int attempt) { std::this_thread::sleep_for(std::chrono::milliseconds(5 * attempt)); }

v1::CheckContext* MutableContext(v1::StreamCheckRequest* request) {
  switch (request->check_case()) {
    case v1::StreamCheckRequest::kBatch:
      return request->mutable_batch()->mutable_context();
    case v1::StreamCheckRequest::kMotion:
      return request->mutable_motion()->mutable_context();
    case v1::StreamCheckRequest::kAngles:
      return request->mutable_angles()->mutable_context();
    case v1::StreamCheckRequest::CHECK_NOT_SET:
      break;
  }
  VRC_CHECK(false) << "stream request without a check";
  return nullptr;
}

absl::Status ResponseStatus(const v1::StreamCheckResponse& response, absl::string_view what) {
  if (response.status_code() == 0) return absl::OkStatus();
  return absl::Status(static_cast<absl::StatusCode>(response.status_code()),
                      absl::StrCat(what, ": ", response.status_message()));
}

// One CheckStream to whichever pod the channel picked when it was opened, on gRPC's async API
// with a completion queue this thread polls itself: Send posts the read of the answer right after
// the write, so the answer is taken in the moment it arrives, and no other thread is woken on the
// way (the sync API waits for the write to complete before it can post the read). The read is
// posted after the write, not earlier: a read posted while the stream is idle makes the transport
// send its flow-control window update at once, a sendmsg of its own per message; posted behind
// the write, the update rides in the next write. A message that gets no answer within the call
// timeout cancels the stream (a hung pod).
class CheckStream {
 public:
  CheckStream(Stub* stub, StreamBalancer* balancer, int timeout_ms)
      : stub_(stub), balancer_(balancer), timeout_ms_(timeout_ms) {}
  ~CheckStream() {
    Close();
    cq_.Shutdown();
    void* tag;
    bool ok;
    while (cq_.Next(&tag, &ok)) {
    }
  }

  const std::string& peer() const { return peer_; }

  // Sends one message, opening the stream first if needed. On failure the stream is closed and
  // the returned status says why.
  absl::Status Send(const v1::StreamCheckRequest& request) {
    if (rw_ != nullptr && std::chrono::steady_clock::now() - opened_ > kStreamLifetime) Close();
    if (rw_ == nullptr) {
      if (absl::Status s = Open(); !s.ok()) return s;
    }
    rw_->Write(request, Tag(kWrite));
    rw_->Read(&response_, Tag(kRead));
    pending_ = 2;
    balancer_->Sent(peer_);
    return absl::OkStatus();
  }

  // The answer to the message sent last.
  absl::Status Receive(v1::StreamCheckResponse* response) {
    if (rw_ == nullptr) return absl::UnavailableError("collision stream is closed");
    bool all_ok = true;
    if (!Drain(&all_ok)) return Fail("waiting for an answer from");
    if (!all_ok) return Fail("talking to");
    response->Swap(&response_);
    return absl::OkStatus();
  }

  void Close() {
    if (rw_ == nullptr) return;
    Cancel();
    balancer_->Closed(peer_);
    peer_.clear();
  }

 private:
  enum Op : intptr_t { kStart = 1, kRead, kWrite, kFinish };
  static void* Tag(Op op) { return reinterpret_cast<void*>(static_cast<intptr_t>(op)); }

  // Opens the stream and keeps it on the pod round robin picked if the balancer agrees; else
  // cancels it and opens another (the next pick), up to once per known pod. The pick is made
  // when the call starts, so the peer is known before any message is sent.
  absl::Status Open() {
    const int tries = std::max(1, balancer_->known_pods());
    for (int attempt = 1;; ++attempt) {
      context_ = std::make_unique<grpc::ClientContext>();
      context_->set_deadline(std::chrono::system_clock::now() + kStreamLifetime +
                             std::chrono::seconds(30));
      rw_ = stub_->PrepareAsyncCheckStream(context_.get(), &cq_);
      rw_->StartCall(Tag(kStart));
      pending_ = 1;
      opened_ = std::chrono::steady_clock::now();
      bool ok = true;
      if (!Drain(&ok) || !ok) return Fail("opening a stream to");
      const std::string peer = context_->peer();
      if (attempt >= tries || balancer_->ShouldStay(peer)) {
        peer_ = peer;
        balancer_->Opened(peer_);
        return absl::OkStatus();
      }
      Cancel();
    }
  }

  // Cancels the open stream and waits for its operations and status.
  void Cancel() {
    context_->TryCancel();
    bool all_ok;
    Drain(&all_ok);
    grpc::Status status;
    (void)Finish(&status);
    rw_.reset();
    context_.reset();
  }

  // Waits for the pending operations. False when the call timeout passed first (the stream is
  // then cancelled and its operations drained); *all_ok says whether every one succeeded.
  bool Drain(bool* all_ok) {
    *all_ok = true;
    bool in_time = true;
    const auto deadline = std::chrono::system_clock::now() + std::chrono::milliseconds(timeout_ms_);
    while (pending_ > 0) {
      void* tag;
      bool ok = false;
      const grpc::CompletionQueue::NextStatus next =
          in_time ? cq_.AsyncNext(&tag, &ok, deadline)
                  : (cq_.Next(&tag, &ok) ? grpc::CompletionQueue::GOT_EVENT
                                         : grpc::CompletionQueue::SHUTDOWN);
      if (next == grpc::CompletionQueue::TIMEOUT) {
        in_time = false;
        context_->TryCancel();  // the pending operations now complete, not ok
        continue;
      }
      if (next == grpc::CompletionQueue::SHUTDOWN) break;
      --pending_;
      *all_ok = *all_ok && ok;
    }
    pending_ = 0;
    return in_time;
  }

  bool Finish(grpc::Status* status) {
    rw_->Finish(status, Tag(kFinish));
    void* tag;
    bool ok = false;
    return cq_.Next(&tag, &ok) && ok;
  }

  absl::Status Fail(absl::string_view doing) {
    const std::string peer = context_->peer();
    context_->TryCancel();
    bool all_ok;
    Drain(&all_ok);
    grpc::Status status;
    if (!Finish(&status) || status.ok()) {
      status = grpc::Status(grpc::StatusCode::UNAVAILABLE, "stream ended");
    }
    rw_.reset();
    context_.reset();
    if (!peer_.empty()) {
      balancer_->Closed(peer_);
      balancer_->Forget(peer_);
    }
    peer_.clear();
    // A stream the server ended is a pod failure whatever code it carries.
    return absl::UnavailableError(absl::StrCat("collision stream ", doing, " pod ", peer, ": ",
                                               status.error_message(), " (code ",
                                               static_cast<int>(status.error_code()), ")"));
  }

  Stub* stub_;
  StreamBalancer* balancer_;
  const int timeout_ms_;
  grpc::CompletionQueue cq_;
  std::unique_ptr<grpc::ClientContext> context_;
  std::unique_ptr<grpc::ClientAsyncReaderWriter<v1::StreamCheckRequest, v1::StreamCheckResponse>>
      rw_;
  v1::StreamCheckResponse response_;
  int pending_ = 0;
  std::chrono::steady_clock::time_point opened_;
  std::string peer_;
};

}  // namespace

absl::StatusOr<RemoteMode> ParseRemoteMode(absl::string_view text) {
  const std::string lower = absl::AsciiStrToLower(text);
  if (lower == "links") return RemoteMode::kLinks;
  if (lower == "arm") return RemoteMode::kArm;
  if (lower == "angles") return RemoteMode::kAngles;
  if (lower == "batch") return RemoteMode::kBatch;
  return absl::InvalidArgumentError(
      absl::StrCat("unknown remote collision mode '", text, "' (links, arm, angles or batch)"));
}

const char* RemoteModeName(RemoteMode mode) {
  switch (mode) {
    case RemoteMode::kLinks:
      return "links";
    case RemoteMode::kArm:
      return "arm";
    case RemoteMode::kAngles:
      return "angles";
    case RemoteMode::kBatch:
      return "batch";
  }
  return "?";
}

absl::StatusOr<std::shared_ptr<CollisionPods>> CollisionPods::Connect(
    const std::string& target, const std::string& expected_model_hash, int probes, int timeout_ms,
    bool model_is_sent) {
  if (target.empty()) return absl::InvalidArgumentError("collision target is empty");
  auto pods = std::shared_ptr<CollisionPods>(new CollisionPods());
  pods->target_ = target;
  pods->model_hash_ = expected_model_hash;
  pods->listed_addresses_ = ListedAddresses(target);
  // Keepalive: a dead pod is found within seconds on an idle connection.
  const ChannelOptions channel_options{.round_robin = true, .keepalive = true};
  pods->channel_ = MakeChannel(target, channel_options);

  // Each listed address is asked on a channel of its own: round robin alone may send every probe
  // to the pod that connected first. Other targets (DNS) are asked `probes` times through the
  // balanced channel; every check carries the model hash anyway, so a pod joining later with
  // another model answers FAILED_PRECONDITION instead of a verdict.
  std::vector<std::shared_ptr<grpc::Channel>> probe_channels;
  if (pods->listed_addresses_ > 0 && probes <= 0) {
    const absl::string_view scheme = absl::string_view(target).substr(0, 5);
    for (absl::string_view address :
         absl::StrSplit(absl::string_view(target).substr(5), ',', absl::SkipEmpty())) {
      probe_channels.push_back(MakeChannel(absl::StrCat(scheme, address), channel_options));
    }
  } else {
    probe_channels.assign(std::max(1, probes), pods->channel_);
  }
  std::vector<std::string> peers;
  for (const std::shared_ptr<grpc::Channel>& channel : probe_channels) {
    auto stub = v1::CollisionService::NewStub(channel);
    grpc::ClientContext context;
    context.set_deadline(DeadlineIn(timeout_ms));
    // Wait for the first connection instead of failing while the channel is still connecting.
    context.set_wait_for_ready(true);
    v1::ModelInfo info;
    v1::GetModelInfoRequest request;
    request.set_model_hash(expected_model_hash);
    const grpc::Status status = stub->GetModelInfo(&context, request, &info);
    if (status.error_code() == grpc::StatusCode::NOT_FOUND) {
      peers.push_back(context.peer());
      pods->pod_model_hashes_.push_back(absl::StrCat(context.peer(), "=none"));
      if (model_is_sent) continue;
      // For the message: the model the pod was started with, if any.
      grpc::ClientContext own_context;
      own_context.set_deadline(DeadlineIn(timeout_ms));
      const grpc::Status own = stub->GetModelInfo(&own_context, v1::GetModelInfoRequest(), &info);
      return absl::FailedPreconditionError(absl::StrCat(
          "collision pod ", context.peer(),
          own.ok() ? absl::StrCat(" serves robot '", info.robot_name(), "' with model hash ",
                                  info.model_hash())
                   : std::string(" was started with no robot (--robot none)"),
          ", the planner's model hash is ", expected_model_hash,
          ": refusing to plan against a different model (no robot package to send it)"));
    }
    if (!status.ok()) {
      return FromGrpcStatus(status,
                            absl::StrCat("collision service at ", target, " (GetModelInfo)"));
    }
    pods->pod_model_hashes_.push_back(absl::StrCat(context.peer(), "=", info.model_hash()));
    peers.push_back(context.peer());
  }
  // A DNS target probed several times may have met one pod more than once.
  std::sort(peers.begin(), peers.end());
  peers.erase(std::unique(peers.begin(), peers.end()), peers.end());
  pods->balancer_ = std::make_shared<StreamBalancer>(peers);
  return pods;
}

struct RemoteCollisionChecker::Impl {
  std::shared_ptr<const CollisionPods> pods;
  std::shared_ptr<const model::RobotModel> robot;
  RemoteOptions options;
  std::unique_ptr<Stub> stub;
  std::string scene_hash;
  std::string checker_hash;
  v1::Scene scene_proto;
  v1::CheckContext check_context;  // model and scene hash, no scene
  // The model inline (options.model_package and the padding), made on the first pod that lacks
  // the model; empty until then.
  std::unique_ptr<v1::RobotPackage> model_proto;
  double padding_m = 0;
  // links mode: self-collision of the robot and its carried objects, in-process.
  std::unique_ptr<collision::FclCollisionChecker> self_checker;
  std::vector<bool> link_has_geometry;
  std::vector<std::unique_ptr<CheckStream>> streams;
  collision::TransportStats transport;
  uint64_t next_id = 1;
  // Scratch.
  std::vector<Eigen::Isometry3d> X_WL;

  CheckStream& stream(int k) {
    while (static_cast<int>(streams.size()) <= k) {
      streams.push_back(std::make_unique<CheckStream>(stub.get(), &pods->stream_balancer(),
                                                      options.call_timeout_ms));
    }
    return *streams[k];
  }

  // Whether `status` is a pod's NOT_FOUND for our model (not for the scene).
  bool ModelMissing(const absl::Status& status) const {
    return status.code() == absl::StatusCode::kNotFound &&
           absl::StrContains(status.message(),
                             absl::StrCat("model ", check_context.model_hash(), " not registered"));
  }

  // Makes `context` carry what the pod lacked (`status`, a NOT_FOUND): the model and the scene
  // when it lacks the model and we have its package, else the scene. False when there is nothing
  // more to send (the error stands).
  bool AddMissing(const absl::Status& status, v1::CheckContext* context) {
    if (ModelMissing(status)) {
      if (options.model_package == nullptr || context->has_model()) return false;
      if (model_proto == nullptr) {
        model_proto = std::make_unique<v1::RobotPackage>();
        RobotPackageToProto(*options.model_package, model_proto.get());
      }
      *context->mutable_model() = *model_proto;
      context->set_model_padding_m(padding_m);
      if (!context->has_scene()) *context->mutable_scene() = scene_proto;
      return true;
    }
    if (context->has_scene()) return false;
    *context->mutable_scene() = scene_proto;
    return true;
  }

  // A unary call with the pod-failure and missing-model/scene retries the header describes.
  template <class Request, class Response>
  absl::Status Unary(absl::string_view method,
                     grpc::Status (Stub::*call)(grpc::ClientContext*, const Request&, Response*),
                     Request* request, Response* response) {
    absl::Status last;
    for (int attempt = 1; attempt <= options.max_attempts; ++attempt) {
      grpc::ClientContext context;
      context.set_deadline(DeadlineIn(options.call_timeout_ms));
      ++transport.remote_calls;
      transport.bytes_sent += request->ByteSizeLong();
      const auto t0 = std::chrono::steady_clock::now();
      const grpc::Status status = ((*stub).*call)(&context, *request, response);
      if (options.observe_call) {
        options.observe_call(
            method, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
      }
      if (status.ok()) {
        transport.bytes_received += response->ByteSizeLong();
        return absl::OkStatus();
      }
      last = FromGrpcStatus(status, absl::StrCat("collision pod ", context.peer(), " ", method));
      if (status.error_code() == grpc::StatusCode::NOT_FOUND) {
        if (!AddMissing(last, request->mutable_context())) return last;
      } else if (!IsPodFailure(last)) {
        return last;
      } else {
        Backoff(attempt);
      }
      ++transport.retries;
    }
    return last;
  }

  // Sends requests[k] on stream k for every k, then collects the answers: the checks run on the
  // pods concurrently. A check whose pod failed or lacked the scene is repeated on its own.
  absl::Status StreamChecks(std::vector<v1::StreamCheckRequest>* requests,
                            std::vector<v1::StreamCheckResponse>* responses) {
    const int count = static_cast<int>(requests->size());
    responses->resize(count);
    std::vector<absl::Status> sent(count);
    const auto t0 = std::chrono::steady_clock::now();
    for (int k = 0; k < count; ++k) {
      (*requests)[k].set_id(next_id++);
      ++transport.remote_calls;
      transport.bytes_sent += (*requests)[k].ByteSizeLong();
      sent[k] = stream(k).Send((*requests)[k]);
    }
    for (int k = 0; k < count; ++k) {
      absl::Status status = sent[k];
      if (status.ok()) status = stream(k).Receive(&(*responses)[k]);
      if (status.ok()) {
        transport.bytes_received += (*responses)[k].ByteSizeLong();
        status = ResponseStatus((*responses)[k], absl::StrCat("collision pod ", stream(k).peer()));
      }
      for (int attempt = 2; !status.ok() && attempt <= options.max_attempts; ++attempt) {
        v1::CheckContext* request_context = MutableContext(&(*requests)[k]);
        if (status.code() == absl::StatusCode::kNotFound) {
          if (!AddMissing(status, request_context)) break;
        } else if (IsPodFailure(status)) {
          Backoff(attempt - 1);
        } else {
          break;
        }
        ++transport.retries;
        ++transport.remote_calls;
        transport.bytes_sent += (*requests)[k].ByteSizeLong();
        status = stream(k).Send((*requests)[k]);
        if (status.ok()) status = stream(k).Receive(&(*responses)[k]);
        if (status.ok()) {
          transport.bytes_received += (*responses)[k].ByteSizeLong();
          status =
              ResponseStatus((*responses)[k], absl::StrCat("collision pod ", stream(k).peer()));
        }
      }
      if (!status.ok()) return status;
      if (options.observe_call) {
        options.observe_call(
            "CheckStream",
            std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
      }
      if ((*responses)[k].id() != (*requests)[k].id()) {
        return absl::InternalError(absl::StrCat("collision stream answered message ",
                                                (*responses)[k].id(), " to message ",
                                                (*requests)[k].id()));
      }
    }
    return absl::OkStatus();
  }

  absl::Status StreamCheck(v1::StreamCheckRequest* request, v1::StreamCheckResponse* response) {
    std::vector<v1::StreamCheckRequest> requests(1);
    requests[0].Swap(request);
    std::vector<v1::StreamCheckResponse> responses;
    absl::Status status = StreamChecks(&requests, &responses);
    requests[0].Swap(request);
    if (status.ok()) response->Swap(&responses[0]);
    return status;
  }

  int SplitStreams() const {
    if (options.split_streams > 0) return options.split_streams;
    return std::max(1, pods->listed_addresses());
  }

  // Service_links: one link against the workspace (CheckLinkPose).
  absl::StatusOr<bool> LinkPoseFree(int link_index, const Eigen::Isometry3d& X) {
    v1::CheckLinkPoseRequest request;
    *request.mutable_context() = check_context;
    request.set_link_index(link_index);
    PoseToProto(X, request.mutable_pose());
    v1::CheckResponse response;
    if (absl::Status s = Unary("CheckLinkPose", &Stub::CheckLinkPose, &request, &response);
        !s.ok()) {
      return s;
    }
    return response.free();
  }

  // Service_arm: every link at its pose (CheckLinkPoses).
  absl::StatusOr<bool> LinkPosesFree(absl::Span<const Eigen::Isometry3d> poses) {
    v1::CheckLinkPosesRequest request;
    *request.mutable_context() = check_context;
    for (const Eigen::Isometry3d& X : poses) PoseToProto(X, request.add_poses());
    v1::CheckResponse response;
    if (absl::Status s = Unary("CheckLinkPoses", &Stub::CheckLinkPoses, &request, &response);
        !s.ok()) {
      return s;
    }
    return response.free();
  }

  // One configuration by the mode's own call.
  absl::StatusOr<bool> CheckOne(const double* q_data) {
    const Eigen::Map<const Eigen::VectorXd> q(q_data, robot->num_positions());
    switch (options.mode) {
      case RemoteMode::kAngles: {
        v1::CheckAnglesRequest request;
        *request.mutable_context() = check_context;
        request.mutable_positions()->Add(q.data(), q.data() + q.size());
        v1::CheckResponse response;
        if (absl::Status s = Unary("CheckAngles", &Stub::CheckAngles, &request, &response);
            !s.ok()) {
          return s;
        }
        return response.free();
      }
      case RemoteMode::kArm: {
        robot->CalcLinkPoses(q, &X_WL);
        return LinkPosesFree(X_WL);
      }
      case RemoteMode::kLinks: {
        absl::StatusOr<bool> self_free = self_checker->IsConfigurationFree(q);
        if (!self_free.ok() || !*self_free) return self_free;
        robot->CalcLinkPoses(q, &X_WL);
        for (int i = 0; i < robot->num_links(); ++i) {
          if (!link_has_geometry[i]) continue;
          absl::StatusOr<bool> free = LinkPoseFree(i, X_WL[i]);
          if (!free.ok() || !*free) return free;
        }
        return true;
      }
      case RemoteMode::kBatch: {
        v1::StreamCheckRequest request;
        *request.mutable_angles()->mutable_context() = check_context;
        request.mutable_angles()->mutable_positions()->Add(q.data(), q.data() + q.size());
        v1::StreamCheckResponse response;
        if (absl::Status s = StreamCheck(&request, &response); !s.ok()) return s;
        return response.check().free();
      }
    }
    return absl::InternalError("unknown remote mode");
  }

  // The batch as CheckBatch messages of `mode`, one per stream it is split across: contiguous
  // parts, part k from column (*begin)[k] to (*begin)[k + 1]. Small batches stay whole.
  std::vector<v1::StreamCheckRequest> SplitBatch(
      const collision::CollisionChecker::BatchRef& q_batch, v1::CheckBatchRequest::Mode mode,
      std::vector<int>* begin) const {
    const int n = robot->num_positions();
    const int cols = static_cast<int>(q_batch.cols());
    int chunks = cols >= options.min_split_configurations ? SplitStreams() : 1;
    chunks = std::max(1, std::min(chunks, cols));
    std::vector<v1::StreamCheckRequest> requests(chunks);
    begin->resize(chunks + 1);
    for (int k = 0; k <= chunks; ++k) (*begin)[k] = static_cast<int>((int64_t{cols} * k) / chunks);
    for (int k = 0; k < chunks; ++k) {
      v1::CheckBatchRequest* batch = requests[k].mutable_batch();
      *batch->mutable_context() = check_context;
      batch->set_mode(mode);
      batch->set_num_joints(n);
      batch->mutable_positions()->Reserve(((*begin)[k + 1] - (*begin)[k]) * n);
      for (int c = (*begin)[k]; c < (*begin)[k + 1]; ++c) {
        batch->mutable_positions()->Add(q_batch.col(c).data(), q_batch.col(c).data() + n);
      }
    }
    return requests;
  }

  // batch mode: first free column in order (with its motion from q_from when given), split
  // across streams when large. *configurations: what a sequential check would have examined;
  // what later chunks examined beyond the answer is speculative.
  absl::StatusOr<int> BatchFirstFree(const collision::CollisionChecker::BatchRef& q_batch,
                                     const Eigen::VectorXd* q_from, double max_step,
                                     std::vector<int>* blocked_motion, uint64_t* configurations) {
    const int n = robot->num_positions();
    std::vector<int> begin;
    std::vector<v1::StreamCheckRequest> requests =
        SplitBatch(q_batch, v1::CheckBatchRequest::MODE_FIRST_FREE, &begin);
    const int chunks = static_cast<int>(requests.size());
    for (int k = 0; k < chunks; ++k) {
      v1::CheckBatchRequest* batch = requests[k].mutable_batch();
      if (q_from != nullptr) {
        batch->mutable_motion_from()->Add(q_from->data(), q_from->data() + n);
        batch->set_motion_max_step(max_step);
      }
    }
    std::vector<v1::StreamCheckResponse> responses;
    if (absl::Status s = StreamChecks(&requests, &responses); !s.ok()) return s;
    int answer = -1;
    for (int k = 0; k < chunks; ++k) {
      const v1::CheckBatchResponse& r = responses[k].batch();
      if (answer < 0) {
        *configurations += r.configurations_checked();
        if (blocked_motion != nullptr) {
          for (int b : r.blocked_motion()) blocked_motion->push_back(begin[k] + b);
        }
        if (r.first_free() >= 0) answer = begin[k] + r.first_free();
      } else {
        transport.speculative_configurations += r.configurations_checked();
      }
    }
    return answer;
  }
};

absl::StatusOr<std::unique_ptr<RemoteCollisionChecker>> MakeRemoteChecker(
    std::shared_ptr<const CollisionPods> pods, std::shared_ptr<const model::RobotModel> robot,
    const scene::Scene& scene, const collision::FclOptions& fcl, const RemoteOptions& options) {
  if (pods == nullptr || robot == nullptr) {
    return absl::InvalidArgumentError("remote checker needs pods and a robot");
  }
  if (!fcl.acm.has_value()) {
    return absl::InvalidArgumentError(
        "remote checker needs the planner's allowed-collision matrix (FclOptions.acm)");
  }
  if (options.call_timeout_ms <= 0 || options.max_attempts <= 0 || options.split_streams < 0 ||
      options.min_split_configurations < 1 || options.chunk_configurations < 1) {
    return absl::InvalidArgumentError(absl::StrCat(
        "remote checker options out of range: call_timeout_ms ", options.call_timeout_ms,
        ", max_attempts ", options.max_attempts, ", split_streams ", options.split_streams,
        ", min_split_configurations ", options.min_split_configurations));
  }
  const std::string model_hash = collision::CollisionModelHash(*robot, fcl.padding_m, *fcl.acm);
  if (model_hash != pods->model_hash()) {
    return absl::FailedPreconditionError(
        absl::StrCat("the planner's collision model hash ", model_hash,
                     " differs from the one the pods were checked against, ", pods->model_hash()));
  }
  auto impl = std::make_unique<RemoteCollisionChecker::Impl>();
  impl->pods = pods;
  impl->robot = robot;
  impl->options = options;
  impl->stub = v1::CollisionService::NewStub(pods->channel());
  impl->scene_hash = scene::SceneHash(scene);
  impl->checker_hash = collision::CheckerHash(model_hash, impl->scene_hash);
  SceneToProto(scene, &impl->scene_proto);
  impl->check_context.set_model_hash(model_hash);
  impl->check_context.set_scene_hash(impl->scene_hash);
  impl->padding_m = fcl.padding_m;
  if (options.mode == RemoteMode::kLinks) {
    scene::Scene carried;
    carried.attached = scene.attached;
    absl::StatusOr<std::unique_ptr<collision::FclCollisionChecker>> self =
        collision::FclCollisionChecker::Create(*robot, carried, fcl);
    if (!self.ok()) return self.status();
    impl->self_checker = *std::move(self);
    impl->link_has_geometry.assign(robot->num_links(), false);
    for (int i = 0; i < robot->num_links(); ++i) {
      impl->link_has_geometry[i] = !robot->link(i).collision.empty();
    }
    for (const scene::AttachedObject& a : scene.attached) {
      const int link = robot->FindLink(a.link);
      if (link >= 0) impl->link_has_geometry[link] = true;
    }
  }
  return std::unique_ptr<RemoteCollisionChecker>(new RemoteCollisionChecker(std::move(impl)));
}

RemoteCollisionChecker::RemoteCollisionChecker(std::unique_ptr<Impl> impl)
    : CollisionChecker(impl->robot.get()), impl_(std::move(impl)) {}
RemoteCollisionChecker::~RemoteCollisionChecker() = default;

std::string RemoteCollisionChecker::checker_hash() const { return impl_->checker_hash; }
collision::TransportStats RemoteCollisionChecker::transport_stats() const {
  return impl_->transport;
}

std::vector<std::string> RemoteCollisionChecker::stream_peers() const {
  std::vector<std::string> peers;
  for (const auto& stream : impl_->streams) peers.push_back(stream->peer());
  return peers;
}

int RemoteCollisionChecker::preferred_batch_size() const {
  // Each call is a round trip: a whole expansion step per call in batch mode. The other modes
  // make one call per configuration whatever the chunk, so a small chunk saves ordering work.
  return impl_->options.mode == RemoteMode::kBatch ? impl_->options.chunk_configurations : 16;
}

bool RemoteCollisionChecker::answers_expansion_step_whole() const {
  return impl_->options.mode == RemoteMode::kBatch;
}

absl::StatusOr<bool> RemoteCollisionChecker::DoIsLinkPoseFree(int link_index,
                                                              const Eigen::Isometry3d& X_WL) {
  return impl_->LinkPoseFree(link_index, X_WL);
}

absl::StatusOr<bool> RemoteCollisionChecker::DoAreLinkPosesFree(
    absl::Span<const Eigen::Isometry3d> X_WL) {
  return impl_->LinkPosesFree(X_WL);
}

absl::StatusOr<bool> RemoteCollisionChecker::DoIsConfigurationFree(const ConfigurationRef& q) {
  return impl_->CheckOne(q.data());
}

absl::Status RemoteCollisionChecker::DoAreConfigurationsFree(const BatchRef& q_batch,
                                                             std::vector<bool>* free) {
  if (impl_->options.mode != RemoteMode::kBatch) {
    return CollisionChecker::DoAreConfigurationsFree(q_batch, free);
  }
  // Every verdict is needed, so a split checks nothing speculatively.
  std::vector<int> begin;
  std::vector<v1::StreamCheckRequest> requests =
      impl_->SplitBatch(q_batch, v1::CheckBatchRequest::MODE_ALL, &begin);
  const int chunks = static_cast<int>(requests.size());
  std::vector<v1::StreamCheckResponse> responses;
  if (absl::Status s = impl_->StreamChecks(&requests, &responses); !s.ok()) return s;
  for (int k = 0; k < chunks; ++k) {
    const v1::CheckBatchResponse& r = responses[k].batch();
    if (r.free_size() != begin[k + 1] - begin[k]) {
      return absl::InternalError(absl::StrCat("collision pod answered ", r.free_size(),
                                              " verdicts for ", begin[k + 1] - begin[k],
                                              " configurations"));
    }
    for (int c = begin[k]; c < begin[k + 1]; ++c) (*free)[c] = r.free(c - begin[k]);
  }
  return absl::OkStatus();
}

absl::StatusOr<int> RemoteCollisionChecker::DoFirstFreeConfiguration(const BatchRef& q_batch) {
  if (impl_->options.mode != RemoteMode::kBatch) {
    return CollisionChecker::DoFirstFreeConfiguration(q_batch);
  }
  uint64_t configurations = 0;  // the base counts the columns up to the answer
  return impl_->BatchFirstFree(q_batch, nullptr, 0, nullptr, &configurations);
}

absl::StatusOr<int> RemoteCollisionChecker::DoFirstFreeConfigurationWithMotion(
    const Eigen::VectorXd& q_from, const BatchRef& q_batch, double max_step,
    std::vector<int>* blocked_motion, uint64_t* configurations) {
  return impl_->BatchFirstFree(q_batch, &q_from, max_step, blocked_motion, configurations);
}

absl::StatusOr<int> RemoteCollisionChecker::DoFirstCollidingMotionSample(const Eigen::VectorXd& q0,
                                                                         const Eigen::VectorXd& q1,
                                                                         double max_step,
                                                                         int steps) {
  if (impl_->options.mode != RemoteMode::kBatch) {
    return CollisionChecker::DoFirstCollidingMotionSample(q0, q1, max_step, steps);
  }
  v1::StreamCheckRequest request;
  v1::CheckMotionRequest* motion = request.mutable_motion();
  *motion->mutable_context() = impl_->check_context;
  JointsToProto(q0, motion->mutable_from());
  JointsToProto(q1, motion->mutable_to());
  motion->set_max_step(max_step);
  v1::StreamCheckResponse response;
  if (absl::Status s = impl_->StreamCheck(&request, &response); !s.ok()) return s;
  if (response.check().free()) return 0;
  // The pod stops at the sample in collision, so the samples it checked end there.
  const uint64_t checked = response.check().configurations_checked();
  if (checked < 1 || checked > static_cast<uint64_t>(steps)) {
    return absl::InternalError(absl::StrCat("collision pod found a motion of ", steps,
                                            " samples blocked after checking ", checked));
  }
  return static_cast<int>(checked);
}

absl::StatusOr<collision::Contact> RemoteCollisionChecker::DoFindContact(
    const ConfigurationRef& q) {
  v1::CheckAnglesRequest request;
  *request.mutable_context() = impl_->check_context;
  request.mutable_positions()->Add(q.data(), q.data() + q.size());
  v1::FindContactResponse response;
  if (absl::Status s = impl_->Unary("FindContact", &Stub::FindContact, &request, &response);
      !s.ok()) {
    return s;
  }
  if (!response.in_contact()) return collision::Contact{};
  return collision::Contact{response.a(), response.b()};
}

}  // namespace vrc::rpc
