// Pods that serve any robot: real `collisiond --robot none` processes on loopback, given the
// checks of three robots alternately (the bundled arm, MoveIt's Panda from ../shared/robots and a
// small robot written here, with one STL mesh made here), through every remote variant, with the
// models sent as packages when a pod lacks them. Verdicts and counts equal the in-process
// checker's; a pod killed while two robots' checks run changes none; bad packages (bytes that
// build another model, a URDF that does not parse, a package over a bound) get their own status
// and leave the pod's model count as it was.
#include <gmock/gmock.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <signal.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/str_cat.h"
#include "internal/cli/problem.h"
#include "internal/collision/allowed_collision_matrix.h"
#include "internal/collision/fcl_checker.h"
#include "internal/collision_service/remote_checker.h"
#include "internal/common/rng.h"
#include "internal/geometry/geometry.h"
#include "internal/metrics/http_get.h"
#include "internal/metrics/prometheus_text.h"
#include "internal/model/robot_package.h"
#include "internal/rpc/convert.h"
#include "internal/testing/service_process.h"
#include "internal/testing/test_robots.h"
#include "tests/pick_place_pods.h"
#include "vrc/v1/collision.grpc.pb.h"

namespace vrc {
namespace {

using rpc::RobotPackageToProto;
using rpc::SceneToProto;
using ::testing::HasSubstr;

// One robot as a planner holds it: the model, its package, its scene, the checker settings and
// the collision-model hash.
struct Robot {
  std::string label;
  std::shared_ptr<const model::RobotModel> robot;
  std::shared_ptr<const model::RobotPackage> package;
  scene::Scene scene;
  collision::FclOptions fcl;
  std::string hash;
};

absl::StatusOr<Robot> MakeRobot(std::string label, const std::string& urdf,
                                const model::LoadOptions& options, scene::Scene scene,
                                double padding_m = 0) {
  Robot r;
  r.label = std::move(label);
  absl::StatusOr<model::RobotModel> robot = model::RobotModel::LoadUrdfFile(urdf, options);
  if (!robot.ok()) return robot.status();
  r.robot = std::make_shared<const model::RobotModel>(*std::move(robot));
  absl::StatusOr<model::RobotPackage> package = model::ReadRobotPackage(urdf, options);
  if (!package.ok()) return package.status();
  r.package = std::make_shared<const model::RobotPackage>(*std::move(package));
  r.scene = std::move(scene);
  r.fcl.padding_m = padding_m;
  r.fcl.acm = collision::ComputeAllowedCollisionMatrix(*r.robot);
  r.hash = collision::CollisionModelHash(*r.robot, padding_m, *r.fcl.acm);
  return r;
}

// A UV sphere of `rings` x `segments` quads (two triangles each), centred at the origin.
geometry::TriangleMesh Sphere(double radius, int rings, int segments) {
  geometry::TriangleMesh mesh;
  for (int i = 0; i <= rings; ++i) {
    const double theta = M_PI * i / rings;
    for (int j = 0; j < segments; ++j) {
      const double phi = 2 * M_PI * j / segments;
      mesh.vertices.emplace_back(radius * std::sin(theta) * std::cos(phi),
                                 radius * std::sin(theta) * std::sin(phi),
                                 radius * std::cos(theta));
    }
  }
  for (int i = 0; i < rings; ++i) {
    for (int j = 0; j < segments; ++j) {
      const int a = i * segments + j, b = i * segments + (j + 1) % segments;
      const int c = a + segments, d = b + segments;
      mesh.triangles.emplace_back(a, c, b);
      mesh.triangles.emplace_back(b, c, d);
    }
  }
  return mesh;
}

// A robot the project has never used: a prismatic column on a box base, an arm turning about z, a
// wrist with a sphere mesh (binary STL written here, `rings` x `rings` quads) as its hand. Returns
// the URDF's path.
std::string WriteGantry(const std::string& dir, int rings) {
  std::filesystem::create_directories(dir + "/meshes");
  const absl::Status stl =
      geometry::WriteBinaryStl(dir + "/meshes/hand.stl", Sphere(0.07, rings, rings));
  EXPECT_TRUE(stl.ok()) << stl;
  const std::string urdf = dir + "/gantry.urdf";
  std::ofstream out(urdf);
  out << R"(<robot name="gantry3">
  <link name="base"><collision><geometry><box size="0.3 0.3 0.1"/></geometry></collision></link>
  <link name="column"><collision><origin xyz="0 0 0.25"/>
    <geometry><cylinder radius="0.05" length="0.5"/></geometry></collision></link>
  <link name="arm"><collision><origin xyz="0.2 0 0"/>
    <geometry><box size="0.4 0.06 0.06"/></geometry></collision></link>
  <link name="hand"><collision><origin xyz="0.08 0 0"/>
    <geometry><mesh filename="meshes/hand.stl"/></geometry></collision></link>
  <joint name="slide" type="prismatic"><parent link="base"/><child link="column"/>
    <origin xyz="0 0 0.05"/><axis xyz="1 0 0"/>
    <limit lower="-0.5" upper="0.5" velocity="0.5" effort="1"/></joint>
  <joint name="turn" type="revolute"><parent link="column"/><child link="arm"/>
    <origin xyz="0 0 0.5"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" velocity="1" effort="1"/></joint>
  <joint name="wrist" type="revolute"><parent link="arm"/><child link="hand"/>
    <origin xyz="0.4 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" velocity="1" effort="1"/></joint>
</robot>
)";
  return urdf;
}

scene::Scene BoxScene(const Eigen::Vector3d& size, const Eigen::Vector3d& p_WB) {
  scene::Scene scene;
  scene.objects.push_back(scene::Object{
      "block",
      geometry::Geometry{geometry::Box{size}, Eigen::Isometry3d(Eigen::Translation3d(p_WB))}});
  return scene;
}

// `count` configurations drawn uniformly within the robot's limits.
Eigen::MatrixXd Samples(const model::RobotModel& robot, int count, uint64_t seed) {
  Rng rng(seed);
  Eigen::MatrixXd q(robot.num_positions(), count);
  for (int c = 0; c < count; ++c) {
    for (int j = 0; j < robot.num_positions(); ++j) {
      q(j, c) = rng.Uniform(robot.limits()[j].lower, robot.limits()[j].upper);
    }
  }
  return q;
}

// A `collisiond --robot none` on 127.0.0.1 (free ports for gRPC and metrics), then `extra`.
absl::StatusOr<std::unique_ptr<testing::ServiceProcess>> StartModelLessPod(
    const std::vector<std::string>& extra = {}) {
  std::vector<std::string> args = {"--plaintext", "--listen",  "127.0.0.1:0", "--metrics-listen",
                                   "127.0.0.1:0", "--threads", "2",           "--robot",
                                   "none"};
  args.insert(args.end(), extra.begin(), extra.end());
  return testing::ServiceProcess::Start(testing::Bin("collisiond"), args);
}

double Metric(const testing::ServiceProcess& pod, const std::string& name) {
  absl::StatusOr<std::string> page = metrics::HttpGet(pod.metrics_address(), "/metrics");
  EXPECT_TRUE(page.ok()) << page.status();
  if (!page.ok()) return -1;
  absl::StatusOr<double> value = metrics::ParseSample(*page, name);
  EXPECT_TRUE(value.ok()) << value.status();
  return value.ok() ? *value : -1;
}

std::unique_ptr<grpc::ClientContext> Context(double timeout_s = 60) {
  auto context = std::make_unique<grpc::ClientContext>();
  context->set_deadline(std::chrono::system_clock::now() +
                        std::chrono::microseconds(static_cast<int64_t>(timeout_s * 1e6)));
  return context;
}

class CollisiondModelsTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    robots_ = new std::vector<Robot>();
    absl::StatusOr<cli::Problem> problem = testing::LoadPickPlace();
    ASSERT_TRUE(problem.ok()) << problem.status();
    model::LoadOptions arm;
    arm.tip_link = problem->tip_link;
    absl::StatusOr<Robot> bundled =
        MakeRobot("powercube6", problem->robot_urdf, arm, problem->scene);
    ASSERT_TRUE(bundled.ok()) << bundled.status();
    robots_->push_back(*std::move(bundled));
    if (testing::HavePanda()) {
      model::LoadOptions panda;
      panda.package_paths = {testing::PandaRobotsDir()};
      panda.srdf_path = testing::PandaSrdfPath();
      panda.group = "panda_arm";
      absl::StatusOr<Robot> loaded =
          MakeRobot("panda", testing::PandaUrdfPath(), panda,
                    BoxScene(Eigen::Vector3d(0.3, 0.3, 0.3), Eigen::Vector3d(0.45, 0, 0.4)));
      ASSERT_TRUE(loaded.ok()) << loaded.status();
      robots_->push_back(*std::move(loaded));
    }
    const std::string gantry = WriteGantry(::testing::TempDir() + "/gantry3", 12);
    absl::StatusOr<Robot> third =
        MakeRobot("gantry3", gantry, {},
                  BoxScene(Eigen::Vector3d(0.2, 0.2, 0.2), Eigen::Vector3d(0.55, 0, 0.55)), 0.01);
    ASSERT_TRUE(third.ok()) << third.status();
    robots_->push_back(*std::move(third));
    for (auto& pod : pods_) {
      absl::StatusOr<std::unique_ptr<testing::ServiceProcess>> started = StartModelLessPod();
      ASSERT_TRUE(started.ok()) << started.status();
      pod = started->release();
    }
  }
  static void TearDownTestSuite() {
    for (auto& pod : pods_) {
      delete pod;
      pod = nullptr;
    }
    delete robots_;
    robots_ = nullptr;
  }
  void SetUp() override {
    if (!testing::HavePanda()) {
      std::fprintf(stderr, "note: no Panda at %s; checking the bundled arm and gantry3 only\n",
                   testing::PandaUrdfPath().c_str());
    }
  }

  static std::string Target(const std::vector<testing::ServiceProcess*>& pods) {
    std::string target = "ipv4:";
    for (size_t i = 0; i < pods.size(); ++i) {
      absl::StrAppend(&target, i == 0 ? "" : ",", pods[i]->address());
    }
    return target;
  }

  static std::unique_ptr<rpc::RemoteCollisionChecker> Remote(const Robot& r,
                                                             const std::string& target,
                                                             rpc::RemoteOptions options) {
    auto pods = rpc::CollisionPods::Connect(target, r.hash, 0, 10000, /*model_is_sent=*/true);
    EXPECT_TRUE(pods.ok()) << pods.status();
    if (!pods.ok()) return nullptr;
    options.model_package = r.package;
    auto checker = rpc::MakeRemoteChecker(*pods, r.robot, r.scene, r.fcl, options);
    EXPECT_TRUE(checker.ok()) << checker.status();
    if (!checker.ok()) return nullptr;
    return *std::move(checker);
  }

  static std::unique_ptr<collision::FclCollisionChecker> Local(const Robot& r) {
    auto checker = collision::FclCollisionChecker::Create(*r.robot, r.scene, r.fcl);
    EXPECT_TRUE(checker.ok()) << checker.status();
    return *std::move(checker);
  }

  static std::unique_ptr<v1::CollisionService::Stub> Stub(const testing::ServiceProcess& pod) {
    return v1::CollisionService::NewStub(
        grpc::CreateChannel(pod.address(), grpc::InsecureChannelCredentials()));
  }

  static inline std::vector<Robot>* robots_ = nullptr;
  static inline testing::ServiceProcess* pods_[2] = {nullptr, nullptr};
};

constexpr rpc::RemoteMode kModes[] = {rpc::RemoteMode::kLinks, rpc::RemoteMode::kArm,
                                      rpc::RemoteMode::kAngles, rpc::RemoteMode::kBatch};

TEST_F(CollisiondModelsTest, ModelLessPodsGiveEachRobotTheInProcessVerdicts) {
  const std::string target = Target({pods_[0], pods_[1]});
  for (int round = 0; round < 2; ++round) {
    for (rpc::RemoteMode mode : kModes) {
      // The robots alternately: each check names its own model, the pods hold several at once.
      for (const Robot& r : *robots_) {
        SCOPED_TRACE(absl::StrCat(r.label, " ", rpc::RemoteModeName(mode), " round ", round));
        const Eigen::MatrixXd q = Samples(*r.robot, 24, 100 * round + static_cast<int>(mode));
        auto local = Local(r);
        absl::StatusOr<std::vector<bool>> expected = local->AreConfigurationsFree(q);
        ASSERT_TRUE(expected.ok()) << expected.status();
        rpc::RemoteOptions options;
        options.mode = mode;
        auto remote = Remote(r, target, options);
        ASSERT_NE(remote, nullptr);
        absl::StatusOr<std::vector<bool>> got = remote->AreConfigurationsFree(q);
        ASSERT_TRUE(got.ok()) << got.status();
        EXPECT_EQ(*got, *expected);
        EXPECT_EQ(remote->stats().configurations, local->stats().configurations);
        // A motion between the first two samples, and the first free one of the batch.
        EXPECT_EQ(*remote->IsMotionFree(q.col(0), q.col(1), 0.05),
                  *local->IsMotionFree(q.col(0), q.col(1), 0.05));
        EXPECT_EQ(*remote->FirstFreeConfiguration(q), *local->FirstFreeConfiguration(q));
      }
    }
  }
  // Every robot's model was sent to the pods that lacked it, and each pod holds each model once.
  double models = 0;
  for (const testing::ServiceProcess* pod : pods_) {
    const double held = Metric(*pod, "vrc_collisiond_models_cached");
    EXPECT_LE(held, static_cast<double>(robots_->size()));
    EXPECT_EQ(Metric(*pod, "vrc_collisiond_model_builds_total"), held);
    models += held;
  }
  EXPECT_GE(models, static_cast<double>(robots_->size()));
  // Each pod answers GetModelInfo for a model it holds, by hash.
  for (const Robot& r : *robots_) {
    for (const testing::ServiceProcess* pod : pods_) {
      v1::GetModelInfoRequest request;
      request.set_model_hash(r.hash);
      v1::ModelInfo info;
      const grpc::Status s = Stub(*pod)->GetModelInfo(Context().get(), request, &info);
      if (s.error_code() == grpc::StatusCode::NOT_FOUND) continue;  // round robin never sent it
      ASSERT_TRUE(s.ok()) << s.error_message();
      EXPECT_EQ(info.robot_name(), r.robot->name());
      EXPECT_EQ(info.model_hash(), r.hash);
      EXPECT_EQ(info.padding_m(), r.fcl.padding_m);
      EXPECT_EQ(info.joints_size(), r.robot->num_positions());
    }
  }
}

TEST_F(CollisiondModelsTest, PodKilledWhileTwoRobotsCheckChangesNoVerdict) {
  ASSERT_GE(robots_->size(), 2u);
  absl::StatusOr<std::unique_ptr<testing::ServiceProcess>> doomed = StartModelLessPod();
  ASSERT_TRUE(doomed.ok()) << doomed.status();
  const std::string target = Target({doomed->get(), pods_[0], pods_[1]});
  std::atomic<int> batches_done{0};
  constexpr int kBatches = 40;
  const auto check = [&](const Robot& r, uint64_t seed) {
    rpc::RemoteOptions options;
    options.mode = rpc::RemoteMode::kBatch;
    // Every batch split across the three pods, so that the doomed one is in use when it dies.
    options.split_streams = 3;
    options.min_split_configurations = 1;
    auto remote = Remote(r, target, options);
    auto local = Local(r);
    ASSERT_NE(remote, nullptr);
    for (int b = 0; b < kBatches; ++b) {
      const Eigen::MatrixXd q = Samples(*r.robot, 30, seed + b);
      absl::StatusOr<std::vector<bool>> got = remote->AreConfigurationsFree(q);
      ASSERT_TRUE(got.ok()) << r.label << " batch " << b << ": " << got.status();
      EXPECT_EQ(*got, *local->AreConfigurationsFree(q)) << r.label << " batch " << b;
      ++batches_done;
    }
    EXPECT_EQ(remote->stats().configurations, local->stats().configurations) << r.label;
  };
  // The bundled arm and the robot the project never used (the Panda's place when it is absent).
  const Robot& first = (*robots_)[0];
  const Robot& second = robots_->back();
  std::thread a([&] { check(first, 1000); });
  std::thread b([&] { check(second, 2000); });
  while (batches_done < 10) std::this_thread::sleep_for(std::chrono::milliseconds(2));
  (*doomed)->Signal(SIGKILL);
  a.join();
  b.join();
  EXPECT_EQ(batches_done, 2 * kBatches);
  absl::StatusOr<int> exit = (*doomed)->Wait(5);
  ASSERT_TRUE(exit.ok()) << exit.status();
  EXPECT_EQ(*exit, -SIGKILL);
}

TEST_F(CollisiondModelsTest, ConcurrentFirstChecksOfANewModelShareOneBuild) {
  absl::StatusOr<std::unique_ptr<testing::ServiceProcess>> pod = StartModelLessPod();
  ASSERT_TRUE(pod.ok()) << pod.status();
  const Robot& r = robots_->back();
  std::vector<std::thread> threads;
  std::vector<bool> same(4, false);
  for (size_t i = 0; i < same.size(); ++i) {
    threads.emplace_back([&, i] {
      rpc::RemoteOptions options;
      options.mode = rpc::RemoteMode::kAngles;
      auto remote = Remote(r, "ipv4:" + (*pod)->address(), options);
      auto local = Local(r);
      const Eigen::MatrixXd q = Samples(*r.robot, 5, 50 + i);
      absl::StatusOr<std::vector<bool>> got = remote->AreConfigurationsFree(q);
      same[i] = got.ok() && *got == *local->AreConfigurationsFree(q);
    });
  }
  for (std::thread& t : threads) t.join();
  for (bool s : same) EXPECT_TRUE(s);
  EXPECT_EQ(Metric(**pod, "vrc_collisiond_model_builds_total"), 1);
  EXPECT_EQ(Metric(**pod, "vrc_collisiond_models_cached"), 1);
}

TEST_F(CollisiondModelsTest, BadPackagesGetTheirStatusAndNothingIsCached) {
  // A pod whose packages may have 1 MiB and whose models 5000 collision triangles.
  absl::StatusOr<std::unique_ptr<testing::ServiceProcess>> pod = StartModelLessPod(
      {"--max-model-mib", "1", "--model-cache-mib", "8", "--max-model-triangles", "5000"});
  ASSERT_TRUE(pod.ok()) << pod.status();
  auto stub = Stub(**pod);
  const Robot& gantry = robots_->back();
  const Robot& arm = robots_->front();
  const double models_before = Metric(**pod, "vrc_collisiond_models_cached");
  EXPECT_EQ(models_before, 0);

  // Bytes that build another model than the one named.
  {
    v1::RegisterModelRequest request;
    RobotPackageToProto(*gantry.package, request.mutable_package());
    request.set_padding_m(gantry.fcl.padding_m);
    request.set_model_hash(arm.hash);
    v1::RegisterModelResponse response;
    const grpc::Status s = stub->RegisterModel(Context().get(), request, &response);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_EQ(s.error_message(), absl::StrCat("model package 'gantry.urdf' builds model ",
                                              gantry.hash, ", not model_hash ", arm.hash));
    // The same inline in a check.
    v1::CheckAnglesRequest check;
    check.mutable_context()->set_model_hash(arm.hash);
    check.mutable_context()->set_scene_hash(scene::SceneHash(scene::Scene()));
    RobotPackageToProto(*gantry.package, check.mutable_context()->mutable_model());
    check.mutable_context()->set_model_padding_m(gantry.fcl.padding_m);
    for (int j = 0; j < gantry.robot->num_positions(); ++j) check.add_positions(0);
    v1::CheckResponse checked;
    const grpc::Status inline_status = stub->CheckAngles(Context().get(), check, &checked);
    EXPECT_EQ(inline_status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_THAT(inline_status.error_message(),
                HasSubstr(absl::StrCat("context.model: model package 'gantry.urdf' builds model ",
                                       gantry.hash, ", not model_hash ", arm.hash)));
  }
  // A URDF that does not parse.
  {
    v1::RegisterModelRequest request;
    model::RobotPackage bad = *gantry.package;
    bad.urdf_xml = "<robot name='broken'><link name='a'><joint></robot>";
    RobotPackageToProto(bad, request.mutable_package());
    v1::RegisterModelResponse response;
    const grpc::Status s = stub->RegisterModel(Context().get(), request, &response);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_THAT(s.error_message(),
                HasSubstr("model package does not build: gantry.urdf: malformed URDF"));
  }
  // A package over the bytes bound: the gantry with a hand of 180 x 180 quads (3.1 MiB of STL).
  {
    const std::string urdf = WriteGantry(::testing::TempDir() + "/gantry3_big", 180);
    absl::StatusOr<model::RobotPackage> big = model::ReadRobotPackage(urdf);
    ASSERT_TRUE(big.ok()) << big.status();
    v1::RegisterModelRequest request;
    RobotPackageToProto(*big, request.mutable_package());
    v1::RegisterModelResponse response;
    const grpc::Status s = stub->RegisterModel(Context().get(), request, &response);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
    EXPECT_THAT(s.error_message(),
                HasSubstr(absl::StrCat("model package 'gantry.urdf' has ", big->ByteSize(),
                                       " bytes, over the bound max_model_bytes = 1048576")));
    // Built and refused: the other model (registered and inline) and the bad URDF; the big
    // package was refused before any build.
    EXPECT_EQ(Metric(**pod, "vrc_collisiond_model_builds_total"), 3);
  }
  // A package under the bytes bound whose model is over the triangle bound: a 60 x 60 hand.
  {
    const std::string urdf = WriteGantry(::testing::TempDir() + "/gantry3_fine", 60);
    absl::StatusOr<model::RobotPackage> fine = model::ReadRobotPackage(urdf);
    ASSERT_TRUE(fine.ok()) << fine.status();
    ASSERT_LT(fine->ByteSize(), 1u << 20);
    v1::RegisterModelRequest request;
    RobotPackageToProto(*fine, request.mutable_package());
    v1::RegisterModelResponse response;
    const grpc::Status s = stub->RegisterModel(Context().get(), request, &response);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
    EXPECT_THAT(s.error_message(),
                HasSubstr("collision triangles, over the bound max_model_triangles = 5000"));
  }
  EXPECT_EQ(Metric(**pod, "vrc_collisiond_models_cached"), models_before);
  {
    absl::StatusOr<std::string> page = metrics::HttpGet((*pod)->metrics_address(), "/metrics");
    ASSERT_TRUE(page.ok());
    EXPECT_THAT(*page,
                HasSubstr("vrc_collisiond_models_refused_total{bound=\"max_model_bytes\"} 1"));
    EXPECT_THAT(*page,
                HasSubstr("vrc_collisiond_models_refused_total{bound=\"max_model_triangles\"} 1"));
  }

  // A model-less pod has no model to describe until named; a model it lacks is NOT_FOUND; a
  // planner without a package to send refuses it by name.
  v1::ModelInfo info;
  EXPECT_EQ(stub->GetModelInfo(Context().get(), {}, &info).error_code(),
            grpc::StatusCode::INVALID_ARGUMENT);
  v1::GetModelInfoRequest named;
  named.set_model_hash(gantry.hash);
  const grpc::Status missing = stub->GetModelInfo(Context().get(), named, &info);
  EXPECT_EQ(missing.error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_EQ(missing.error_message(), absl::StrCat("model ", gantry.hash, " not registered"));
  auto refused = rpc::CollisionPods::Connect("ipv4:" + (*pod)->address(), gantry.hash);
  EXPECT_EQ(refused.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(refused.status().message(), HasSubstr("was started with no robot (--robot none)"));

  // The good package registers, once; then the pod describes it.
  v1::RegisterModelRequest good;
  RobotPackageToProto(*gantry.package, good.mutable_package());
  good.set_padding_m(gantry.fcl.padding_m);
  for (bool cached : {false, true}) {
    v1::RegisterModelResponse response;
    ASSERT_TRUE(stub->RegisterModel(Context().get(), good, &response).ok());
    EXPECT_EQ(response.model_hash(), gantry.hash);
    EXPECT_EQ(response.already_cached(), cached);
  }
  ASSERT_TRUE(stub->GetModelInfo(Context().get(), named, &info).ok());
  EXPECT_EQ(info.robot_name(), "gantry3");
  EXPECT_EQ(Metric(**pod, "vrc_collisiond_models_cached"), 1);

  // Scenes are registered for a model: the one named, none on a pod started with none.
  v1::RegisterSceneRequest scene;
  SceneToProto(gantry.scene, scene.mutable_scene());
  v1::RegisterSceneResponse registered;
  EXPECT_EQ(stub->RegisterScene(Context().get(), scene, &registered).error_code(),
            grpc::StatusCode::INVALID_ARGUMENT);
  scene.set_model_hash(arm.hash);
  EXPECT_EQ(stub->RegisterScene(Context().get(), scene, &registered).error_code(),
            grpc::StatusCode::NOT_FOUND);
  scene.set_model_hash(gantry.hash);
  ASSERT_TRUE(stub->RegisterScene(Context().get(), scene, &registered).ok());
  EXPECT_EQ(registered.scene_hash(), scene::SceneHash(gantry.scene));
  v1::CheckAnglesRequest check;
  check.mutable_context()->set_model_hash(gantry.hash);
  check.mutable_context()->set_scene_hash(registered.scene_hash());
  for (int j = 0; j < gantry.robot->num_positions(); ++j) check.add_positions(0);
  v1::CheckResponse checked;
  ASSERT_TRUE(stub->CheckAngles(Context().get(), check, &checked).ok());
  EXPECT_EQ(checked.free(), *Local(gantry)->IsConfigurationFree(Eigen::VectorXd::Zero(3)));
}

// The real planner (--collision batch) on a pod started with no robot: it sends its robot with the
// first check, and `hmi plan --planner` gives what `hmi plan --local` gives.
TEST_F(CollisiondModelsTest, PlannerSendsItsRobotToAModelLessPod) {
  absl::StatusOr<std::unique_ptr<testing::ServiceProcess>> pod = StartModelLessPod();
  ASSERT_TRUE(pod.ok()) << pod.status();
  absl::StatusOr<std::unique_ptr<testing::ServiceProcess>> planner = testing::ServiceProcess::Start(
      testing::Bin("planner"),
      {"--plaintext", "--listen", "127.0.0.1:0", "--metrics-listen", "none", "--collision", "batch",
       "--collision-target", "ipv4:" + (*pod)->address()});
  ASSERT_TRUE(planner.ok()) << planner.status();
  // hmi status: the pod has no start model and holds none of the planner's yet; that is fine.
  const std::string status = testing::Bin("hmi") + " status --planner " + (*planner)->address() +
                             " --collisiond ipv4:" + (*pod)->address();
  const testing::ExecResult before = testing::Exec(status);
  EXPECT_EQ(before.exit_code, 0) << before.out;
  EXPECT_THAT(before.out, HasSubstr("SERVING  robot none (serves the models clients "
                                    "send)  holds 0 of the 1 planner models"));
  const std::string flags = " --scenario pick-place --type rrt --seed 4 --json";
  const testing::ExecResult remote = testing::Exec(testing::Bin("hmi") + " plan --planner " +
                                                   (*planner)->address() + flags + " 2>/dev/null");
  ASSERT_EQ(remote.exit_code, 0) << remote.out;
  const testing::ExecResult local =
      testing::Exec(testing::Bin("hmi") + " plan --local" + flags + " 2>/dev/null");
  ASSERT_EQ(local.exit_code, 0) << local.out;
  // The JSON's plan fields, compared as text: tree size, CD queries and every waypoint.
  for (const std::string key : {"\"tree_size\"", "\"collision_queries\"", "\"waypoints\""}) {
    const auto field = [&key](const std::string& json) {
      const size_t at = json.find(key);
      return at == std::string::npos ? std::string("missing")
                                     : json.substr(at, json.find_first_of(",}", at) - at);
    };
    EXPECT_NE(field(local.out), "missing") << key;
    EXPECT_EQ(field(remote.out), field(local.out)) << key;
  }
  EXPECT_EQ(Metric(**pod, "vrc_collisiond_model_builds_total"), 1);
  EXPECT_EQ(Metric(**pod, "vrc_collisiond_models_cached"), 1);
  // After the plan the pod holds the planner's model.
  const testing::ExecResult after = testing::Exec(status);
  EXPECT_EQ(after.exit_code, 0) << after.out;
  EXPECT_THAT(after.out, HasSubstr("holds 1 of the 1 planner models"));
}

// What a first check costs when the pod lacks the model (the package inline, built on the pod)
// against a check of the cached model: printed for the README, not asserted.
TEST_F(CollisiondModelsTest, FirstCheckWithTheModelInlineCostsItsBuildOnce) {
  for (const Robot& r : *robots_) {
    absl::StatusOr<std::unique_ptr<testing::ServiceProcess>> pod = StartModelLessPod();
    ASSERT_TRUE(pod.ok()) << pod.status();
    rpc::RemoteOptions options;
    options.mode = rpc::RemoteMode::kBatch;
    const Eigen::MatrixXd q = Samples(*r.robot, 64, 9);
    double seconds[2];
    uint64_t bytes[2];
    for (int k = 0; k < 2; ++k) {
      auto remote = Remote(r, "ipv4:" + (*pod)->address(), options);
      ASSERT_NE(remote, nullptr);
      const auto t0 = std::chrono::steady_clock::now();
      ASSERT_TRUE(remote->AreConfigurationsFree(q).ok());
      seconds[k] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      bytes[k] = remote->transport_stats().bytes_sent;
      EXPECT_EQ(remote->transport_stats().retries, k == 0 ? 1u : 0u);
    }
    std::printf(
        "MEASURE %s: package %llu bytes (%zu meshes); first check of 64 configurations with the "
        "model inline %.3f s, %llu bytes sent; same check on the cached model %.4f s, %llu bytes\n",
        r.label.c_str(), static_cast<unsigned long long>(r.package->ByteSize()),
        r.package->meshes.size(), seconds[0], static_cast<unsigned long long>(bytes[0]), seconds[1],
        static_cast<unsigned long long>(bytes[1]));
    EXPECT_GT(bytes[0], r.package->ByteSize());
    EXPECT_LT(bytes[1], bytes[0]);
  }
}

}  // namespace
}  // namespace vrc
