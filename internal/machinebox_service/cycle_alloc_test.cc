// The machine box's cycle allocates nothing in steady state (issue 16): the real cycle code (the
// motion controller, the PowerCube DriveGroup, the virtual CAN bus with simulated modules, the
// metrics observer, the event queue of an RPC handler watching the motion) counted by this
// binary's own malloc, which wraps glibc's. An allocation on the
// cycle thread can wait for the allocator's lock or for the kernel (a page fault, mmap), and the
// modules' 100 ms watchdog does not wait.
//
// Counted: malloc, calloc, realloc and the aligned forms (operator new and Eigen both come here),
// and free, on the counting thread only. Under a sanitizer (which brings its own malloc) the tests
// skip.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <malloc.h>

#include <array>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <memory>
#include <string>
#include <thread>

#include "internal/canbus/counting_bus.h"
#include "internal/canbus/virtual_bus.h"
#include "internal/common/check.h"
#include "internal/drives/powercube_group.h"
#include "internal/drives/simulated_powercube.h"
#include "internal/interpolation/ptp.h"
#include "internal/machine/machine_metrics.h"
#include "internal/machine/motion_controller.h"
#include "internal/machinebox_service/event_queue.h"
#include "prometheus/registry.h"

#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define VRC_ALLOC_HOOKS 0
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer) || \
    __has_feature(memory_sanitizer)
#define VRC_ALLOC_HOOKS 0
#endif
#endif
#ifndef VRC_ALLOC_HOOKS
#define VRC_ALLOC_HOOKS 1
#endif

namespace {

std::atomic<int64_t> g_allocations{0};
std::atomic<int64_t> g_frees{0};
// Set on the thread whose heap use is counted (static TLS of the executable: reading it from
// malloc allocates nothing).
thread_local bool t_counting = false;

void CountAllocation() {
  if (t_counting) g_allocations.fetch_add(1, std::memory_order_relaxed);
}

}  // namespace

#if VRC_ALLOC_HOOKS
extern "C" {
void* __libc_malloc(size_t size);
void* __libc_calloc(size_t count, size_t size);
void* __libc_realloc(void* p, size_t size);
void* __libc_memalign(size_t alignment, size_t size);
void __libc_free(void* p);

void* malloc(size_t size) {
  CountAllocation();
  return __libc_malloc(size);
}
void* calloc(size_t count, size_t size) {
  CountAllocation();
  return __libc_calloc(count, size);
}
void* realloc(void* p, size_t size) {
  CountAllocation();
  return __libc_realloc(p, size);
}
void* memalign(size_t alignment, size_t size) {
  CountAllocation();
  return __libc_memalign(alignment, size);
}
void* aligned_alloc(size_t alignment, size_t size) {
  CountAllocation();
  return __libc_memalign(alignment, size);
}
int posix_memalign(void** out, size_t alignment, size_t size) {
  CountAllocation();
  *out = __libc_memalign(alignment, size);
  return *out == nullptr ? ENOMEM : 0;
}
void free(void* p) {
  if (p != nullptr && t_counting) g_frees.fetch_add(1, std::memory_order_relaxed);
  __libc_free(p);
}
}  // extern "C"
#endif

namespace vrc::machine {
namespace {

using std::chrono::milliseconds;

// Heap calls made on this thread while it lives.
class CountHere {
 public:
  CountHere() : allocations_(g_allocations.load()), frees_(g_frees.load()) { t_counting = true; }
  ~CountHere() { t_counting = false; }
  int64_t allocations() const { return g_allocations.load() - allocations_; }
  int64_t frees() const { return g_frees.load() - frees_; }

 private:
  const int64_t allocations_;
  const int64_t frees_;
};

// Which cycles changed the box's state (a state change allocates its reason): those are not
// steady state.
class ChangeMarker final : public MachineObserver {
 public:
  void OnStateChange(MachineState, MachineState, const std::string&) override { changed_ = true; }
  // True when a state change was dispatched since the last call.
  bool TakeChanged() { return std::exchange(changed_, false); }

 private:
  bool changed_ = false;
};

constexpr int kModules = 6;

// The box's cycle code on simulated PowerCube modules behind the virtual bus, as `machinebox
// --can virtual` builds it, with its metrics observer.
class CycleRig {
 public:
  explicit CycleRig(Clock& clock, absl::Duration cycle = absl::Milliseconds(25)) {
    std::vector<drives::SimulatedPowerCubeConfig> modules(kModules);
    for (int i = 0; i < kModules; ++i) {
      modules[static_cast<size_t>(i)].id = i + 1;
      modules[static_cast<size_t>(i)].limits = {-2.0, 2.0, 1.5, 6.0};
      modules[static_cast<size_t>(i)].homed = true;
    }
    absl::StatusOr<std::unique_ptr<drives::SimulatedArm>> arm =
        drives::SimulatedArm::Create(bus_, clock, modules);
    VRC_CHECK(arm.ok()) << arm.status();
    arm_ = *std::move(arm);
    counting_ = std::make_unique<canbus::CountingBus>(bus_.Attach());
    drives::PowerCubeGroupOptions options;
    for (int i = 0; i < kModules; ++i) options.module_ids.push_back(i + 1);
    absl::StatusOr<std::unique_ptr<drives::PowerCubeGroup>> group =
        drives::PowerCubeGroup::Create(*counting_, clock, options);
    VRC_CHECK(group.ok()) << group.status();
    group_ = *std::move(group);
    MachineConfig config;
    config.cycle_period = cycle;
    config.joints.resize(kModules);
    for (size_t j = 0; j < static_cast<size_t>(kModules); ++j) {
      config.joints[j].name = "joint_" + std::to_string(j + 1) + "_with_a_long_name";
      config.joints[j].module_index = static_cast<int>(j);
      config.joints[j].module_id = static_cast<int>(j) + 1;
      config.joints[j].limits = {-1.8, 1.8, 1.0, 3.0};
    }
    absl::StatusOr<std::unique_ptr<MotionController>> c =
        MotionController::Create(config, *group_, clock);
    VRC_CHECK(c.ok()) << c.status();
    controller_ = *std::move(c);
    metrics_ = std::make_unique<MachineMetrics>(registry_, *controller_, *counting_, nullptr);
    controller_->AddObserver(metrics_.get());
    controller_->AddObserver(&changes_);
    // What an ExecuteTrajectory or StreamSetpoints call registers while it watches the motion.
    queue_ = std::make_unique<rpc::MachineEventQueue>(*controller_, 1024);
    absl::StatusOr<LeaseToken> token = controller_->AcquireControl("alloc-test");
    VRC_CHECK(token.ok()) << token.status();
    token_ = *token;
  }
  ~CycleRig() {
    controller_->Shutdown();
    controller_->RemoveObserver(metrics_.get());
    controller_->RemoveObserver(&changes_);
  }

  Eigen::VectorXd Measured() const {
    const std::vector<double> m = controller_->status().measured;
    return Eigen::Map<const Eigen::VectorXd>(m.data(), static_cast<Eigen::Index>(m.size()));
  }
  interpolation::Trajectory Ptp(const Eigen::VectorXd& to) const {
    interpolation::TimingOptions options;
    options.cycle_s = absl::ToDoubleSeconds(controller_->config().cycle_period);
    absl::StatusOr<interpolation::Trajectory> t =
        interpolation::PlanPtp(controller_->limits(), {}, Measured(), to, options);
    VRC_CHECK(t.ok()) << t.status();
    return *t;
  }

  MotionController& controller() { return *controller_; }
  const LeaseToken& token() const { return token_; }
  ChangeMarker& changes() { return changes_; }
  // The handler's side: takes every queued event, as the call's loop does between cycles.
  int DrainQueue() {
    int n = 0;
    while (queue_->Pop(std::chrono::milliseconds(0), &reader_event_)) ++n;
    return n;
  }
  int queued() const { return queue_->queued(); }
  // The same on a thread of its own, as the handler's, until `stop`.
  void ReadQueueUntil(const std::atomic<bool>& stop) {
    while (!stop.load()) queue_->Pop(std::chrono::milliseconds(50), &reader_event_);
  }

 private:
  canbus::VirtualBus bus_;
  std::unique_ptr<drives::SimulatedArm> arm_;
  std::unique_ptr<canbus::CountingBus> counting_;
  std::unique_ptr<drives::PowerCubeGroup> group_;
  std::unique_ptr<MotionController> controller_;
  prometheus::Registry registry_;
  std::unique_ptr<MachineMetrics> metrics_;
  ChangeMarker changes_;
  std::unique_ptr<rpc::MachineEventQueue> queue_;
  rpc::MachineEventQueue::Event reader_event_;
  LeaseToken token_;
};

// What a run of cycles cost the heap: in the steady ones (no state change dispatched) and in all.
struct HeapUse {
  int steady_cycles = 0;
  int64_t steady_allocations = 0;
  int64_t steady_frees = 0;
  int64_t all_allocations = 0;
};

class CycleAllocationTest : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!VRC_ALLOC_HOOKS) GTEST_SKIP() << "a sanitizer replaces malloc: heap use is not counted";
  }

  // Runs cycles on the fake clock until `done` (checked after each) or max cycles, counting the
  // heap calls inside each RunCycle; `between` runs before each cycle, uncounted (a client's
  // commands).
  // `drain`: the handler's queue is read between cycles (false: a reader that does not keep up).
  template <typename Done, typename Between>
  HeapUse Run(CycleRig& rig, int max_cycles, Done done, Between between, bool drain = true) {
    HeapUse use;
    for (int i = 0; i < max_cycles; ++i) {
      between(i);
      if (drain) rig.DrainQueue();
      int64_t allocations = 0, frees = 0;
      MachineState state = MachineState::kIdle;
      {
        CountHere count;
        state = rig.controller().RunCycle().state;
        allocations = count.allocations();
        frees = count.frees();
      }
      clock_.Advance(milliseconds(25));
      use.all_allocations += allocations;
      if (!rig.changes().TakeChanged()) {
        ++use.steady_cycles;
        use.steady_allocations += allocations;
        use.steady_frees += frees;
      }
      if (done(state)) break;
    }
    return use;
  }

  FakeClock clock_;
};

Eigen::VectorXd Goal(double a) {
  Eigen::VectorXd q(kModules);
  for (Eigen::Index j = 0; j < kModules; ++j) q[j] = a * (j % 2 == 0 ? 1 : -1) * (1 + 0.1 * j);
  return q;
}

// The counting itself: a heap call on the counting thread is seen, and the value forms of the
// player's and the brake's calls (what the cycle used before) allocate where the cycle's forms do
// not.
TEST_F(CycleAllocationTest, TheHooksSeeHeapCalls) {
  {
    CountHere count;
    auto p = std::make_unique<int>(7);
    EXPECT_EQ(count.allocations(), 1);
  }
  const std::vector<model::JointLimits> limits(2, model::JointLimits{-2, 2, 1, 2});
  interpolation::TimingOptions options;
  absl::StatusOr<interpolation::Trajectory> t = interpolation::PlanPtp(
      limits, {"a", "b"}, Eigen::Vector2d(0, 0), Eigen::Vector2d(1, -1), options);
  ASSERT_TRUE(t.ok()) << t.status();
  TrajectoryPlayer player(*t, limits, options.cycle_s, 1.0);
  Eigen::VectorXd q(2);
  player.Next(1.0, &q);
  {
    CountHere count;
    const Eigen::VectorXd by_value = player.Next(1.0);
    EXPECT_GE(count.allocations(), 1);
  }
  {
    CountHere count;
    player.Next(1.0, &q);
    const CommandHistory history{q, Eigen::Vector2d(0.5, -0.5)};
    EXPECT_EQ(count.allocations(), 2);  // the history's two vectors, made here
    BrakeStepInto(history, limits, options.cycle_s, &q);
    EXPECT_EQ(count.allocations(), 2);
  }
}

TEST_F(CycleAllocationTest, IdleAndTrajectoryCyclesAllocateNothing) {
  CycleRig rig(clock_);
  auto never = [](MachineState) { return false; };
  auto nothing = [](int) {};
  // Warm-up: idle cycles and one whole trajectory (the buses' and observers' first use).
  Run(rig, 20, never, nothing);
  ASSERT_TRUE(rig.controller().ExecuteTrajectory(rig.token(), rig.Ptp(Goal(0.6))).ok());
  auto idle = [](MachineState s) { return s == MachineState::kIdle; };
  Run(rig, 2000, idle, nothing);
  ASSERT_EQ(rig.controller().status().state, MachineState::kIdle);

  const HeapUse idle_use = Run(rig, 50, never, nothing);
  EXPECT_EQ(idle_use.steady_cycles, 50);
  EXPECT_EQ(idle_use.steady_allocations, 0);
  EXPECT_EQ(idle_use.steady_frees, 0);

  // A trajectory, with a speed override change half way (the time-scale search) and a pause.
  ASSERT_TRUE(rig.controller().ExecuteTrajectory(rig.token(), rig.Ptp(Goal(-0.5))).ok());
  auto commands = [&](int i) {
    if (i == 20) {
      ASSERT_TRUE(rig.controller().SetSpeedOverride(rig.token(), 40).ok());
    }
    if (i == 40) {
      ASSERT_TRUE(rig.controller().Pause(rig.token()).ok());
    }
    if (i == 60) {
      ASSERT_TRUE(rig.controller().Resume(rig.token()).ok());
    }
  };
  const HeapUse trajectory = Run(rig, 4000, idle, commands);
  ASSERT_EQ(rig.controller().status().state, MachineState::kIdle);
  std::printf(
      "trajectory: %d steady cycles, %lld allocations, %lld frees; %lld allocations in "
      "all cycles (state changes included)\n",
      trajectory.steady_cycles, static_cast<long long>(trajectory.steady_allocations),
      static_cast<long long>(trajectory.steady_frees),
      static_cast<long long>(trajectory.all_allocations));
  EXPECT_GT(trajectory.steady_cycles, 100);
  EXPECT_EQ(trajectory.steady_allocations, 0);
  EXPECT_EQ(trajectory.steady_frees, 0);
  EXPECT_EQ(rig.controller().stats().trajectories_completed, 2);
}

// A handler that does not read (a slow client): its queue grows to its bound once, then drops the
// oldest feedback each cycle, and the cycle still allocates nothing.
TEST_F(CycleAllocationTest, ASlowReaderCostsTheCycleNothingOnceItsQueueIsFull) {
  CycleRig rig(clock_);
  auto never = [](MachineState) { return false; };
  auto nothing = [](int) {};
  Run(rig, 1100, never, nothing, /*drain=*/false);
  EXPECT_EQ(rig.queued(), 1024);
  const HeapUse full = Run(rig, 200, never, nothing, /*drain=*/false);
  EXPECT_EQ(rig.queued(), 1024);
  EXPECT_EQ(full.steady_cycles, 200);
  EXPECT_EQ(full.steady_allocations, 0);
  EXPECT_EQ(full.steady_frees, 0);
  EXPECT_EQ(rig.DrainQueue(), 1024);
}

TEST_F(CycleAllocationTest, StreamCyclesAllocateNothing) {
  CycleRig rig(clock_);
  const Eigen::VectorXd start = rig.Measured();
  // A smooth stream: each joint follows 0.2 (1 - cos) over 4 s, sent 3 slots ahead.
  constexpr int kLead = 3, kSetpoints = 240;
  auto setpoint = [&](int k) {
    const double s = 0.1 * (1 - std::cos(2 * M_PI * k / kSetpoints));
    std::vector<double> q(kModules);
    for (int j = 0; j < kModules; ++j) q[static_cast<size_t>(j)] = start[j] + s * (j % 2 ? -1 : 1);
    return q;
  };
  auto stream_once = [&](int first_sequence) {
    EXPECT_TRUE(rig.controller().OpenStream(rig.token()).ok());
    int pushed = 0;
    auto push_ahead = [&](int i) {
      while (pushed < kSetpoints && pushed <= i + kLead) {
        absl::StatusOr<PushOutcome> o = rig.controller().PushSetpoint(
            rig.token(), first_sequence + pushed, setpoint(pushed), clock_.Now());
        ASSERT_TRUE(o.ok()) << o.status();
        ++pushed;
      }
      if (pushed == kSetpoints && rig.controller().status().stream_open) {
        (void)rig.controller().CloseStream(rig.token());
      }
    };
    return Run(
        rig, 1000, [](MachineState s) { return s == MachineState::kIdle; }, push_ahead);
  };
  stream_once(0);  // warm-up
  ASSERT_EQ(rig.controller().status().state, MachineState::kIdle);
  const HeapUse stream = stream_once(1000);
  ASSERT_EQ(rig.controller().status().state, MachineState::kIdle);
  std::printf("stream: %d steady cycles, %lld allocations, %lld frees; %lld in all cycles\n",
              stream.steady_cycles, static_cast<long long>(stream.steady_allocations),
              static_cast<long long>(stream.steady_frees),
              static_cast<long long>(stream.all_allocations));
  EXPECT_GT(stream.steady_cycles, kSetpoints - 10);
  EXPECT_EQ(stream.steady_allocations, 0);
  EXPECT_EQ(stream.steady_frees, 0);
  EXPECT_EQ(rig.controller().stats().stream_setpoints_played, 2 * kSetpoints);
  EXPECT_EQ(rig.controller().stats().late_setpoints, 0);
}

// Counts on the cycle thread itself (Start(), the real schedule and clock): an observer turns the
// counting on there and notes the count after each cycle.
class CycleThreadCounter final : public MachineObserver {
 public:
  static constexpr int kMaxCycles = 4096;
  void OnCycle(const CycleFeedback& f) override {
    if (!t_counting) t_counting = true;  // from now on, this thread's heap calls count
    const int k = cycles_.load();
    if (k >= kMaxCycles) return;
    at_[static_cast<size_t>(k)] = g_allocations.load();
    steady_[static_cast<size_t>(k)] = !std::exchange(changed_, false);
    state_[static_cast<size_t>(k)] = f.state;
    cycles_.store(k + 1);
  }
  void OnStateChange(MachineState, MachineState, const std::string&) override { changed_ = true; }

  int cycles() const { return cycles_.load(); }
  // Allocations during cycles [from, to) that dispatched no state change and ran `state`.
  int64_t SteadyAllocations(int from, int to, MachineState state, int* counted) const {
    int64_t sum = 0;
    *counted = 0;
    for (int k = std::max(from, 1); k < to && k < cycles(); ++k) {
      const auto i = static_cast<size_t>(k);
      if (!steady_[i] || state_[i] != state || state_[i - 1] != state) continue;
      sum += at_[i] - at_[i - 1];
      ++*counted;
    }
    return sum;
  }

 private:
  std::atomic<int> cycles_{0};
  bool changed_ = false;  // cycle thread only
  std::array<int64_t, kMaxCycles> at_{};
  std::array<bool, kMaxCycles> steady_{};
  std::array<MachineState, kMaxCycles> state_{};
};

TEST_F(CycleAllocationTest, TheCycleThreadAllocatesNothingWhilePlaying) {
  SteadyClock clock;
  CycleRig rig(clock, absl::Milliseconds(10));
  CycleThreadCounter counter;
  rig.controller().AddObserver(&counter);
  std::atomic<bool> stop_reading{false};
  std::thread handler([&] { rig.ReadQueueUntil(stop_reading); });
  ASSERT_TRUE(rig.controller().Start().ok());
  auto wait_for = [&](int cycles) {
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(30);
    while (counter.cycles() < cycles && std::chrono::steady_clock::now() < until) {
      std::this_thread::sleep_for(milliseconds(5));
    }
  };
  wait_for(30);
  ASSERT_TRUE(rig.controller().ExecuteTrajectory(rig.token(), rig.Ptp(Goal(0.4))).ok());
  const int started = counter.cycles();
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  while (rig.controller().status().state != MachineState::kIdle &&
         std::chrono::steady_clock::now() < until) {
    std::this_thread::sleep_for(milliseconds(5));
  }
  const int ended = counter.cycles();
  wait_for(ended + 30);
  rig.controller().Shutdown();
  rig.controller().RemoveObserver(&counter);
  stop_reading.store(true);
  handler.join();
  int trajectory_cycles = 0, idle_cycles = 0;
  const int64_t trajectory =
      counter.SteadyAllocations(started, ended, MachineState::kTrajectory, &trajectory_cycles);
  const int64_t idle =
      counter.SteadyAllocations(ended, counter.cycles(), MachineState::kIdle, &idle_cycles);
  std::printf("cycle thread: %d trajectory cycles, %lld allocations; %d idle cycles, %lld\n",
              trajectory_cycles, static_cast<long long>(trajectory), idle_cycles,
              static_cast<long long>(idle));
  EXPECT_GT(trajectory_cycles, 50);
  EXPECT_EQ(trajectory, 0);
  EXPECT_GT(idle_cycles, 10);
  EXPECT_EQ(idle, 0);
}

}  // namespace
}  // namespace vrc::machine
