// collisiond's scene bounds as a real process on loopback: a scene past a bound is refused naming
// it, and a large allowed scene's build honours its call's deadline without holding back the
// checks on a scene already cached (the pod's single check slot, --threads 1, as in deploy/k8s).
// Each build here is a few seconds at most (240,000 random triangles).
//
// VRC_COLLISIOND, when set, is the collisiond binary to run instead of this tree's (to compare
// with another build); VRC_MEASURE_SCENE=1 adds the measurement of a 1,000,000-triangle scene
// (resident memory and time, printed).
#include <gmock/gmock.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "internal/common/rng.h"
#include "internal/metrics/http_get.h"
#include "internal/rpc/convert.h"
#include "internal/scene/scenario.h"
#include "internal/scene/scene.h"
#include "internal/testing/service_process.h"
#include "vrc/v1/collision.grpc.pb.h"

namespace vrc {
namespace {

using Clock = std::chrono::steady_clock;

std::string Collisiond() {
  const char* other = std::getenv("VRC_COLLISIOND");
  return other != nullptr && *other != '\0' ? other : testing::Bin("collisiond");
}
std::string ScenarioPath() {
  return std::string(VRC_BINARY_DIR) + "/share/vrc/scenarios/pick-place.yaml";
}

double Seconds(Clock::duration d) { return std::chrono::duration<double>(d).count(); }

std::unique_ptr<grpc::ClientContext> Context(double timeout_s) {
  auto context = std::make_unique<grpc::ClientContext>();
  context->set_deadline(std::chrono::system_clock::now() +
                        std::chrono::microseconds(static_cast<int64_t>(timeout_s * 1e6)));
  return context;
}

// `count` triangles between random corners of a pool of count / 3 random vertices in a 1 m cube,
// far below the cell (free verdicts stay free): long triangles crossing each other, FCL's slowest
// BVH build per triangle, and about 20 bytes a triangle on the wire.
scene::Object RandomMesh(int count, uint64_t seed) {
  auto mesh = std::make_shared<geometry::TriangleMesh>();
  Rng rng(seed);
  const int vertices = std::max(3, count / 3);
  for (int v = 0; v < vertices; ++v) {
    mesh->vertices.emplace_back(rng.Uniform(0, 1), rng.Uniform(0, 1), rng.Uniform(0, 1));
  }
  const auto corner = [&] { return static_cast<int>(rng.Uniform(0, vertices)) % vertices; };
  mesh->triangles.reserve(static_cast<size_t>(count));
  for (int t = 0; t < count; ++t) mesh->triangles.emplace_back(corner(), corner(), corner());
  return scene::Object{"clutter",
                       geometry::Geometry{geometry::Mesh{"random", mesh},
                                          geometry::PoseFromXyzRpy({-0.5, -0.5, -10}, {0, 0, 0})}};
}

// The value of one sample line ("name{labels} value") of a metrics page; -1 when absent.
double MetricValue(const std::string& page, const std::string& sample) {
  const std::string key = sample + " ";
  for (size_t at = page.find(key); at != std::string::npos; at = page.find(key, at + 1)) {
    if (at != 0 && page[at - 1] != '\n') continue;
    const size_t start = at + key.size();
    double value = -1;
    if (absl::SimpleAtod(page.substr(start, page.find('\n', start) - start), &value)) return value;
  }
  return -1;
}

class CollisiondScenesTest : public ::testing::Test {
 protected:
  void SetUp() override {
    absl::StatusOr<scene::Scenario> scenario = scene::LoadScenarioFile(ScenarioPath());
    ASSERT_TRUE(scenario.ok()) << scenario.status();
    scenario_ = *std::move(scenario);
    absl::StatusOr<std::unique_ptr<testing::ServiceProcess>> pod = testing::ServiceProcess::Start(
        Collisiond(), {"--plaintext", "--listen", "127.0.0.1:0", "--metrics-listen", "127.0.0.1:0",
                       "--threads", "1"});
    ASSERT_TRUE(pod.ok()) << pod.status();
    pod_ = *std::move(pod);
    stub_ = v1::CollisionService::NewStub(
        grpc::CreateChannel(pod_->address(), grpc::InsecureChannelCredentials()));
    v1::ModelInfo info;
    const grpc::Status s = stub_->GetModelInfo(Context(10).get(), {}, &info);
    ASSERT_TRUE(s.ok()) << s.error_message();
    model_hash_ = info.model_hash();
    // The pick-place scene, registered: the checks below are on it.
    v1::RegisterSceneRequest request;
    rpc::SceneToProto(scenario_.scene, request.mutable_scene());
    v1::RegisterSceneResponse response;
    const grpc::Status r = stub_->RegisterScene(Context(10).get(), request, &response);
    ASSERT_TRUE(r.ok()) << r.error_message();
    scene_hash_ = response.scene_hash();
  }

  v1::CheckAnglesRequest Angles(const std::string& scene_hash) const {
    v1::CheckAnglesRequest request;
    request.mutable_context()->set_model_hash(model_hash_);
    request.mutable_context()->set_scene_hash(scene_hash);
    rpc::JointsToProto(scenario_.q_start, request.mutable_positions());
    return request;
  }

  std::string Metrics() const {
    absl::StatusOr<std::string> page = metrics::HttpGet(pod_->metrics_address(), "/metrics", 5.0);
    return page.ok() ? *page : "";
  }

  // The pick-place scene with `extra` added.
  scene::Scene With(const scene::Object& extra) const {
    scene::Scene scene = scenario_.scene;
    scene.objects.push_back(extra);
    return scene;
  }

  // Checks on the registered scene while `call` (started on its own thread) waits for a big
  // build: each must be answered well within a second. Returns the slowest answer (s).
  double SlowestCheckDuring(const std::function<void()>& call) {
    std::thread big(call);
    std::this_thread::sleep_for(std::chrono::milliseconds(300));  // the build is under way
    double slowest = 0;
    for (int i = 0; i < 3; ++i) {
      v1::CheckResponse response;
      const Clock::time_point start = Clock::now();
      const grpc::Status s = stub_->CheckAngles(Context(10).get(), Angles(scene_hash_), &response);
      slowest = std::max(slowest, Seconds(Clock::now() - start));
      EXPECT_TRUE(s.ok()) << s.error_message();
      EXPECT_TRUE(response.free());
    }
    big.join();
    return slowest;
  }

  // Waits (at most timeout_s) until the metric reaches `value`; its last value.
  double AwaitMetric(const std::string& sample, double value, double timeout_s) {
    const Clock::time_point end =
        Clock::now() + std::chrono::milliseconds(static_cast<int64_t>(timeout_s * 1000));
    double got = MetricValue(Metrics(), sample);
    while (got < value && Clock::now() < end) {
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
      got = MetricValue(Metrics(), sample);
    }
    return got;
  }

  scene::Scenario scenario_;
  std::unique_ptr<testing::ServiceProcess> pod_;
  std::unique_ptr<v1::CollisionService::Stub> stub_;
  std::string model_hash_, scene_hash_;
};

TEST_F(CollisiondScenesTest, AScenePastTheTriangleBoundIsRefusedNamingIt) {
  const scene::Scene big = With(RandomMesh(300000, 1));
  v1::RegisterSceneRequest request;
  rpc::SceneToProto(big, request.mutable_scene());
  v1::RegisterSceneResponse response;
  const Clock::time_point start = Clock::now();
  const grpc::Status s = stub_->RegisterScene(Context(30).get(), request, &response);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << s.error_message();
  EXPECT_EQ(s.error_message(),
            "scene has 300000 mesh triangles, over the bound max_scene_triangles = 250000");
  EXPECT_LT(Seconds(Clock::now() - start), 1.0) << "refused before any build";

  // Inline in a check's context: the same bound, the field named.
  v1::CheckAnglesRequest inline_check = Angles(scene::SceneHash(big));
  rpc::SceneToProto(big, inline_check.mutable_context()->mutable_scene());
  v1::CheckResponse check;
  const grpc::Status c = stub_->CheckAngles(Context(30).get(), inline_check, &check);
  EXPECT_EQ(c.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << c.error_message();
  EXPECT_EQ(c.error_message(),
            "context.scene has 300000 mesh triangles, over the bound max_scene_triangles = 250000");

  const std::string page = Metrics();
  EXPECT_EQ(MetricValue(page, "vrc_collisiond_scenes_refused_total{bound=\"max_scene_triangles\"}"),
            2);
  EXPECT_EQ(MetricValue(page, "vrc_collisiond_scene_builds_total"), 2);  // empty and pick-place
}

TEST_F(CollisiondScenesTest, ALongRegistrationEndsAtItsDeadlineAndChecksGoOnMeanwhile) {
  const scene::Scene big = With(RandomMesh(240000, 2));
  v1::RegisterSceneRequest request;
  rpc::SceneToProto(big, request.mutable_scene());
  grpc::Status registered;
  double registering_s = 0;
  const double slowest = SlowestCheckDuring([&] {
    v1::RegisterSceneResponse response;
    const Clock::time_point start = Clock::now();
    registered = stub_->RegisterScene(Context(0.4).get(), request, &response);
    registering_s = Seconds(Clock::now() - start);
  });
  EXPECT_EQ(registered.error_code(), grpc::StatusCode::DEADLINE_EXCEEDED);
  EXPECT_LT(slowest, 1.0) << "a check on the cached scene waited behind the build";

  // Nobody waits for the build any more: it ends and is not cached.
  EXPECT_EQ(AwaitMetric("vrc_collisiond_scene_builds_abandoned_total", 1, 20), 1);
  // The pod sees its deadline pass, or (rarely) the client's cancellation at that deadline first.
  const std::string page = Metrics();
  const std::string waits = "vrc_collisiond_scene_build_waits_ended_total";
  EXPECT_EQ(MetricValue(page, waits + "{reason=\"deadline\"}") +
                MetricValue(page, waits + "{reason=\"cancelled\"}"),
            1);
  v1::CheckResponse response;
  const grpc::Status s =
      stub_->CheckAngles(Context(10).get(), Angles(scene::SceneHash(big)), &response);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::NOT_FOUND) << "the abandoned build was cached";
  std::printf(
      "RegisterScene of 240000 triangles with a 0.4 s deadline: %.2f s; slowest check "
      "meanwhile %.3f s\n",
      registering_s, slowest);
}

TEST_F(CollisiondScenesTest, ALongInlineSceneEndsAtItsDeadlineAndChecksGoOnMeanwhile) {
  const scene::Scene big = With(RandomMesh(240000, 3));
  v1::CheckAnglesRequest request = Angles(scene::SceneHash(big));
  rpc::SceneToProto(big, request.mutable_context()->mutable_scene());
  grpc::Status inline_check;
  const double slowest = SlowestCheckDuring([&] {
    v1::CheckResponse response;
    inline_check = stub_->CheckAngles(Context(0.4).get(), request, &response);
  });
  EXPECT_EQ(inline_check.error_code(), grpc::StatusCode::DEADLINE_EXCEEDED);
  EXPECT_LT(slowest, 1.0) << "a check on the cached scene waited behind the inline build";
  EXPECT_EQ(AwaitMetric("vrc_collisiond_scene_builds_abandoned_total", 1, 20), 1);
}

// The case: two scenes of VRC_MEASURE_SCENE=1000000 random triangles (or another
// count) registered one after the other with a 120 s deadline; prints the pod's peak resident
// memory and the call's time (with VRC_COLLISIOND=... for another build). Skipped without
// VRC_MEASURE_SCENE.
TEST_F(CollisiondScenesTest, MeasureARandomMesh) {
  const char* measure = std::getenv("VRC_MEASURE_SCENE");
  int triangles = 0;
  if (measure == nullptr || !absl::SimpleAtoi(measure, &triangles) || triangles < 1) {
    GTEST_SKIP() << "set VRC_MEASURE_SCENE=TRIANGLES";
  }
  for (uint64_t seed : {4, 5}) {  // two such scenes, one after the other
    const scene::Scene big = With(RandomMesh(triangles, seed));
    v1::RegisterSceneRequest request;
    rpc::SceneToProto(big, request.mutable_scene());
    const long before_kb = testing::ProcStatusKb(pod_->pid(), "VmHWM");
    v1::RegisterSceneResponse response;
    const Clock::time_point start = Clock::now();
    const grpc::Status s = stub_->RegisterScene(Context(120).get(), request, &response);
    const double took = Seconds(Clock::now() - start);
    const double cached_bytes = MetricValue(Metrics(), "vrc_collisiond_scene_cache_bytes");
    std::printf(
        "%d triangles, %zu bytes on the wire: %s (%s) in %.2f s; pod VmHWM %ld -> %ld kB, VmRSS "
        "after %ld kB; vrc_collisiond_scene_cache_bytes %.0f\n",
        triangles, request.ByteSizeLong(), s.ok() ? "OK" : "error", s.error_message().c_str(), took,
        before_kb, testing::ProcStatusKb(pod_->pid(), "VmHWM"),
        testing::ProcStatusKb(pod_->pid(), "VmRSS"), cached_bytes);
  }
}

}  // namespace
}  // namespace vrc
