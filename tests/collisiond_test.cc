// collisiond as a real process on loopback, driven over gRPC the way a planner, a Kubernetes
// probe and grpcurl drive it: health, reflection, model info, scene registration and every check
// (verdicts compared with an in-process FclCollisionChecker on the same robot and scene), each
// refusal with its status and message, deadlines, the check stream, the metrics page, and the
// graceful stop on SIGTERM.
#include <arpa/inet.h>
#include <fcntl.h>
#include <gmock/gmock.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>
#include <algorithm>

#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "google/protobuf/descriptor.pb.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "grpc/reflection/v1alpha/reflection.grpc.pb.h"
#include "internal/collision/allowed_collision_matrix.h"
#include "internal/collision/fcl_checker.h"
#include "internal/common/rng.h"
#include "internal/metrics/http_get.h"
#include "internal/model/robot_model.h"
#include "internal/rpc/convert.h"
#include "internal/scene/scenario.h"
#include "internal/scene/scene.h"
#include "internal/testing/service_process.h"
#include "vrc/v1/collision.grpc.pb.h"

namespace vrc {
namespace {

using ::testing::AllOf;
using ::testing::Contains;
using ::testing::HasSubstr;
using Clock = std::chrono::steady_clock;

constexpr int kMaxBatch = 20000;

std::string Collisiond() { return std::string(VRC_BINARY_DIR) + "/bin/collisiond"; }
std::string ScenarioPath() {
  return std::string(VRC_BINARY_DIR) + "/share/vrc/scenarios/pick-place.yaml";
}

// A collisiond child process (its "listening on" and "metrics on" lines awaited); nullptr, with
// the failure recorded, when it does not start.
std::unique_ptr<testing::ServiceProcess> StartPod(std::vector<std::string> args) {
  absl::StatusOr<std::unique_ptr<testing::ServiceProcess>> pod =
      testing::ServiceProcess::Start(Collisiond(), std::move(args));
  if (!pod.ok()) {
    ADD_FAILURE() << pod.status();
    return nullptr;
  }
  return *std::move(pod);
}

int MetricsPort(const testing::ServiceProcess& pod) {
  const std::string& address = pod.metrics_address();
  int port = 0;
  EXPECT_TRUE(absl::SimpleAtoi(address.substr(address.rfind(':') + 1), &port)) << address;
  return port;
}

// The pod's exit code, or -1 when it did not exit within timeout_s (or a signal ended it).
int WaitExit(testing::ServiceProcess& pod, double timeout_s) {
  const absl::StatusOr<int> code = pod.Wait(timeout_s);
  return code.ok() && *code >= 0 ? *code : -1;
}

std::string HttpGet(int port, const std::string& path) {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<uint16_t>(port));
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  std::string response;
  if (connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) == 0) {
    const std::string request = "GET " + path + " HTTP/1.0\r\nHost: localhost\r\n\r\n";
    if (write(fd, request.data(), request.size()) == static_cast<ssize_t>(request.size())) {
      char buffer[8192];
      ssize_t n;
      while ((n = read(fd, buffer, sizeof(buffer))) > 0) response.append(buffer, n);
    }
  }
  close(fd);
  return response;
}

// The value of one sample line ("name{labels} value") of a metrics page; -1 when absent.
double MetricValue(const std::string& page, const std::string& sample) {
  const std::string key = sample + " ";
  size_t at = 0;
  while ((at = page.find(key, at)) != std::string::npos) {
    if (at == 0 || page[at - 1] == '\n') {
      const size_t start = at + key.size();
      double value = -1;
      if (absl::SimpleAtod(page.substr(start, page.find('\n', start) - start), &value)) {
        return value;
      }
    }
    at += key.size();
  }
  return -1;
}

std::unique_ptr<grpc::ClientContext> Context(double timeout_s = 30) {
  auto context = std::make_unique<grpc::ClientContext>();
  context->set_deadline(std::chrono::system_clock::now() +
                        std::chrono::microseconds(static_cast<int64_t>(timeout_s * 1e6)));
  return context;
}

class CollisiondTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    absl::StatusOr<scene::Scenario> scenario = scene::LoadScenarioFile(ScenarioPath());
    ASSERT_TRUE(scenario.ok()) << scenario.status();
    scenario_ = new scene::Scenario(*std::move(scenario));
    model::LoadOptions load;
    load.tip_link = scenario_->tip_link;
    load.X_TipE = scenario_->X_TipE;
    absl::StatusOr<model::RobotModel> robot =
        model::RobotModel::LoadUrdfFile(scenario_->robot_urdf, load);
    ASSERT_TRUE(robot.ok()) << robot.status();
    robot_ = new model::RobotModel(*std::move(robot));
    collision::FclOptions fcl;
    fcl.acm = collision::ComputeAllowedCollisionMatrix(*robot_);
    auto local = collision::FclCollisionChecker::Create(*robot_, scenario_->scene, fcl);
    ASSERT_TRUE(local.ok()) << local.status();
    local_ = local->release();
    model_hash_ = new std::string(local_->collision_model_hash());
    scene_hash_ = new std::string(scene::SceneHash(scenario_->scene));

    pod_ = StartPod({"--plaintext", "--listen", "127.0.0.1:0", "--metrics-listen", "127.0.0.1:0",
                     "--threads", "2", "--max-batch", std::to_string(kMaxBatch)})
               .release();
    ASSERT_NE(pod_, nullptr);
    channel_ = new std::shared_ptr<grpc::Channel>(
        grpc::CreateChannel(pod_->address(), grpc::InsecureChannelCredentials()));
    stub_ = v1::CollisionService::NewStub(*channel_).release();
  }
  static void TearDownTestSuite() {
    delete stub_;
    delete channel_;
    delete pod_;
    delete local_;
    delete robot_;
    delete scenario_;
    delete model_hash_;
    delete scene_hash_;
  }

  // Registers the pick-place scene (idempotent).
  static void RegisterPickPlace() {
    v1::RegisterSceneRequest request;
    rpc::SceneToProto(scenario_->scene, request.mutable_scene());
    v1::RegisterSceneResponse response;
    const grpc::Status s = stub_->RegisterScene(Context().get(), request, &response);
    ASSERT_TRUE(s.ok()) << s.error_message();
    ASSERT_EQ(response.scene_hash(), *scene_hash_);
  }

  static void SetContext(v1::CheckContext* c, const std::string& scene_hash = "") {
    c->set_model_hash(*model_hash_);
    c->set_scene_hash(scene_hash.empty() ? *scene_hash_ : scene_hash);
  }

  static v1::CheckAnglesRequest Angles(const Eigen::VectorXd& q) {
    v1::CheckAnglesRequest request;
    SetContext(request.mutable_context());
    rpc::JointsToProto(q, request.mutable_positions());
    return request;
  }

  // Configurations around A and B: a mix of free and colliding ones.
  static Eigen::MatrixXd Samples(int count, uint64_t seed, double spread = 0.6) {
    Rng rng(seed);
    const int n = robot_->num_positions();
    Eigen::MatrixXd q(n, count);
    for (int c = 0; c < count; ++c) {
      const Eigen::VectorXd& base = (c % 2 == 0) ? scenario_->q_start : scenario_->q_goal;
      for (int j = 0; j < n; ++j) q(j, c) = base[j] + rng.Uniform(-spread, spread);
    }
    return q;
  }

  static std::string Metrics() { return HttpGet(MetricsPort(*pod_), "/metrics"); }

  static inline scene::Scenario* scenario_ = nullptr;
  static inline model::RobotModel* robot_ = nullptr;
  static inline collision::FclCollisionChecker* local_ = nullptr;
  static inline std::string* model_hash_ = nullptr;
  static inline std::string* scene_hash_ = nullptr;
  static inline testing::ServiceProcess* pod_ = nullptr;
  static inline std::shared_ptr<grpc::Channel>* channel_ = nullptr;
  static inline v1::CollisionService::Stub* stub_ = nullptr;
};

TEST_F(CollisiondTest, HealthReportsServingOverallAndForTheService) {
  auto health = grpc::health::v1::Health::NewStub(*channel_);
  for (const char* service : {"", "vrc.v1.CollisionService"}) {
    grpc::health::v1::HealthCheckRequest request;
    request.set_service(service);
    grpc::health::v1::HealthCheckResponse response;
    const grpc::Status s = health->Check(Context().get(), request, &response);
    ASSERT_TRUE(s.ok()) << service << ": " << s.error_message();
    EXPECT_EQ(response.status(), grpc::health::v1::HealthCheckResponse::SERVING) << service;
  }
  grpc::health::v1::HealthCheckRequest unknown;
  unknown.set_service("vrc.v1.NoSuchService");
  grpc::health::v1::HealthCheckResponse response;
  const grpc::Status s = health->Check(Context().get(), unknown, &response);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_EQ(s.error_message(), "unknown service 'vrc.v1.NoSuchService'");

  // Watch sends the current status first (SERVICE_UNKNOWN for a service it does not know).
  for (const auto& [service, status] :
       {std::pair{"vrc.v1.CollisionService", grpc::health::v1::HealthCheckResponse::SERVING},
        std::pair{"vrc.v1.NoSuchService",
                  grpc::health::v1::HealthCheckResponse::SERVICE_UNKNOWN}}) {
    grpc::health::v1::HealthCheckRequest request;
    request.set_service(service);
    grpc::ClientContext context;
    auto watch = health->Watch(&context, request);
    ASSERT_TRUE(watch->Read(&response)) << service;
    EXPECT_EQ(response.status(), status) << service;
    context.TryCancel();
    watch->Finish();
  }
}

TEST_F(CollisiondTest, ReflectionListsTheServiceAndServesItsFile) {
  namespace refl = grpc::reflection::v1alpha;
  auto reflection = refl::ServerReflection::NewStub(*channel_);
  auto context = Context();
  auto stream = reflection->ServerReflectionInfo(context.get());
  refl::ServerReflectionRequest list;
  list.set_list_services("");
  ASSERT_TRUE(stream->Write(list));
  refl::ServerReflectionResponse response;
  ASSERT_TRUE(stream->Read(&response));
  ASSERT_TRUE(response.has_list_services_response()) << response.DebugString();
  std::vector<std::string> names;
  for (const auto& s : response.list_services_response().service()) names.push_back(s.name());
  EXPECT_THAT(names, Contains("vrc.v1.CollisionService"));
  EXPECT_THAT(names, Contains("grpc.health.v1.Health"));

  refl::ServerReflectionRequest symbol;
  symbol.set_file_containing_symbol("vrc.v1.CollisionService");
  ASSERT_TRUE(stream->Write(symbol));
  ASSERT_TRUE(stream->Read(&response));
  ASSERT_TRUE(response.has_file_descriptor_response()) << response.DebugString();
  bool found = false;
  for (const std::string& bytes : response.file_descriptor_response().file_descriptor_proto()) {
    google::protobuf::FileDescriptorProto file;
    ASSERT_TRUE(file.ParseFromString(bytes));
    if (file.name() != "vrc/v1/collision.proto") continue;
    found = true;
    ASSERT_EQ(file.service_size(), 1);
    std::vector<std::string> methods;
    for (const auto& m : file.service(0).method()) methods.push_back(m.name());
    EXPECT_THAT(methods, AllOf(Contains("CheckAngles"), Contains("CheckBatch"),
                               Contains("CheckStream"), Contains("GetModelInfo")));
  }
  EXPECT_TRUE(found) << "vrc/v1/collision.proto not among the returned files";

  refl::ServerReflectionRequest missing;
  missing.set_file_containing_symbol("vrc.v1.NoSuchThing");
  ASSERT_TRUE(stream->Write(missing));
  ASSERT_TRUE(stream->Read(&response));
  EXPECT_EQ(response.error_response().error_code(), static_cast<int>(grpc::StatusCode::NOT_FOUND));
  stream->WritesDone();
  EXPECT_TRUE(stream->Finish().ok());
}

TEST_F(CollisiondTest, ModelInfoDescribesTheBundledRobotWithTheInProcessHash) {
  v1::ModelInfo info;
  ASSERT_TRUE(stub_->GetModelInfo(Context().get(), {}, &info).ok());
  EXPECT_EQ(info.robot_name(), robot_->name());
  EXPECT_EQ(info.model_hash(), *model_hash_);
  ASSERT_EQ(info.joints_size(), robot_->num_positions());
  for (int j = 0; j < info.joints_size(); ++j) {
    EXPECT_EQ(info.joints(j).name(), robot_->joint_names()[j]);
    EXPECT_EQ(info.joints(j).lower(), robot_->limits()[j].lower);
    EXPECT_EQ(info.joints(j).upper(), robot_->limits()[j].upper);
    EXPECT_EQ(info.joints(j).max_velocity(), robot_->limits()[j].max_velocity);
  }
  ASSERT_EQ(info.links_size(), robot_->num_links());
  for (int i = 0; i < info.links_size(); ++i) EXPECT_EQ(info.links(i), robot_->link(i).name);
  EXPECT_EQ(info.padding_m(), 0.0);
  EXPECT_EQ(info.max_batch_configurations(), static_cast<uint32_t>(kMaxBatch));
  EXPECT_GT(info.triangles(), 1000u);
}

TEST_F(CollisiondTest, VerdictsEqualTheInProcessChecker) {
  RegisterPickPlace();
  v1::RegisterSceneRequest again;
  rpc::SceneToProto(scenario_->scene, again.mutable_scene());
  v1::RegisterSceneResponse registered;
  ASSERT_TRUE(stub_->RegisterScene(Context().get(), again, &registered).ok());
  EXPECT_TRUE(registered.already_cached());

  const Eigen::MatrixXd q = Samples(60, 3);
  const std::vector<bool> expected = *local_->AreConfigurationsFree(q);
  int free = 0;
  for (Eigen::Index c = 0; c < q.cols(); ++c) {
    v1::CheckResponse response;
    const grpc::Status s = stub_->CheckAngles(Context().get(), Angles(q.col(c)), &response);
    ASSERT_TRUE(s.ok()) << s.error_message();
    EXPECT_EQ(response.free(), expected[c]) << "configuration " << c;
    EXPECT_EQ(response.configurations_checked(), 1u);
    free += response.free() ? 1 : 0;
  }
  EXPECT_GT(free, 5);  // both verdicts are exercised
  EXPECT_LT(free, 55);

  // Service_arm: the link poses of the same configurations.
  std::vector<Eigen::Isometry3d> X_WL;
  for (Eigen::Index c = 0; c < 10; ++c) {
    robot_->CalcLinkPoses(q.col(c), &X_WL);
    v1::CheckLinkPosesRequest request;
    SetContext(request.mutable_context());
    for (const Eigen::Isometry3d& X : X_WL) rpc::PoseToProto(X, request.add_poses());
    v1::CheckResponse response;
    ASSERT_TRUE(stub_->CheckLinkPoses(Context().get(), request, &response).ok());
    EXPECT_EQ(response.free(), expected[c]) << "configuration " << c;
    EXPECT_EQ(response.configurations_checked(), 1u);
    // Service_links: each link alone against the workspace.
    for (int link = 0; link < robot_->num_links(); ++link) {
      v1::CheckLinkPoseRequest one;
      SetContext(one.mutable_context());
      one.set_link_index(link);
      rpc::PoseToProto(X_WL[link], one.mutable_pose());
      v1::CheckResponse link_response;
      ASSERT_TRUE(stub_->CheckLinkPose(Context().get(), one, &link_response).ok());
      EXPECT_EQ(link_response.free(), *local_->IsLinkPoseFree(link, X_WL[link]))
          << "configuration " << c << " link " << link;
      EXPECT_EQ(link_response.configurations_checked(), 0u);
    }
  }

  // Batches: one verdict each; the first free; the first free with a free motion from A.
  v1::CheckBatchRequest batch;
  SetContext(batch.mutable_context());
  batch.set_mode(v1::CheckBatchRequest::MODE_ALL);
  batch.set_num_joints(robot_->num_positions());
  rpc::BatchToProto(q, batch.mutable_positions());
  v1::CheckBatchResponse all;
  ASSERT_TRUE(stub_->CheckBatch(Context().get(), batch, &all).ok());
  ASSERT_EQ(all.free_size(), q.cols());
  for (Eigen::Index c = 0; c < q.cols(); ++c) EXPECT_EQ(all.free(c), expected[c]) << c;
  EXPECT_EQ(all.configurations_checked(), static_cast<uint64_t>(q.cols()));

  uint64_t before = local_->stats().configurations;
  const int first = *local_->FirstFreeConfiguration(q);
  const uint64_t first_count = local_->stats().configurations - before;
  batch.set_mode(v1::CheckBatchRequest::MODE_FIRST_FREE);
  v1::CheckBatchResponse first_response;
  ASSERT_TRUE(stub_->CheckBatch(Context().get(), batch, &first_response).ok());
  EXPECT_EQ(first_response.first_free(), first);
  EXPECT_EQ(all.first_free(), first);  // MODE_ALL reports it too
  EXPECT_EQ(first_response.configurations_checked(), first_count);

  // Columns far from A (around B first), so that the motion from A is often blocked.
  Eigen::MatrixXd far(q.rows(), q.cols() / 2);
  for (Eigen::Index c = 0; c < far.cols(); ++c) far.col(c) = q.col(2 * c + 1);
  before = local_->stats().configurations;
  std::vector<int> blocked;
  const int with_motion =
      *local_->FirstFreeConfigurationWithMotion(scenario_->q_start, far, 0.05, &blocked);
  const uint64_t motion_count = local_->stats().configurations - before;
  // At least one free column's motion is blocked, so the search goes on after it.
  ASSERT_NE(with_motion, *local_->FirstFreeConfiguration(far));
  batch.clear_positions();
  rpc::BatchToProto(far, batch.mutable_positions());
  rpc::JointsToProto(scenario_->q_start, batch.mutable_motion_from());
  batch.set_motion_max_step(0.05);
  v1::CheckBatchResponse motion_response;
  ASSERT_TRUE(stub_->CheckBatch(Context().get(), batch, &motion_response).ok());
  EXPECT_EQ(motion_response.first_free(), with_motion);
  EXPECT_EQ(motion_response.configurations_checked(), motion_count);
  EXPECT_EQ(std::vector<int>(motion_response.blocked_motion().begin(),
                             motion_response.blocked_motion().end()),
            blocked);
  EXPECT_FALSE(blocked.empty());

  // A motion A -> B (the wall is in between) and a short free one from A.
  for (const auto& [to, step] :
       {std::pair{scenario_->q_goal, 0.01},
        std::pair{Eigen::VectorXd(scenario_->q_start.array() + 0.02), 0.005}}) {
    before = local_->stats().configurations;
    const bool motion_free = *local_->IsMotionFree(scenario_->q_start, to, step);
    const uint64_t count = local_->stats().configurations - before;
    v1::CheckMotionRequest motion;
    SetContext(motion.mutable_context());
    rpc::JointsToProto(scenario_->q_start, motion.mutable_from());
    rpc::JointsToProto(to, motion.mutable_to());
    motion.set_max_step(step);
    v1::CheckResponse response;
    ASSERT_TRUE(stub_->CheckMotion(Context().get(), motion, &response).ok());
    EXPECT_EQ(response.free(), motion_free);
    EXPECT_EQ(response.configurations_checked(), count);
  }

  // FindContact names the same pair as the in-process checker.
  for (Eigen::Index c = 0; c < q.cols(); ++c) {
    if (expected[c]) continue;
    const collision::Contact contact = *local_->FindContact(q.col(c));
    v1::FindContactResponse response;
    ASSERT_TRUE(stub_->FindContact(Context().get(), Angles(q.col(c)), &response).ok());
    EXPECT_TRUE(response.in_contact());
    EXPECT_EQ(response.a(), contact.a);
    EXPECT_EQ(response.b(), contact.b);
    break;
  }
}

TEST_F(CollisiondTest, UnknownSceneIsNotFoundAndAnInlineSceneRetrySucceeds) {
  // A scene no one registered: pick-place plus a ball in front of the robot.
  scene::Scene extra = scenario_->scene;
  extra.objects.push_back(scene::Object{
      "ball", geometry::Geometry{geometry::Sphere{0.2},
                                 geometry::PoseFromXyzRpy({0.0, 0.45, 0.45}, {0, 0, 0})}});
  const std::string extra_hash = scene::SceneHash(extra);
  const Eigen::MatrixXd q = Samples(30, 11);

  v1::CheckAnglesRequest request = Angles(q.col(0));
  request.mutable_context()->set_scene_hash(extra_hash);
  v1::CheckResponse response;
  grpc::Status s = stub_->CheckAngles(Context().get(), request, &response);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_EQ(s.error_message(), absl::StrCat("scene ", extra_hash, " not registered"));

  // The inline scene must hash to scene_hash.
  rpc::SceneToProto(scenario_->scene, request.mutable_context()->mutable_scene());
  s = stub_->CheckAngles(Context().get(), request, &response);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(s.error_message(), HasSubstr(absl::StrCat("context.scene hashes to ", *scene_hash_,
                                                        ", not context.scene_hash ", extra_hash)));

  // The retry with the right scene inline is answered (and caches it), as are later calls
  // that name the hash alone.
  rpc::SceneToProto(extra, request.mutable_context()->mutable_scene());
  collision::FclOptions fcl;
  fcl.acm = local_->acm();
  auto local_extra = *collision::FclCollisionChecker::Create(*robot_, extra, fcl);
  const std::vector<bool> expected = *local_extra->AreConfigurationsFree(q);
  const std::vector<bool> without_ball = *local_->AreConfigurationsFree(q);
  EXPECT_NE(expected, without_ball) << "the ball changes no verdict; move it";
  s = stub_->CheckAngles(Context().get(), request, &response);
  ASSERT_TRUE(s.ok()) << s.error_message();
  EXPECT_EQ(response.free(), expected[0]);
  for (Eigen::Index c = 1; c < q.cols(); ++c) {
    v1::CheckAnglesRequest by_hash = Angles(q.col(c));
    by_hash.mutable_context()->set_scene_hash(extra_hash);
    s = stub_->CheckAngles(Context().get(), by_hash, &response);
    ASSERT_TRUE(s.ok()) << s.error_message();
    EXPECT_EQ(response.free(), expected[c]) << c;
  }
}

TEST_F(CollisiondTest, ConcurrentRetriesWithANewSceneShareOneBuild) {
  scene::Scene extra = scenario_->scene;
  extra.objects.push_back(scene::Object{
      "crate", geometry::Geometry{geometry::Box{Eigen::Vector3d(0.3, 0.2, 0.1)},
                                  geometry::PoseFromXyzRpy({-0.4, 0.3, 0.05}, {0, 0, 0.3})}});
  // A 120,000-triangle terrain far below the cell: its BVH takes long enough to build that the
  // concurrent calls below all arrive while the first one is still building.
  auto terrain = std::make_shared<geometry::TriangleMesh>();
  constexpr int kGrid = 245;
  for (int i = 0; i <= kGrid; ++i) {
    for (int j = 0; j <= kGrid; ++j) {
      terrain->vertices.emplace_back(0.01 * i, 0.01 * j, 0.001 * ((i * 7 + j * 13) % 11));
    }
  }
  for (int i = 0; i < kGrid; ++i) {
    for (int j = 0; j < kGrid; ++j) {
      const int a = i * (kGrid + 1) + j, b = a + 1, c = a + kGrid + 1, d = c + 1;
      terrain->triangles.emplace_back(a, c, b);
      terrain->triangles.emplace_back(b, c, d);
    }
  }
  extra.objects.push_back(scene::Object{
      "terrain", geometry::Geometry{geometry::Mesh{"terrain", terrain},
                                    geometry::PoseFromXyzRpy({-1.2, -1.2, -5}, {0, 0, 0})}});
  const std::string builds = "vrc_collisiond_scene_builds_total";
  const std::string misses = "vrc_collisiond_scene_cache_misses_total";
  const std::string before = Metrics();
  constexpr int kCalls = 4;
  std::vector<grpc::Status> statuses(kCalls);
  std::vector<std::thread> calls;
  for (int i = 0; i < kCalls; ++i) {
    calls.emplace_back([&, i] {
      v1::CheckAnglesRequest request = Angles(scenario_->q_start);
      request.mutable_context()->set_scene_hash(scene::SceneHash(extra));
      rpc::SceneToProto(extra, request.mutable_context()->mutable_scene());
      v1::CheckResponse response;
      statuses[i] = stub_->CheckAngles(Context().get(), request, &response);
    });
  }
  for (std::thread& t : calls) t.join();
  for (const grpc::Status& s : statuses) EXPECT_TRUE(s.ok()) << s.error_message();
  const std::string after = Metrics();
  EXPECT_EQ(MetricValue(after, builds) - MetricValue(before, builds), 1);
  // At least two calls found the scene missing at the same time (the pod's two workers; later
  // calls may find it cached), and still only one build ran.
  EXPECT_GE(MetricValue(after, misses) - MetricValue(before, misses), 2);
}

// A model hash the pod does not hold is a model it may be sent (as a scene it lacks), not an error
// of the client's: NOT_FOUND, which the remote checker answers with the model inline.
TEST_F(CollisiondTest, UnknownModelHashIsNotFoundNamingTheHash) {
  RegisterPickPlace();
  v1::CheckAnglesRequest request = Angles(scenario_->q_start);
  const std::string other(64, 'a');
  request.mutable_context()->set_model_hash(other);
  v1::CheckResponse response;
  const grpc::Status s = stub_->CheckAngles(Context().get(), request, &response);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_EQ(s.error_message(), absl::StrCat("model ", other, " not registered"));

  // A 20 KB hash: the answer is still NOT_FOUND (an echo of it whole exceeded the client's 8 KB
  // metadata limit, and the client saw a transport error), quoting 80 bytes of it.
  request.mutable_context()->set_model_hash(std::string(20000, 'b'));
  const grpc::Status long_hash = stub_->CheckAngles(Context().get(), request, &response);
  EXPECT_EQ(long_hash.error_code(), grpc::StatusCode::NOT_FOUND)
      << long_hash.error_message().substr(0, 200);
  EXPECT_THAT(
      long_hash.error_message(),
      HasSubstr(absl::StrCat("model ", std::string(80, 'b'), "... (20000 bytes) not registered")));
  EXPECT_LT(long_hash.error_message().size(), 300u);
}

TEST_F(CollisiondTest, BadInputIsInvalidArgumentNamingTheField) {
  RegisterPickPlace();
  const int n = robot_->num_positions();
  auto expect_invalid = [](const grpc::Status& s, const std::string& message) {
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << s.error_message();
    EXPECT_THAT(s.error_message(), HasSubstr(message));
  };
  v1::CheckResponse response;

  v1::CheckAnglesRequest short_angles = Angles(scenario_->q_start);
  short_angles.mutable_positions()->RemoveLast();
  expect_invalid(stub_->CheckAngles(Context().get(), short_angles, &response),
                 absl::StrCat("positions has ", n - 1, " joint values, the robot has ", n));

  v1::CheckAnglesRequest nan = Angles(scenario_->q_start);
  nan.set_positions(2, std::numeric_limits<double>::quiet_NaN());
  expect_invalid(stub_->CheckAngles(Context().get(), nan, &response), "positions[2] is NaN");
  nan.set_positions(2, -std::numeric_limits<double>::infinity());
  expect_invalid(stub_->CheckAngles(Context().get(), nan, &response), "positions[2] is infinite");

  v1::CheckLinkPoseRequest link;
  SetContext(link.mutable_context());
  link.set_link_index(robot_->num_links());
  expect_invalid(stub_->CheckLinkPose(Context().get(), link, &response),
                 absl::StrCat("link_index ", robot_->num_links(), " out of range: robot ",
                              robot_->name(), " has ", robot_->num_links(), " links"));
  link.set_link_index(0);
  link.mutable_pose()->mutable_matrix()->add_row_major(1);
  expect_invalid(stub_->CheckLinkPose(Context().get(), link, &response),
                 "pose.matrix.row_major has 1 values, a rotation matrix has 9");

  v1::CheckLinkPosesRequest poses;
  SetContext(poses.mutable_context());
  poses.add_poses();
  expect_invalid(stub_->CheckLinkPoses(Context().get(), poses, &response),
                 absl::StrCat("poses has 1 poses, robot ", robot_->name(), " has ",
                              robot_->num_links(), " links"));

  v1::CheckBatchRequest batch;
  SetContext(batch.mutable_context());
  batch.set_mode(v1::CheckBatchRequest::MODE_ALL);
  batch.set_num_joints(n);
  v1::CheckBatchResponse batch_response;
  expect_invalid(stub_->CheckBatch(Context().get(), batch, &batch_response),
                 "positions is empty: a batch needs at least one configuration");
  rpc::BatchToProto(Eigen::MatrixXd::Zero(n, kMaxBatch + 1), batch.mutable_positions());
  expect_invalid(stub_->CheckBatch(Context().get(), batch, &batch_response),
                 absl::StrCat("positions has ", kMaxBatch + 1, " configurations, more than the ",
                              kMaxBatch, " a call may carry"));
  rpc::BatchToProto(Eigen::MatrixXd::Zero(n, 3), batch.mutable_positions());
  batch.set_positions(n + 4, std::numeric_limits<double>::quiet_NaN());
  expect_invalid(stub_->CheckBatch(Context().get(), batch, &batch_response),
                 "positions: configuration 1 joint 4 is NaN");
  batch.set_positions(n + 4, 0);
  batch.set_num_joints(n + 1);
  expect_invalid(
      stub_->CheckBatch(Context().get(), batch, &batch_response),
      absl::StrCat("num_joints is ", n + 1, ", robot ", robot_->name(), " has ", n, " joints"));
  batch.set_num_joints(n);
  batch.set_mode(v1::CheckBatchRequest::MODE_UNSPECIFIED);
  expect_invalid(stub_->CheckBatch(Context().get(), batch, &batch_response),
                 "mode is MODE_UNSPECIFIED: set MODE_ALL or MODE_FIRST_FREE");
  batch.set_mode(static_cast<v1::CheckBatchRequest::Mode>(7));  // a number the enum lacks
  expect_invalid(stub_->CheckBatch(Context().get(), batch, &batch_response),
                 "mode is 7: set MODE_ALL or MODE_FIRST_FREE");
  batch.set_mode(v1::CheckBatchRequest::MODE_ALL);
  rpc::JointsToProto(scenario_->q_start, batch.mutable_motion_from());
  expect_invalid(stub_->CheckBatch(Context().get(), batch, &batch_response),
                 "motion_from is set with mode MODE_ALL");
  batch.set_mode(v1::CheckBatchRequest::MODE_FIRST_FREE);
  expect_invalid(stub_->CheckBatch(Context().get(), batch, &batch_response),
                 "motion_max_step must be > 0 (rad or m), got 0");

  v1::CheckMotionRequest motion;
  SetContext(motion.mutable_context());
  rpc::JointsToProto(scenario_->q_start, motion.mutable_from());
  rpc::JointsToProto(scenario_->q_goal, motion.mutable_to());
  expect_invalid(stub_->CheckMotion(Context().get(), motion, &response),
                 "max_step must be > 0 (rad or m), got 0");
  motion.set_max_step(1e-9);
  expect_invalid(stub_->CheckMotion(Context().get(), motion, &response),
                 absl::StrCat("configurations, more than the ", kMaxBatch, " a call may check"));
  motion.set_max_step(0.01);
  motion.mutable_to()->RemoveLast();
  expect_invalid(stub_->CheckMotion(Context().get(), motion, &response),
                 absl::StrCat("to has ", n - 1, " joint values, the robot has ", n));

  v1::CheckAnglesRequest no_scene = Angles(scenario_->q_start);
  no_scene.mutable_context()->clear_scene_hash();
  expect_invalid(stub_->CheckAngles(Context().get(), no_scene, &response),
                 "context.scene_hash is empty");

  v1::RegisterSceneRequest bad_scene;
  bad_scene.mutable_scene()->add_objects()->set_name("thing");
  v1::RegisterSceneResponse registered;
  expect_invalid(stub_->RegisterScene(Context().get(), bad_scene, &registered),
                 "scene.objects[0] ('thing') has no shape");

  // The pod keeps serving after all of that.
  ASSERT_TRUE(stub_->CheckAngles(Context().get(), Angles(scenario_->q_start), &response).ok());
}

TEST_F(CollisiondTest, DeadlinesAreHonouredAndTheServerStopsTheWork) {
  RegisterPickPlace();
  // Already past: DEADLINE_EXCEEDED at once.
  {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() - std::chrono::seconds(1));
    v1::CheckResponse response;
    const auto start = Clock::now();
    const grpc::Status s = stub_->CheckAngles(&context, Angles(scenario_->q_start), &response);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::DEADLINE_EXCEEDED);
    EXPECT_LT(Clock::now() - start, std::chrono::milliseconds(100));
  }
  // A batch of kMaxBatch configurations in collision (hundreds of ms of work) with a 30 ms
  // deadline: the client hears DEADLINE_EXCEEDED promptly and the pod stops checking.
  const Eigen::MatrixXd colliding = Samples(64, 5, 1.5);
  const std::vector<bool> verdicts = *local_->AreConfigurationsFree(colliding);
  Eigen::MatrixXd q(robot_->num_positions(), kMaxBatch);
  int filled = 0;
  for (int i = 0; filled < kMaxBatch; i = (i + 1) % colliding.cols()) {
    if (!verdicts[i]) q.col(filled++) = colliding.col(i);
  }
  v1::CheckBatchRequest batch;
  SetContext(batch.mutable_context());
  batch.set_mode(v1::CheckBatchRequest::MODE_ALL);
  batch.set_num_joints(robot_->num_positions());
  rpc::BatchToProto(q, batch.mutable_positions());
  const std::string counter = "vrc_collisiond_configurations_total{method=\"CheckBatch\"}";
  // The pod ends the call at its own deadline (DEADLINE_EXCEEDED) or, when the client's
  // cancellation arrives first (the pod's deadline starts when the call arrives), as CANCELLED.
  const auto stopped = [](const std::string& page) {
    double n = 0;
    for (const char* code : {"DEADLINE_EXCEEDED", "CANCELLED"}) {
      n += std::max(0.0, MetricValue(page, absl::StrCat("vrc_collisiond_errors_total{code=\"", code,
                                                        "\",method=\"CheckBatch\"}")));
    }
    return n;
  };
  const std::string page_before = Metrics();
  const double checked_before = MetricValue(page_before, counter);
  const double errors_before = stopped(page_before);
  ASSERT_GE(checked_before, 0) << page_before;
  {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::milliseconds(30));
    v1::CheckBatchResponse response;
    const auto start = Clock::now();
    const grpc::Status s = stub_->CheckBatch(&context, batch, &response);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::DEADLINE_EXCEEDED);
    EXPECT_LT(Clock::now() - start, std::chrono::milliseconds(500));
  }
  // The whole batch would take far longer than this wait; what the pod counted is a part of it.
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  const std::string page_after = Metrics();
  const double checked = MetricValue(page_after, counter) - checked_before;
  EXPECT_LT(checked, kMaxBatch) << "the pod checked the whole batch after the deadline";
  EXPECT_EQ(stopped(page_after), errors_before + 1) << page_after;
  std::printf("pod checked %.0f of %d configurations before the 30 ms deadline\n", checked,
              kMaxBatch);

  // And it answers the next call.
  v1::CheckResponse response;
  EXPECT_TRUE(stub_->CheckAngles(Context().get(), Angles(scenario_->q_start), &response).ok());
}

TEST_F(CollisiondTest, CheckStreamAnswersInOrderAndSurvivesAPerMessageError) {
  RegisterPickPlace();
  const Eigen::MatrixXd q = Samples(8, 21);
  const std::vector<bool> expected = *local_->AreConfigurationsFree(q);
  auto context = Context();
  auto stream = stub_->CheckStream(context.get());

  std::vector<v1::StreamCheckRequest> requests(5);
  requests[0].set_id(100);
  *requests[0].mutable_angles() = Angles(q.col(0));
  requests[1].set_id(7);
  v1::CheckBatchRequest* batch = requests[1].mutable_batch();
  SetContext(batch->mutable_context());
  batch->set_mode(v1::CheckBatchRequest::MODE_ALL);
  batch->set_num_joints(robot_->num_positions());
  rpc::BatchToProto(q, batch->mutable_positions());
  requests[2].set_id(42);  // an error: NaN
  *requests[2].mutable_angles() = Angles(q.col(1));
  requests[2].mutable_angles()->set_positions(0, std::numeric_limits<double>::quiet_NaN());
  requests[3].set_id(43);  // an error: unknown scene
  *requests[3].mutable_angles() = Angles(q.col(1));
  requests[3].mutable_angles()->mutable_context()->set_scene_hash(std::string(64, 'f'));
  requests[4].set_id(8);
  v1::CheckMotionRequest* motion = requests[4].mutable_motion();
  SetContext(motion->mutable_context());
  rpc::JointsToProto(scenario_->q_start, motion->mutable_from());
  rpc::JointsToProto(scenario_->q_goal, motion->mutable_to());
  motion->set_max_step(0.01);
  const bool motion_free = *local_->IsMotionFree(scenario_->q_start, scenario_->q_goal, 0.01);

  // Two rounds over the same stream: written one at a time, then all written before reading.
  for (int round = 0; round < 2; ++round) {
    std::vector<v1::StreamCheckResponse> responses(requests.size());
    if (round == 0) {
      for (size_t i = 0; i < requests.size(); ++i) {
        ASSERT_TRUE(stream->Write(requests[i]));
        ASSERT_TRUE(stream->Read(&responses[i]));
      }
    } else {
      for (const auto& r : requests) ASSERT_TRUE(stream->Write(r));
      for (auto& r : responses) ASSERT_TRUE(stream->Read(&r));
    }
    EXPECT_EQ(responses[0].id(), 100u);
    EXPECT_EQ(responses[0].status_code(), 0);
    EXPECT_EQ(responses[0].check().free(), expected[0]);
    EXPECT_EQ(responses[0].check().configurations_checked(), 1u);
    EXPECT_EQ(responses[1].id(), 7u);
    ASSERT_EQ(responses[1].batch().free_size(), q.cols());
    for (Eigen::Index c = 0; c < q.cols(); ++c)
      EXPECT_EQ(responses[1].batch().free(c), expected[c]);
    EXPECT_EQ(responses[2].id(), 42u);
    EXPECT_EQ(responses[2].status_code(), static_cast<int>(grpc::StatusCode::INVALID_ARGUMENT));
    EXPECT_EQ(responses[2].status_message(), "positions[0] is NaN");
    EXPECT_EQ(responses[2].result_case(), v1::StreamCheckResponse::RESULT_NOT_SET);
    EXPECT_EQ(responses[3].id(), 43u);
    EXPECT_EQ(responses[3].status_code(), static_cast<int>(grpc::StatusCode::NOT_FOUND));
    EXPECT_THAT(responses[3].status_message(), HasSubstr("not registered"));
    EXPECT_EQ(responses[4].id(), 8u);
    EXPECT_EQ(responses[4].status_code(), 0);
    EXPECT_EQ(responses[4].check().free(), motion_free);
  }
  EXPECT_EQ(MetricValue(Metrics(), "vrc_collisiond_open_streams"), 1);
  v1::StreamCheckRequest empty;
  empty.set_id(9);
  ASSERT_TRUE(stream->Write(empty));
  v1::StreamCheckResponse response;
  ASSERT_TRUE(stream->Read(&response));
  EXPECT_EQ(response.status_message(), "check is not set (batch, motion or angles)");
  ASSERT_TRUE(stream->WritesDone());
  const grpc::Status s = stream->Finish();
  EXPECT_TRUE(s.ok()) << s.error_message();
  // The pod forgets the call once its Finish and its done notification are back (async API):
  // moments after the client's Finish returned.
  const auto until = Clock::now() + std::chrono::seconds(5);
  while (MetricValue(Metrics(), "vrc_collisiond_open_streams") != 0 && Clock::now() < until) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  EXPECT_EQ(MetricValue(Metrics(), "vrc_collisiond_open_streams"), 0);
}

// Issue 16: streams beyond --max-streams end at once with RESOURCE_EXHAUSTED, counted, and a stream
// that ends makes room for the next.
TEST(CollisiondStreamBoundTest, StreamsBeyondTheBoundAreRefusedAndCounted) {
  auto pod = StartPod({"--plaintext", "--listen", "127.0.0.1:0", "--metrics-listen", "127.0.0.1:0",
                       "--threads", "1", "--max-streams", "2"});
  ASSERT_NE(pod, nullptr);
  auto stub = v1::CollisionService::NewStub(
      grpc::CreateChannel(pod->address(), grpc::InsecureChannelCredentials()));
  v1::StreamCheckRequest empty;  // answered with a per-message error: proves the stream is served
  auto open_stream = [&](grpc::ClientContext* context) {
    auto stream = stub->CheckStream(context);
    v1::StreamCheckResponse response;
    const bool served = stream->Write(empty) && stream->Read(&response);
    return std::make_pair(std::move(stream), served);
  };
  auto first_context = Context(), second_context = Context(), third_context = Context();
  auto [first, first_served] = open_stream(first_context.get());
  auto [second, second_served] = open_stream(second_context.get());
  EXPECT_TRUE(first_served);
  EXPECT_TRUE(second_served);
  auto [third, third_served] = open_stream(third_context.get());
  EXPECT_FALSE(third_served);
  const grpc::Status refused = third->Finish();
  EXPECT_EQ(refused.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_EQ(refused.error_message(),
            "collisiond: 2 CheckStreams are open (--max-streams); retry, or ask another pod");
  const std::string page = HttpGet(MetricsPort(*pod), "/metrics");
  EXPECT_EQ(MetricValue(page, "vrc_collisiond_streams_refused_total"), 1);
  EXPECT_EQ(MetricValue(page, "vrc_collisiond_open_streams"), 2);

  ASSERT_TRUE(first->WritesDone());
  EXPECT_TRUE(first->Finish().ok());
  const auto until = Clock::now() + std::chrono::seconds(5);
  while (MetricValue(HttpGet(MetricsPort(*pod), "/metrics"), "vrc_collisiond_open_streams") > 1 &&
         Clock::now() < until) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  auto fourth_context = Context();
  auto [fourth, fourth_served] = open_stream(fourth_context.get());
  EXPECT_TRUE(fourth_served) << "a stream that ended made no room";
  second_context->TryCancel();
  fourth_context->TryCancel();
}

// Issue 16: clients that connect to the metrics port and send nothing (or half a request) must
// not stop a scrape; with civetweb's two workers two such sockets did for 30 s.
TEST_F(CollisiondTest, MetricsPageAnswersWhileIdleClientsHoldConnections) {
  std::vector<int> idle;
  for (int i = 0; i < 16; ++i) {
    const int fd = process::ConnectLoopback(MetricsPort(*pod_), i % 2 == 1 ? "GET /met" : "");
    ASSERT_GE(fd, 0) << "connection " << i;
    idle.push_back(fd);
  }
  for (int scrape = 0; scrape < 3; ++scrape) {
    absl::StatusOr<std::string> page =
        metrics::HttpGet(pod_->metrics_address(), "/metrics", /*timeout_s=*/1.0);
    ASSERT_TRUE(page.ok()) << "scrape " << scrape << ": " << page.status();
    EXPECT_THAT(*page, HasSubstr("vrc_collisiond_queries_total"));
  }
  for (int fd : idle) close(fd);
}

TEST_F(CollisiondTest, MetricsPageCountsQueriesConfigurationsAndCacheLookups) {
  RegisterPickPlace();
  const std::string before = Metrics();
  ASSERT_THAT(before, HasSubstr("200 OK"));
  const auto value = [](const std::string& page, const std::string& sample) {
    return std::max(0.0, MetricValue(page, sample));
  };
  const std::string queries = "vrc_collisiond_queries_total{method=\"CheckAngles\"}";
  const std::string configurations = "vrc_collisiond_configurations_total{method=\"CheckBatch\"}";
  const std::string hits = "vrc_collisiond_scene_cache_hits_total";
  const std::string misses = "vrc_collisiond_scene_cache_misses_total";
  const std::string batches = "vrc_collisiond_batch_size_configurations_count";
  const std::string latency = "vrc_collisiond_query_latency_seconds_count{method=\"CheckAngles\"}";

  v1::CheckResponse response;
  for (int i = 0; i < 3; ++i) {
    ASSERT_TRUE(stub_->CheckAngles(Context().get(), Angles(scenario_->q_start), &response).ok());
  }
  v1::CheckAnglesRequest unknown = Angles(scenario_->q_start);
  unknown.mutable_context()->set_scene_hash(std::string(64, 'e'));
  EXPECT_EQ(stub_->CheckAngles(Context().get(), unknown, &response).error_code(),
            grpc::StatusCode::NOT_FOUND);
  v1::CheckBatchRequest batch;
  SetContext(batch.mutable_context());
  batch.set_mode(v1::CheckBatchRequest::MODE_ALL);
  batch.set_num_joints(robot_->num_positions());
  rpc::BatchToProto(Samples(10, 2), batch.mutable_positions());
  v1::CheckBatchResponse batch_response;
  ASSERT_TRUE(stub_->CheckBatch(Context().get(), batch, &batch_response).ok());

  const std::string after = Metrics();
  EXPECT_EQ(value(after, queries) - value(before, queries), 4);
  EXPECT_EQ(value(after, configurations) - value(before, configurations), 10);
  EXPECT_EQ(value(after, hits) - value(before, hits), 4);
  EXPECT_EQ(value(after, misses) - value(before, misses), 1);
  EXPECT_EQ(value(after, batches) - value(before, batches), 1);
  EXPECT_EQ(value(after, latency) - value(before, latency), 4);
  EXPECT_EQ(value(after, "vrc_collisiond_in_flight_requests"), 0);
  EXPECT_GE(value(after, "vrc_collisiond_scenes_cached"), 2);  // empty scene and pick-place
  EXPECT_THAT(after, HasSubstr("vrc_collisiond_query_latency_seconds_bucket{method=\"CheckAngles\","
                               "le=\"1e-05\"}"));
}

// Random configurations on the empty scene, which is always cached (self-collision only).
v1::CheckBatchRequest RandomBatch(const v1::ModelInfo& info, int configurations) {
  v1::CheckBatchRequest batch;
  batch.mutable_context()->set_model_hash(info.model_hash());
  batch.mutable_context()->set_scene_hash(scene::SceneHash(scene::Scene{}));
  batch.set_mode(v1::CheckBatchRequest::MODE_ALL);
  batch.set_num_joints(info.joints_size());
  Rng rng(1);
  for (int c = 0; c < configurations; ++c) {
    for (const auto& joint : info.joints())
      batch.add_positions(rng.Uniform(joint.lower(), joint.upper()));
  }
  return batch;
}

// A batch of about a second of work on the pod's one worker, sized from a timed probe, so that
// the shutdown tests mean the same on a loaded machine or under ASan (a fixed 150,000 took 1.9 s
// here and 10.2 s under ASan, past the grace period). Pods take up to kMaxLong.
constexpr int kMaxLong = 1'000'000;
v1::CheckBatchRequest LongBatch(const v1::ModelInfo& info, v1::CollisionService::Stub* stub) {
  constexpr int kProbe = 5000;
  const v1::CheckBatchRequest probe = RandomBatch(info, kProbe);
  v1::CheckBatchResponse response;
  const auto start = Clock::now();
  const grpc::Status s = stub->CheckBatch(Context().get(), probe, &response);
  const double probe_s = std::chrono::duration<double>(Clock::now() - start).count();
  EXPECT_TRUE(s.ok()) << s.error_message();
  return RandomBatch(info, static_cast<int>(std::clamp(kProbe / probe_s, 1000.0, 1.0 * kMaxLong)));
}
int64_t Configurations(const v1::CheckBatchRequest& batch) {
  return batch.positions_size() / batch.num_joints();
}

// A second pod: SIGTERM while a long call runs. Health turns NOT_SERVING, the call still
// finishes within the grace period, and the process exits 0.
TEST(CollisiondShutdownTest, SigtermFinishesInFlightCallsAndExitsZero) {
  auto pod = StartPod({"--plaintext", "--listen", "127.0.0.1:0", "--metrics-listen", "127.0.0.1:0",
                       "--threads", "1", "--shutdown-grace-s", "10", "--max-batch", "1000000"});
  ASSERT_NE(pod, nullptr);
  auto channel = grpc::CreateChannel(pod->address(), grpc::InsecureChannelCredentials());
  auto stub = v1::CollisionService::NewStub(channel);
  v1::ModelInfo info;
  ASSERT_TRUE(stub->GetModelInfo(Context().get(), {}, &info).ok());
  ASSERT_THAT(HttpGet(MetricsPort(*pod), "/metrics"), HasSubstr("vrc_collisiond_queries_total"));

  const v1::CheckBatchRequest batch = LongBatch(info, stub.get());
  grpc::Status in_flight;
  v1::CheckBatchResponse response;
  std::chrono::duration<double> call_time{};
  std::thread call([&] {
    const auto start = Clock::now();
    in_flight = stub->CheckBatch(Context().get(), batch, &response);
    call_time = Clock::now() - start;
  });
  // A health watcher sees SERVING, then NOT_SERVING when the stop begins, then its stream ends.
  auto health = grpc::health::v1::Health::NewStub(channel);
  std::vector<int> watched;
  std::atomic<int> watched_first{0};
  grpc::Status watch_status;
  grpc::ClientContext watch_context;
  std::thread watcher([&] {
    grpc::health::v1::HealthCheckRequest request;
    request.set_service("vrc.v1.CollisionService");
    auto watch = health->Watch(&watch_context, request);
    grpc::health::v1::HealthCheckResponse status;
    while (watch->Read(&status)) {
      watched.push_back(status.status());
      watched_first = 1;
    }
    watch_status = watch->Finish();
  });
  // SIGTERM once the pod is computing the batch (the 7 MB request takes a while to arrive on a
  // loaded machine) and the watcher holds its first answer.
  const auto wait_until = Clock::now() + std::chrono::seconds(20);
  while (Clock::now() < wait_until && (MetricValue(HttpGet(MetricsPort(*pod), "/metrics"),
                                                   "vrc_collisiond_in_flight_requests") < 1 ||
                                       watched_first.load() == 0)) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  const auto signalled = Clock::now();
  ASSERT_EQ(kill(pod->pid(), SIGTERM), 0);
  call.join();
  watcher.join();
  EXPECT_EQ(watched, (std::vector<int>{grpc::health::v1::HealthCheckResponse::SERVING,
                                       grpc::health::v1::HealthCheckResponse::NOT_SERVING}));
  EXPECT_TRUE(watch_status.ok()) << watch_status.error_message();
  const int code = WaitExit(*pod, 10);
  const std::chrono::duration<double> exit_time = Clock::now() - signalled;
  EXPECT_EQ(code, 0);
  EXPECT_LT(exit_time.count(), 10.0);
  EXPECT_TRUE(in_flight.ok()) << in_flight.error_message();
  EXPECT_EQ(response.configurations_checked(), static_cast<uint64_t>(Configurations(batch)));
  EXPECT_GT(call_time.count(), 0.3) << "the call ended before SIGTERM came; make it longer";
  std::printf("in-flight call took %.2f s; exit %.2f s after SIGTERM\n", call_time.count(),
              exit_time.count());
}

// SIGTERM while a CheckStream (on the async API) computes a long message and a second stream sits
// idle: the message is answered in full, the idle stream is cancelled when the grace period ends,
// and the pod exits 0 soon after.
TEST(CollisiondShutdownTest, SigtermAnswersTheStreamMessageInFlightAndEndsIdleStreams) {
  constexpr double kGraceS = 3;
  auto pod = StartPod({"--plaintext", "--listen", "127.0.0.1:0", "--metrics-listen", "127.0.0.1:0",
                       "--threads", "1", "--shutdown-grace-s", "3", "--max-batch", "1000000"});
  ASSERT_NE(pod, nullptr);
  auto stub = v1::CollisionService::NewStub(
      grpc::CreateChannel(pod->address(), grpc::InsecureChannelCredentials()));
  v1::ModelInfo info;
  ASSERT_TRUE(stub->GetModelInfo(Context().get(), {}, &info).ok());
  v1::StreamCheckRequest request;
  request.set_id(5);
  *request.mutable_batch() = LongBatch(info, stub.get());

  auto idle_context = Context();
  auto idle = stub->CheckStream(idle_context.get());
  auto busy_context = Context();
  auto busy = stub->CheckStream(busy_context.get());
  ASSERT_TRUE(busy->Write(request));
  const auto wait_until = Clock::now() + std::chrono::seconds(20);
  while (Clock::now() < wait_until && MetricValue(HttpGet(MetricsPort(*pod), "/metrics"),
                                                  "vrc_collisiond_in_flight_requests") < 1) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ASSERT_EQ(MetricValue(HttpGet(MetricsPort(*pod), "/metrics"), "vrc_collisiond_open_streams"), 2);
  const auto signalled = Clock::now();
  ASSERT_EQ(kill(pod->pid(), SIGTERM), 0);

  v1::StreamCheckResponse response;
  ASSERT_TRUE(busy->Read(&response)) << "the message in flight was not answered";
  EXPECT_EQ(response.id(), 5u);
  EXPECT_EQ(response.status_code(), 0) << response.status_message();
  EXPECT_EQ(response.batch().configurations_checked(),
            static_cast<uint64_t>(Configurations(request.batch())));
  EXPECT_FALSE(idle->Read(&response)) << "the idle stream got a message";
  const grpc::Status idle_status = idle->Finish();
  EXPECT_FALSE(idle_status.ok());
  const int code = WaitExit(*pod, 15);
  const std::chrono::duration<double> exit_time = Clock::now() - signalled;
  EXPECT_EQ(code, 0);
  EXPECT_GE(exit_time.count(), kGraceS - 0.5) << "the idle stream did not get its grace period";
  EXPECT_LT(exit_time.count(), kGraceS + 5);
  busy_context->TryCancel();
  std::printf("idle stream ended with %d '%s'; exit %.2f s after SIGTERM\n",
              static_cast<int>(idle_status.error_code()), idle_status.error_message().c_str(),
              exit_time.count());
}

// SIGTERM while a client keeps its channel open and idle after its calls ended (every planner
// holds one to its pods): the pod does not wait for that connection through its grace period
// (gRPC's own drain would, 10 s here): it exits 0 as soon as no call is in flight.
TEST(CollisiondShutdownTest, SigtermWithAnIdleChannelOpenExitsAtOnce) {
  auto pod = StartPod({"--plaintext", "--listen", "127.0.0.1:0", "--metrics-listen", "127.0.0.1:0",
                       "--threads", "1", "--shutdown-grace-s", "10"});
  ASSERT_NE(pod, nullptr);
  auto channel = grpc::CreateChannel(pod->address(), grpc::InsecureChannelCredentials());
  auto stub = v1::CollisionService::NewStub(channel);
  v1::ModelInfo info;
  const grpc::Status unary = stub->GetModelInfo(Context().get(), {}, &info);
  ASSERT_TRUE(unary.ok()) << unary.error_message();
  {
    // And a CheckStream (async API) that ended: opened and closed by the client.
    auto context = Context();
    auto stream = stub->CheckStream(context.get());
    ASSERT_TRUE(stream->WritesDone());
    const grpc::Status s = stream->Finish();
    ASSERT_TRUE(s.ok()) << s.error_message();
  }
  ASSERT_EQ(channel->GetState(false), GRPC_CHANNEL_READY);  // connected, idle

  const auto signalled = Clock::now();
  ASSERT_EQ(kill(pod->pid(), SIGTERM), 0);
  const int code = WaitExit(*pod, 15);
  const std::chrono::duration<double> exit_time = Clock::now() - signalled;
  EXPECT_EQ(code, 0);
  EXPECT_LT(exit_time.count(), 3.0) << "the pod waited for the idle channel";
  std::printf("idle channel open; exit %.2f s after SIGTERM (grace 10 s)\n", exit_time.count());
}

}  // namespace
}  // namespace vrc
