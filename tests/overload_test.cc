// Overload (issue 14, item 6): more concurrent clients than a server has workers, on loopback,
// bounded in time. A collisiond pod with one worker and a bound on the checks that may wait
// (--max-waiting-checks) serves what it can and refuses the rest at once with RESOURCE_EXHAUSTED
// "collisiond overloaded: ..." (counted in vrc_collisiond_checks_shed_total), never letting a call
// wait until its deadline; its memory stays bounded; and every verdict it serves is the
// in-process checker's. The planner does the same with --max-concurrent-plans. Each level prints
// one row (rate served, p99 of the served calls, refusals, peak RSS) for the README.
#include <gmock/gmock.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/str_cat.h"
#include "internal/collision/allowed_collision_matrix.h"
#include "internal/collision/fcl_checker.h"
#include "internal/common/rng.h"
#include "internal/metrics/http_get.h"
#include "internal/testing/service_process.h"
#include "tests/pick_place_pods.h"
#include "vrc/v1/collision.grpc.pb.h"
#include "vrc/v1/planner.grpc.pb.h"

namespace vrc {
namespace {

using ::testing::HasSubstr;
using Clock = std::chrono::steady_clock;

double MetricValue(const std::string& address, const std::string& sample) {
  absl::StatusOr<std::string> page = metrics::HttpGet(address, "/metrics");
  if (!page.ok()) return -1;
  const size_t at = page->find("\n" + sample + " ");
  if (at == std::string::npos) return -1;
  return std::stod(page->substr(at + sample.size() + 2));
}

double Percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<size_t>(p * static_cast<double>(v.size())))];
}

TEST(Overload, CollisiondShedsWhatItCannotServeAtOnceAndServesTheRestRight) {
  absl::StatusOr<cli::Problem> problem = testing::LoadPickPlace();
  ASSERT_TRUE(problem.ok()) << problem.status();
  const collision::AllowedCollisionMatrix acm =
      collision::ComputeAllowedCollisionMatrix(*problem->robot, {});
  collision::FclOptions fcl;
  fcl.acm = acm;
  const std::string model_hash = collision::CollisionModelHash(*problem->robot, 0, acm);

  constexpr int kWaiting = 4;
  absl::StatusOr<std::unique_ptr<testing::ServiceProcess>> pod = testing::ServiceProcess::Start(
      testing::Bin("collisiond"),
      {"--plaintext", "--listen", "127.0.0.1:0", "--metrics-listen", "127.0.0.1:0", "--threads",
       "1", "--max-waiting-checks", absl::StrCat(kWaiting), "--robot", problem->robot_urdf,
       "--tip-link", problem->tip_link});
  ASSERT_TRUE(pod.ok()) << pod.status();
  auto channel = grpc::CreateChannel((*pod)->address(), grpc::InsecureChannelCredentials());
  auto stub = v1::CollisionService::NewStub(channel);

  // The scene, registered once; then batches of 64 random configurations with their local
  // verdicts.
  std::string scene_hash;
  {
    v1::RegisterSceneRequest request;
    *request.mutable_scene() = v1::Scene();
    grpc::ClientContext context;
    v1::RegisterSceneResponse response;
    ASSERT_TRUE(stub->RegisterScene(&context, request, &response).ok());
    scene_hash = response.scene_hash();
  }
  // Self-collision only (the empty scene): the local checker of the empty scene decides.
  absl::StatusOr<std::unique_ptr<collision::FclCollisionChecker>> empty =
      collision::FclCollisionChecker::Create(*problem->robot, scene::Scene(), fcl);
  ASSERT_TRUE(empty.ok());
  constexpr int kBatches = 32, kPerBatch = 64;
  const int n = problem->robot->num_positions();
  Rng rng(7);
  std::vector<v1::CheckBatchRequest> batches(kBatches);
  std::vector<std::vector<bool>> expected(kBatches);
  for (int b = 0; b < kBatches; ++b) {
    v1::CheckBatchRequest& r = batches[b];
    r.mutable_context()->set_model_hash(model_hash);
    r.mutable_context()->set_scene_hash(scene_hash);
    r.set_mode(v1::CheckBatchRequest::MODE_ALL);
    r.set_num_joints(n);
    for (int k = 0; k < kPerBatch; ++k) {
      Eigen::VectorXd q(n);
      for (int j = 0; j < n; ++j) {
        q[j] = rng.Uniform(problem->robot->limits()[j].lower, problem->robot->limits()[j].upper);
      }
      for (int j = 0; j < n; ++j) r.add_positions(q[j]);
      expected[b].push_back(*(*empty)->IsConfigurationFree(q));
    }
  }

  std::printf(
      "| clients | served/s | p99 served [ms] | refused | refused p99 [ms] | peak RSS [MB] |\n");
  for (int clients : {2, 8, 32}) {
    std::atomic<int> served{0}, refused{0}, wrong{0}, other{0};
    std::vector<std::vector<double>> served_ms(clients), refused_ms(clients);
    std::vector<std::string> other_errors(clients);
    const auto until = Clock::now() + std::chrono::seconds(2);
    std::vector<std::thread> threads;
    for (int c = 0; c < clients; ++c) {
      threads.emplace_back([&, c] {
        for (int i = c; Clock::now() < until; i += clients) {
          const int b = i % kBatches;
          grpc::ClientContext context;
          context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
          v1::CheckBatchResponse response;
          const auto t0 = Clock::now();
          const grpc::Status s = stub->CheckBatch(&context, batches[b], &response);
          const double ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
          if (s.ok()) {
            ++served;
            served_ms[c].push_back(ms);
            for (int k = 0; k < kPerBatch; ++k) {
              if (response.free(k) != expected[b][k]) ++wrong;
            }
          } else if (s.error_code() == grpc::StatusCode::RESOURCE_EXHAUSTED &&
                     s.error_message().rfind("collisiond overloaded: ", 0) == 0) {
            ++refused;
            refused_ms[c].push_back(ms);
          } else {
            ++other;
            other_errors[c] = s.error_message();
          }
        }
      });
    }
    for (std::thread& t : threads) t.join();
    std::vector<double> all_served, all_refused;
    for (int c = 0; c < clients; ++c) {
      all_served.insert(all_served.end(), served_ms[c].begin(), served_ms[c].end());
      all_refused.insert(all_refused.end(), refused_ms[c].begin(), refused_ms[c].end());
      EXPECT_EQ(other_errors[c], "") << "client " << c;
    }
    std::printf("| %d | %.0f | %.1f | %d | %.2f | %.0f |\n", clients, served.load() / 2.0,
                Percentile(all_served, 0.99), refused.load(), Percentile(all_refused, 0.99),
                testing::ProcStatusKb((*pod)->pid(), "VmHWM") / 1024.0);
    EXPECT_GT(served.load(), 0);
    EXPECT_EQ(wrong.load(), 0) << "a served verdict differs from the in-process checker's";
    EXPECT_EQ(other.load(), 0) << "a call ended otherwise (a deadline: it waited)";
    // One worker and kWaiting waiting places: more clients than that must see refusals.
    if (clients > kWaiting + 1) {
      EXPECT_GT(refused.load(), 0) << clients << " clients";
    }
  }
  EXPECT_GT(MetricValue((*pod)->metrics_address(), "vrc_collisiond_checks_shed_total"), 0);
  EXPECT_LT(testing::ProcStatusKb((*pod)->pid(), "VmHWM"), 512 * 1024)
      << "the manifests' memory limit";
}

TEST(Overload, PlannerRefusesPlansBeyondItsBoundAtOnce) {
  absl::StatusOr<std::unique_ptr<testing::ServiceProcess>> planner = testing::ServiceProcess::Start(
      testing::Bin("planner"),
      {"--plaintext", "--listen", "127.0.0.1:0", "--metrics-listen", "127.0.0.1:0", "--scenario",
       "pick-place", "--threads", "1", "--max-concurrent-plans", "2"});
  ASSERT_TRUE(planner.ok()) << planner.status();
  auto stub = v1::PlannerService::NewStub(
      grpc::CreateChannel((*planner)->address(), grpc::InsecureChannelCredentials()));
  // RRT plans of the pick-place move A -> B (about a second each here): 8 at once against a
  // bound of 2.
  absl::StatusOr<cli::Problem> problem = testing::LoadPickPlace();
  ASSERT_TRUE(problem.ok()) << problem.status();
  ASSERT_TRUE(problem->q_goal.has_value());
  v1::PlanRequest request;
  request.set_type(v1::PLANNING_TYPE_RRT);
  for (double v : problem->q_start) request.mutable_start()->add_values(v);
  for (double v : *problem->q_goal) request.mutable_goal_joints()->add_values(v);
  constexpr int kClients = 8;
  std::vector<grpc::Status> status(kClients);
  std::vector<double> seconds(kClients);
  std::vector<std::thread> threads;
  for (int c = 0; c < kClients; ++c) {
    threads.emplace_back([&, c] {
      v1::PlanRequest r = request;
      r.set_seed(static_cast<uint64_t>(c + 1));
      grpc::ClientContext context;
      context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
      v1::PlanResponse response;
      const auto t0 = Clock::now();
      status[c] = stub->Plan(&context, r, &response);
      seconds[c] = std::chrono::duration<double>(Clock::now() - t0).count();
    });
  }
  for (std::thread& t : threads) t.join();
  int ok = 0, shed = 0;
  for (int c = 0; c < kClients; ++c) {
    if (status[c].ok()) {
      ++ok;
    } else {
      EXPECT_EQ(status[c].error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED)
          << status[c].error_message();
      EXPECT_THAT(status[c].error_message(), HasSubstr("planner overloaded: 2 plans already"));
      ++shed;
    }
  }
  std::printf("planner, 8 concurrent plans, bound 2: %d served, %d refused\n", ok, shed);
  EXPECT_GE(ok, 2);
  EXPECT_GE(shed, 1);
  EXPECT_EQ(MetricValue((*planner)->metrics_address(),
                        "vrc_planner_plans_shed_total{robot=\"powercube6\"}"),
            shed);
}

}  // namespace
}  // namespace vrc
