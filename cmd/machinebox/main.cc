// machinebox: the daemon beside the robot. Drives the arm's modules on a CAN bus through the
// motion controller (internal/machine) and serves vrc.v1.MachineBoxService (plus health,
// reflection and Prometheus metrics). See --help for the flags.
//
// Exit codes: 0 after SIGTERM/SIGINT (the arm is brought to a controlled halt first); 1 when the
// drives cannot be brought up (silent modules, a bus that cannot carry the cycle, a failing
// start) or serving fails; 2 for bad usage or a robot that does not load.
#include <pthread.h>
#include <signal.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "internal/canbus/can_bus.h"
#include "internal/canbus/candump.h"
#include "internal/canbus/virtual_bus.h"
#include "internal/cli/flags.h"
#include "internal/cli/problem.h"
#include "internal/common/clock.h"
#include "internal/drives/powercube_group.h"
#include "internal/drives/simulated_powercube.h"
#include "internal/machine/machine_config.h"
#include "internal/machine/motion_controller.h"
#include "internal/machinebox_service/machinebox_service.h"
#include "internal/metrics/metrics.h"
#include "internal/model/robot_model.h"
#include "internal/rpc/server.h"
#include "internal/scene/scenario.h"
#include "prometheus/counter.h"
#include "prometheus/gauge.h"
#include "prometheus/histogram.h"
#include "prometheus/registry.h"
#include "vrc/v1/machinebox.grpc.pb.h"

namespace vrc {
namespace {

constexpr char kUsage[] =
    "machinebox [--listen HOST:PORT] [--metrics-listen HOST:PORT|none] "
    "[--can virtual|socketcan:IFNAME] [--can-log FILE] [--cycle-ms N] [--robot URDF] "
    "[--modules ID:OFFSET:SIGN,...] [--home] [--stall-cycles N] [--rt-priority N]\n"
    "        [--initial-joints q1,...]\n\n"
    "Drives the robot's modules (PowerCube protocol) on a CAN bus and serves\n"
    "vrc.v1.MachineBoxService. With --can virtual the arm is simulated on an in-process bus\n"
    "(modules with the robot's joint limits): the demo and the tests run on it.\n\n"
    "--modules maps the robot's joints, in joint order, to bus modules: one ID:OFFSET:SIGN per\n"
    "joint, comma separated, e.g. 1:0:1,2:0:-1,3:0.1:1,4:0:1,5:0:1,6:0:1; module position =\n"
    "SIGN * joint position + OFFSET (rad or m), SIGN is 1 or -1. Default: ids 1..n, offset 0,\n"
    "sign 1.\n"
    "At start the modules are discovered (the box refuses to start, exit 1, naming the silent\n"
    "ids), and on a real bus a cycle whose frames (per module: setpoint, its ack, two state\n"
    "queries and their answers; plus STARTMOVE and watchdog) do not fit in the cycle at\n"
    "1 Mbit/s is refused. SIGTERM: controlled halt, then exit 0.\n\n";

// --can virtual: the simulated modules' velocity and acceleration limits, as a factor of the
// robot's joint limits.
constexpr double kSimulatedDriveHeadroom = 1.2;

int Fail(int code, const absl::Status& status) {
  std::fprintf(stderr, "machinebox: %s\n", std::string(status.message()).c_str());
  return code;
}

struct ModuleMap {
  int id = 0;
  double offset = 0;
  double sign = 1;
};

// "--modules" (see kUsage); empty: ids 1..n. INVALID_ARGUMENT naming the entry.
absl::StatusOr<std::vector<ModuleMap>> ParseModules(const std::string& spec, int num_joints) {
  std::vector<ModuleMap> out;
  if (spec.empty()) {
    for (int j = 0; j < num_joints; ++j) out.push_back({j + 1, 0, 1});
    return out;
  }
  for (absl::string_view entry : absl::StrSplit(spec, ',')) {
    std::vector<absl::string_view> parts = absl::StrSplit(entry, ':');
    ModuleMap m;
    if (parts.size() != 3 || !absl::SimpleAtoi(parts[0], &m.id) ||
        !absl::SimpleAtod(parts[1], &m.offset) || !absl::SimpleAtod(parts[2], &m.sign)) {
      return absl::InvalidArgumentError(
          absl::StrCat("--modules entry '", entry, "' is not ID:OFFSET:SIGN"));
    }
    if (m.id < 1 || m.id > 31) {
      return absl::InvalidArgumentError(
          absl::StrCat("--modules entry '", entry, "': id ", m.id, " outside 1..31"));
    }
    if (m.sign != 1 && m.sign != -1) {
      return absl::InvalidArgumentError(
          absl::StrCat("--modules entry '", entry, "': sign ", m.sign, " must be 1 or -1"));
    }
    for (const ModuleMap& other : out) {
      if (other.id == m.id) {
        return absl::InvalidArgumentError(
            absl::StrCat("--modules: module id ", m.id, " is used twice"));
      }
    }
    out.push_back(m);
  }
  if (static_cast<int>(out.size()) != num_joints) {
    return absl::InvalidArgumentError(absl::StrCat(
        "--modules has ", out.size(), " entries but the robot has ", num_joints, " joints"));
  }
  return out;
}

// Counts the frames the box sends and the send errors, for the metrics.
class CountingBus final : public canbus::CanBus {
 public:
  explicit CountingBus(std::unique_ptr<canbus::CanBus> inner) : inner_(std::move(inner)) {}
  const std::string& name() const override { return inner_->name(); }
  absl::Status Send(const canbus::CanFrame& frame) override {
    absl::Status s = inner_->Send(frame);
    (s.ok() ? sent_ : errors_).fetch_add(1, std::memory_order_relaxed);
    return s;
  }
  absl::StatusOr<canbus::TimedFrame> Receive(absl::Duration timeout) override {
    return inner_->Receive(timeout);
  }
  void Close() override { inner_->Close(); }
  uint64_t sent() const { return sent_.load(std::memory_order_relaxed); }
  uint64_t errors() const { return errors_.load(std::memory_order_relaxed); }

 private:
  std::unique_ptr<canbus::CanBus> inner_;
  std::atomic<uint64_t> sent_{0}, errors_{0};
};

// Metrics and the per-cycle flush of the candump log, fed by the controller's observer calls
// (on the cycle thread).
class BoxObserver final : public machine::MachineObserver {
 public:
  BoxObserver(prometheus::Registry& registry, machine::MotionController& controller,
              const CountingBus& bus, canbus::CandumpWriter* log)
      : controller_(controller), bus_(bus), log_(log) {
    auto hist = [&](const std::string& name, const std::string& help) -> prometheus::Histogram& {
      return prometheus::BuildHistogram().Name(name).Help(help).Register(registry).Add(
          {}, metrics::LatencyBucketsSeconds());
    };
    auto counter = [&](const std::string& name, const std::string& help) -> prometheus::Counter& {
      return prometheus::BuildCounter().Name(name).Help(help).Register(registry).Add({});
    };
    period_ = &hist("vrc_machinebox_cycle_period_seconds", "start-to-start time of the cycles");
    jitter_ = &hist("vrc_machinebox_cycle_jitter_seconds", "cycle wake-up minus its slot time");
    transport_ = &hist("vrc_machinebox_setpoint_transport_latency_seconds",
                       "stream setpoint: client send time to arrival at the controller");
    queueing_ = &hist("vrc_machinebox_setpoint_queueing_latency_seconds",
                      "stream setpoint: arrival to its frames sent");
    frames_ = &counter("vrc_machinebox_can_frames_sent_total", "CAN frames sent");
    frame_errors_ = &counter("vrc_machinebox_can_send_errors_total", "CAN sends that failed");
    watchdog_trips_ = &counter("vrc_machinebox_watchdog_trips_total",
                               "stream watchdog trips (stalls, mid-stream disconnects)");
    faults_ = &counter("vrc_machinebox_faults_total", "entries into FAULT");
    missed_ = &counter("vrc_machinebox_missed_cycles_total", "cycle slots skipped (overruns)");
  }

  void OnCycle(const machine::CycleFeedback&) override {
    if (log_ != nullptr) {
      // Errors are kept by the writer and reported at exit; the cycle goes on without its log.
      (void)log_->Flush();
    }
    const machine::MachineStats s = controller_.stats();
    Bump(frames_, static_cast<int64_t>(bus_.sent()), &last_frames_);
    Bump(frame_errors_, static_cast<int64_t>(bus_.errors()), &last_frame_errors_);
    Bump(watchdog_trips_, s.watchdog_trips, &last_trips_);
    Bump(faults_, s.faults, &last_faults_);
    Bump(missed_, s.missed_cycles, &last_missed_);
  }
  void OnCycleTiming(const machine::CycleTiming& t) override {
    if (t.period.count() > 0) period_->Observe(std::chrono::duration<double>(t.period).count());
    jitter_->Observe(std::chrono::duration<double>(t.jitter).count());
  }
  void OnSetpointLatency(const machine::SetpointLatency& l) override {
    transport_->Observe(std::max(0.0, std::chrono::duration<double>(l.transport).count()));
    queueing_->Observe(std::chrono::duration<double>(l.queueing).count());
  }

 private:
  static void Bump(prometheus::Counter* c, int64_t now, int64_t* last) {
    if (now > *last) c->Increment(static_cast<double>(now - *last));
    *last = now;
  }
  machine::MotionController& controller_;
  const CountingBus& bus_;
  canbus::CandumpWriter* log_;
  prometheus::Histogram *period_, *jitter_, *transport_, *queueing_;
  prometheus::Counter *frames_, *frame_errors_, *watchdog_trips_, *faults_, *missed_;
  int64_t last_frames_ = 0, last_frame_errors_ = 0, last_trips_ = 0, last_faults_ = 0,
          last_missed_ = 0;
};

// The server after a drained signal-initiated stop, left to the process exit as rpc::RunServer
// leaves its metrics exposer (destroying one that served a scrape takes ~2 s). Volatile so that
// the store is kept (and LeakSanitizer sees it reachable).
rpc::Server* volatile g_server_left_to_exit = nullptr;

int Main(const std::vector<std::string>& args) {
  // SIGTERM/SIGINT are taken by sigwait in this thread (below), not by rpc::Server's handler:
  // the arm must come to a controlled halt BEFORE the server drains its calls (a trajectory
  // stream would otherwise keep the arm moving through the whole grace period). Blocked here,
  // before any thread starts, so that every thread inherits the mask.
  sigset_t termination;
  sigemptyset(&termination);
  sigaddset(&termination, SIGTERM);
  sigaddset(&termination, SIGINT);
  pthread_sigmask(SIG_BLOCK, &termination, nullptr);

  cli::FlagSet flags(kUsage);
  rpc::ServerFlags server_flags{.listen = "127.0.0.1:50053", .metrics_listen = "127.0.0.1:9153"};
  server_flags.Register(&flags);
  std::string can = "virtual", can_log, robot_urdf, modules_spec;
  int cycle_ms = 25, stall_cycles = 4, rt_priority = 50;
  bool home = false;
  std::string simulate_silent, initial_joints;
  flags.Add("can", &can, "CAN bus: virtual (simulated arm) or socketcan:IFNAME");
  flags.Add("can-log", &can_log, "write every frame to this file in candump -l format");
  flags.Add("cycle-ms", &cycle_ms, "interpolation cycle (ms), 1..50");
  flags.Add("robot", &robot_urdf, "URDF of the robot; empty: the bundled powercube6");
  flags.Add("modules", &modules_spec, "joint-to-module mapping ID:OFFSET:SIGN,... (see above)");
  flags.Add("home", &home, "home every module at start");
  flags.Add("rt-priority", &rt_priority,
            "SCHED_FIFO priority of the cycle thread, 1..99, when the process may (root or "
            "CAP_SYS_NICE; otherwise normal scheduling, said at start); 0: normal scheduling");
  flags.Add("stall-cycles", &stall_cycles,
            "a setpoint stream silent for more cycles than this trips the watchdog");
  flags.Add("simulate-silent", &simulate_silent,
            "--can virtual only: comma-separated module ids whose simulated cable is out (to "
            "see the start refused)");
  flags.Add("initial-joints", &initial_joints,
            "--can virtual only: joint positions q1,...,qn (rad or m) the simulated arm stands at "
            "when the box starts; empty: 0 (the middle of a range without 0)");
  if (absl::Status s = flags.Parse(args); !s.ok()) return Fail(2, s);
  if (absl::Status s = server_flags.ApplyPollStrategy(); !s.ok()) return Fail(2, s);
  if (flags.help_requested()) {
    std::cout << flags.Help();
    return 0;
  }
  if (absl::Status s = flags.ExpectNoPositional(); !s.ok()) return Fail(2, s);
  if (cycle_ms < 1 || cycle_ms > 50) {
    return Fail(
        2, absl::InvalidArgumentError(absl::StrCat("--cycle-ms ", cycle_ms, " outside 1..50")));
  }
  if (stall_cycles < 1) {
    return Fail(2, absl::InvalidArgumentError(
                       absl::StrCat("--stall-cycles ", stall_cycles, " must be >= 1")));
  }
  if (rt_priority < 0 || rt_priority > 99) {
    return Fail(2, absl::InvalidArgumentError(
                       absl::StrCat("--rt-priority ", rt_priority, " outside 0..99")));
  }
  const bool is_virtual = can == "virtual";
  if (!is_virtual && can.rfind("socketcan:", 0) != 0) {
    return Fail(2, absl::InvalidArgumentError(
                       absl::StrCat("--can '", can, "' is neither virtual nor socketcan:IFNAME")));
  }

  cli::RobotFlags robot_flags;
  robot_flags.urdf = robot_urdf;
  absl::StatusOr<cli::LoadedRobot> robot = cli::LoadRobot(robot_flags);
  if (!robot.ok()) return Fail(2, robot.status());
  std::vector<machine::JointConfig> joints = machine::JointsFromModel(*robot->robot);
  absl::StatusOr<std::vector<ModuleMap>> modules =
      ParseModules(modules_spec, static_cast<int>(joints.size()));
  if (!modules.ok()) return Fail(2, modules.status());

  const absl::Duration cycle = absl::Milliseconds(cycle_ms);
  const int n = static_cast<int>(joints.size());
  std::vector<double> q_initial;
  if (!initial_joints.empty()) {
    if (!is_virtual) {
      return Fail(2, absl::InvalidArgumentError("--initial-joints needs --can virtual"));
    }
    absl::StatusOr<std::vector<double>> q =
        cli::ParseNumberList(initial_joints, "--initial-joints");
    if (!q.ok()) return Fail(2, q.status());
    if (static_cast<int>(q->size()) != n) {
      return Fail(
          2, absl::InvalidArgumentError(absl::StrCat("--initial-joints has ", q->size(),
                                                     " values, the robot has ", n, " joints")));
    }
    for (int j = 0; j < n; ++j) {
      const model::JointLimits& l = joints[static_cast<size_t>(j)].limits;
      const double v = (*q)[static_cast<size_t>(j)];
      if (!(l.lower <= v && v <= l.upper)) {
        return Fail(2, absl::InvalidArgumentError(absl::StrCat(
                           "--initial-joints: joint '", joints[static_cast<size_t>(j)].name,
                           "' = ", v, " outside [", l.lower, ", ", l.upper, "]")));
      }
    }
    q_initial = *std::move(q);
  }
  if (!is_virtual) {
    // Per cycle: N setpoints + STARTMOVE + watchdog + 2N state queries out; N step acks and 2N
    // answers in. Worst case: every frame 8 bytes with full stuffing.
    canbus::CanFrame worst;
    worst.dlc = 8;
    const int frames = 6 * n + 2;
    const absl::Duration needed = frames * canbus::FrameTime(worst, 1e6);
    if (needed > cycle) {
      return Fail(1, absl::InvalidArgumentError(absl::StrFormat(
                         "--cycle-ms %d: %d modules need %d frames per cycle, %s of a 1 Mbit/s "
                         "bus; choose a longer cycle",
                         cycle_ms, n, frames, absl::FormatDuration(needed))));
    }
  }

  SteadyClock clock;
  canbus::VirtualBus virtual_bus;
  std::unique_ptr<drives::SimulatedArm> arm;
  if (is_virtual) {
    std::vector<drives::SimulatedPowerCubeConfig> configs;
    for (int j = 0; j < n; ++j) {
      const ModuleMap& m = (*modules)[static_cast<size_t>(j)];
      const model::JointLimits& l = joints[static_cast<size_t>(j)].limits;
      drives::SimulatedPowerCubeConfig c;
      c.id = m.id;
      const double a = m.sign * l.lower + m.offset, b = m.sign * l.upper + m.offset;
      // The drives' own velocity and acceleration limits have headroom over the robot's (which
      // the box enforces, EffectiveLimits taking the lower): a plan may use 100 % of the
      // robot's limits, and a module that fell behind by the cycle's jitter (a step that
      // started late ends late) needs some velocity beyond the plan's to catch up.
      c.limits = {std::min(a, b), std::max(a, b), l.max_velocity * kSimulatedDriveHeadroom,
                  l.max_acceleration * kSimulatedDriveHeadroom};
      // --initial-joints, else joint position 0 when it is within the limits, else the middle
      // of the range.
      const double q0 = !q_initial.empty()               ? q_initial[static_cast<size_t>(j)]
                        : (l.lower <= 0 && 0 <= l.upper) ? 0.0
                                                         : 0.5 * (l.lower + l.upper);
      c.initial_position = m.sign * q0 + m.offset;
      c.homed = true;
      configs.push_back(c);
    }
    absl::StatusOr<std::unique_ptr<drives::SimulatedArm>> made =
        drives::SimulatedArm::Create(virtual_bus, clock, std::move(configs));
    if (!made.ok()) return Fail(1, made.status());
    arm = *std::move(made);
    if (!simulate_silent.empty()) {
      for (absl::string_view id_text : absl::StrSplit(simulate_silent, ',')) {
        int id = 0;
        bool ours = false;
        if (absl::SimpleAtoi(id_text, &id)) {
          for (const ModuleMap& m : *modules) ours = ours || m.id == id;
        }
        if (!ours) {
          return Fail(2, absl::InvalidArgumentError(absl::StrCat(
                             "--simulate-silent '", id_text, "' is not one of the module ids")));
        }
        arm->module(id).SetConnected(false);
      }
    }
  } else if (!simulate_silent.empty()) {
    return Fail(2, absl::InvalidArgumentError("--simulate-silent needs --can virtual"));
  }
  absl::StatusOr<std::unique_ptr<canbus::CanBus>> opened = canbus::OpenBus(can, &virtual_bus);
  if (!opened.ok()) return Fail(1, opened.status());
  std::unique_ptr<canbus::CanBus> bus = *std::move(opened);
  std::unique_ptr<canbus::CandumpWriter> log;
  if (!can_log.empty()) {
    absl::StatusOr<std::unique_ptr<canbus::CandumpWriter>> w = canbus::CandumpWriter::Open(
        can_log,
        // The cycle thread only hands its lines over: a write() to a busy disk blocked it for
        // 75-125 ms now and then (the modules' watchdog faulted). The writer thread runs just
        // below the cycle, so the file still gets each cycle's lines right after it.
        {.background_flush = true, .realtime_priority = rt_priority > 1 ? rt_priority - 1 : 0});
    if (!w.ok()) return Fail(2, w.status());
    log = *std::move(w);
    bus = std::make_unique<canbus::LoggingBus>(std::move(bus), log.get());
  }
  CountingBus counting(std::move(bus));

  drives::PowerCubeGroupOptions group_options;
  for (const ModuleMap& m : *modules) group_options.module_ids.push_back(m.id);
  absl::StatusOr<std::unique_ptr<drives::PowerCubeGroup>> group =
      drives::PowerCubeGroup::Create(counting, clock, group_options);
  if (!group.ok()) return Fail(2, group.status());

  machine::MachineConfig config;
  config.cycle_period = cycle;
  config.stall_cycles = stall_cycles;
  config.realtime_priority = rt_priority;
  for (int j = 0; j < n; ++j) {
    machine::JointConfig& jc = joints[static_cast<size_t>(j)];
    jc.module_index = j;
    jc.module_id = (*modules)[static_cast<size_t>(j)].id;
    jc.offset = (*modules)[static_cast<size_t>(j)].offset;
    jc.sign = (*modules)[static_cast<size_t>(j)].sign;
  }
  config.joints = joints;
  // Discover first on its own: a silent module stops the start with its id named.
  if (absl::StatusOr<std::vector<drives::ModuleLimits>> found =
          (*group)->Discover(config.discover_timeout);
      !found.ok()) {
    return Fail(1, absl::Status(found.status().code(),
                                absl::StrCat("cannot start: ", found.status().message())));
  }
  if (home) {
    if (absl::Status s = (*group)->Home(absl::Seconds(60)); !s.ok()) {
      return Fail(1, absl::Status(s.code(), absl::StrCat("--home: ", s.message())));
    }
  }
  absl::StatusOr<std::unique_ptr<machine::MotionController>> controller =
      machine::MotionController::Create(config, **group, clock);
  if (!controller.ok()) {
    return Fail(1, absl::Status(controller.status().code(),
                                absl::StrCat("cannot start: ", controller.status().message())));
  }

  auto registry = std::make_shared<prometheus::Registry>();
  BoxObserver observer(*registry, **controller, counting, log.get());
  (*controller)->AddObserver(&observer);
  if (absl::Status s = (*controller)->Start(); !s.ok()) return Fail(1, s);
  const machine::CycleThreadStats cycle_thread = (*controller)->cycle_thread_stats();
  std::fprintf(stderr, "machinebox: robot %s, %d joints, modules on %s, cycle %d ms, %s\n",
               robot->urdf.c_str(), n, can.c_str(), cycle_ms, cycle_thread.scheduling.c_str());
  // 0 when the cycle thread was refused real-time scheduling (a container without
  // CAP_SYS_NICE): its cycles then compete with every other process on the node.
  prometheus::BuildGauge()
      .Name("vrc_machinebox_cycle_realtime")
      .Help("1 when the cycle thread runs SCHED_FIFO (--rt-priority), else 0")
      .Register(*registry)
      .Add({})
      .Set(cycle_thread.realtime ? 1 : 0);

  rpc::MachineBoxServiceImpl service(**controller, clock);
  rpc::ServerOptions server_options{
      .name = "machinebox", .flags = server_flags, .services = {}, .registry = registry};
  server_options.handle_signals = false;
  server_options.services.push_back({&service, v1::MachineBoxService::service_full_name()});
  absl::StatusOr<std::unique_ptr<rpc::Server>> server = rpc::Server::Start(server_options);
  if (!server.ok()) {
    (*controller)->Shutdown();
    return Fail(1, server.status());
  }
  int signal_number = 0;
  sigwait(&termination, &signal_number);
  std::fprintf(stderr, "machinebox: signal %d: halting the arm\n", signal_number);
  // Controlled halt first (motion ramps to rest, drives halted; the streams see SHUTDOWN and end),
  // then the calls that wait for a client end (a stream that never sent its first setpoint, one
  // the box ended whose client does not close), then the server drains.
  (*controller)->Shutdown();
  service.Shutdown();
  (*server)->Stop();
  // rpc::Server::Wait returns once no call is in flight (or at the grace period's end plus a
  // margin), not when gRPC's drain ended: that one also waits for idle client connections to
  // close, and an idle connection is no reason for the halted box to stay.
  const absl::Status served = (*server)->Wait();
  const bool calls_ended = (*server)->calls_in_flight() == 0;
  const bool drained = (*server)->drained();
  (*controller)->RemoveObserver(&observer);
  absl::Status log_status = log != nullptr ? log->Close() : absl::OkStatus();
  int code = 0;
  if (!calls_ended) {
    // A handler stuck past the grace period (gRPC cancelled it at the grace's end): the drives
    // are halted all the same, so the exit is still the signal's 0; said for the operator.
    std::fprintf(stderr, "machinebox: calls still running after the grace period\n");
  }
  if (!served.ok()) {
    code = Fail(1, served);
  } else if (!log_status.ok()) {
    code = Fail(1, log_status);
  } else {
    std::fprintf(stderr, "machinebox: stopped, drives halted%s\n",
                 drained ? "" : " (idle client connections left open)");
  }
  if (!drained) {
    // gRPC still waits for idle connections in its drain thread: leave without the destructors
    // (they would race with that thread); everything of ours is closed and flushed.
    std::fflush(nullptr);
    std::_Exit(code);
  }
  g_server_left_to_exit = server->release();
  return code;
}

}  // namespace
}  // namespace vrc

int main(int argc, char** argv) {
  return vrc::Main(std::vector<std::string>(argv + 1, argv + argc));
}
