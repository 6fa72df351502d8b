// machinebox: the daemon beside the robot. Drives the arm's modules on a CAN bus through the
// motion controller (internal/machine) and serves vrc.v1.MachineBoxService (plus health,
// reflection and Prometheus metrics). See --help for the flags.
//
// Exit codes: 0 after SIGTERM/SIGINT (the arm is brought to a controlled halt first); 1 when the
// drives cannot be brought up (silent modules, a bus that cannot carry the cycle, a failing
// start) or serving fails; 2 for bad usage or a robot that does not load.
#include <pthread.h>
#include <signal.h>

#include <cstdio>
#include <iostream>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "internal/canbus/can_bus.h"
#include "internal/canbus/candump.h"
#include "internal/canbus/counting_bus.h"
#include "internal/canbus/virtual_bus.h"
#include "internal/cli/flags.h"
#include "internal/cli/problem.h"
#include "internal/common/clock.h"
#include "internal/drives/powercube_group.h"
#include "internal/drives/simulated_powercube.h"
#include "internal/machine/machine_config.h"
#include "internal/machine/machine_metrics.h"
#include "internal/machine/module_map.h"
#include "internal/machine/motion_controller.h"
#include "internal/machinebox_service/machinebox_service.h"
#include "internal/model/robot_model.h"
#include "internal/rpc/server.h"
#include "internal/scene/scenario.h"
#include "prometheus/registry.h"
#include "vrc/v1/machinebox.grpc.pb.h"

namespace vrc {
namespace {

constexpr char kUsage[] =
    "machinebox [--listen HOST:PORT] [--metrics-listen HOST:PORT|none] "
    "[--can virtual|socketcan:IFNAME] [--can-log FILE] [--cycle-ms N] [--robot URDF] "
    "[--modules ID:OFFSET:SIGN,...] [--home] [--stall-cycles N] [--rt-priority N]\n"
    "        [--mlock auto|required|off] [--initial-joints q1,...]\n\n"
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

int Fail(int code, const absl::Status& status) {
  std::fprintf(stderr, "machinebox: %s\n", std::string(status.message()).c_str());
  return code;
}

int Main(const std::vector<std::string>& args) {
  // SIGTERM/SIGINT are blocked here, before any thread starts, so that every thread inherits the
  // mask: a signal during the start-up waits for rpc::Server's signal thread (the one that
  // unblocks them), which halts the arm (before_drain below) before the server drains.
  sigset_t termination;
  sigemptyset(&termination);
  sigaddset(&termination, SIGTERM);
  sigaddset(&termination, SIGINT);
  sigaddset(&termination, SIGUSR1);  // the halt signal (on_halt_signal below), the same way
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
  std::string audit_log;
  flags.Add("audit-log", &audit_log,
            "append one JSON line per command that moves the arm or changes its state (and per "
            "refusal of one) to this file; empty: stderr");
  flags.Add("cycle-ms", &cycle_ms, "interpolation cycle (ms), 1..50");
  flags.Add("robot", &robot_urdf, "URDF of the robot; empty: the bundled powercube6");
  flags.Add("modules", &modules_spec, "joint-to-module mapping ID:OFFSET:SIGN,... (see above)");
  flags.Add("home", &home, "home every module at start");
  flags.Add("rt-priority", &rt_priority,
            "SCHED_FIFO priority of the cycle thread, 1..99, when the process may (root or "
            "CAP_SYS_NICE; otherwise normal scheduling, said at start); 0: normal scheduling");
  std::string mlock = "auto";
  flags.Add("mlock", &mlock,
            "lock the process's memory (mlockall) before the cycle starts, so that it never waits "
            "for a page: auto (try; where the container does not allow it - no CAP_IPC_LOCK and "
            "a bounded RLIMIT_MEMLOCK - say so at start, set vrc_machinebox_memory_locked 0 and "
            "run on), required (refuse to start unlocked, exit 1), off");
  flags.Add("stall-cycles", &stall_cycles,
            "a setpoint stream silent for more cycles than this trips the watchdog");
  flags.Add("simulate-silent", &simulate_silent,
            "--can virtual only: comma-separated module ids whose simulated cable is out (to "
            "see the start refused)");
  flags.Add("initial-joints", &initial_joints,
            "--can virtual only: joint positions q1,...,qn (rad or m) the simulated arm stands at "
            "when the box starts; empty: 0 (the middle of a range without 0)");
  if (std::optional<int> exit_code =
          rpc::ParseServerArgs("machinebox", &flags, server_flags, args)) {
    return *exit_code;
  }
  if (absl::Status s = machine::ValidateCycleFlags(cycle_ms, stall_cycles, rt_priority); !s.ok()) {
    return Fail(2, s);
  }
  const absl::StatusOr<machine::MemoryLockMode> mlock_mode = machine::ParseMemoryLockMode(mlock);
  if (!mlock_mode.ok()) return Fail(2, mlock_mode.status());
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
  absl::StatusOr<std::vector<machine::ModuleMapEntry>> modules =
      machine::ParseModuleMap(modules_spec, static_cast<int>(joints.size()));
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
    if (absl::Status s = machine::CheckJointPositions(*q, joints, "--initial-joints"); !s.ok()) {
      return Fail(2, s);
    }
    q_initial = *std::move(q);
  }
  if (!is_virtual) {
    if (absl::Status s = drives::CheckCycleFitsOnBus(n, cycle); !s.ok()) {
      return Fail(
          1, absl::InvalidArgumentError(absl::StrCat("--cycle-ms ", cycle_ms, ": ", s.message())));
    }
  }

  SteadyClock clock;
  canbus::VirtualBus virtual_bus;
  std::unique_ptr<drives::SimulatedArm> arm;
  if (is_virtual) {
    std::vector<drives::SimulatedJoint> simulated;
    for (int j = 0; j < n; ++j) {
      const machine::ModuleMapEntry& m = (*modules)[static_cast<size_t>(j)];
      const model::JointLimits& l = joints[static_cast<size_t>(j)].limits;
      drives::SimulatedJoint joint;
      joint.module_id = m.id;
      joint.offset = m.offset;
      joint.sign = m.sign;
      joint.joint_limits = {l.lower, l.upper, l.max_velocity, l.max_acceleration};
      if (!q_initial.empty()) joint.initial_position = q_initial[static_cast<size_t>(j)];
      simulated.push_back(joint);
    }
    absl::StatusOr<std::unique_ptr<drives::SimulatedArm>> made =
        drives::SimulatedArm::Create(virtual_bus, clock, drives::SimulatedArmModules(simulated));
    if (!made.ok()) return Fail(1, made.status());
    arm = *std::move(made);
    if (!simulate_silent.empty()) {
      for (absl::string_view id_text : absl::StrSplit(simulate_silent, ',')) {
        int id = 0;
        bool ours = false;
        if (absl::SimpleAtoi(id_text, &id)) {
          for (const machine::ModuleMapEntry& m : *modules) ours = ours || m.id == id;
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
  canbus::CountingBus counting(std::move(bus));

  drives::PowerCubeGroupOptions group_options;
  for (const machine::ModuleMapEntry& m : *modules) group_options.module_ids.push_back(m.id);
  absl::StatusOr<std::unique_ptr<drives::PowerCubeGroup>> group =
      drives::PowerCubeGroup::Create(counting, clock, group_options);
  if (!group.ok()) return Fail(2, group.status());

  machine::MachineConfig config;
  config.cycle_period = cycle;
  config.stall_cycles = stall_cycles;
  config.realtime_priority = rt_priority;
  machine::ApplyModuleMap(*modules, &joints);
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
  machine::MachineMetrics observer(*registry, **controller, counting, log.get());
  (*controller)->AddObserver(&observer);
  // The cycle's pages too: a page fault on the cycle path costs what a missed cycle does. Locked
  // after everything the cycle uses was built, before it starts.
  machine::MemoryLock memory{false, "memory not locked (--mlock off)"};
  if (*mlock_mode != machine::MemoryLockMode::kOff) memory = machine::LockProcessMemory();
  if (!memory.locked && *mlock_mode == machine::MemoryLockMode::kRequired) {
    return Fail(
        1, absl::FailedPreconditionError(absl::StrCat("--mlock required: ", memory.description)));
  }
  observer.ReportMemoryLock(memory);
  if (absl::Status s = (*controller)->Start(); !s.ok()) return Fail(1, s);
  const machine::CycleThreadStats cycle_thread = (*controller)->cycle_thread_stats();
  std::fprintf(stderr, "machinebox: robot %s, %d joints, modules on %s, cycle %d ms, %s, %s\n",
               robot->urdf.c_str(), n, can.c_str(), cycle_ms, cycle_thread.scheduling.c_str(),
               memory.description.c_str());
  observer.ReportCycleThread(cycle_thread);

  rpc::MachineBoxServiceImpl service(**controller, clock);
  rpc::ServerOptions server_options{
      .name = "machinebox", .flags = server_flags, .services = {}, .registry = registry};
  server_options.max_message_bytes = rpc::kMaxMachineBoxMessageBytes;
  server_options.guarded_methods = rpc::MachineBoxCommandMethods();
  server_options.audited_methods = rpc::MachineBoxCommandMethods();
  server_options.audit_log_path = audit_log;
  server_options.services.push_back({&service, v1::MachineBoxService::service_full_name()});
  server_options.before_drain = [&](int signal_number) {
    std::fprintf(stderr, "machinebox: signal %d: halting the arm\n", signal_number);
    // Controlled halt first (motion ramps to rest, drives halted; the streams see SHUTDOWN and
    // end), then the calls that wait for a client end (a stream that never sent its first
    // setpoint, one the box ended whose client does not close); then the server drains.
    (*controller)->Shutdown();
    service.Shutdown();
  };
  // SIGUSR1: the controlled stop of the Stop RPC, for an operator on the box's host when no new
  // connection can reach it; the box goes on serving.
  server_options.on_halt_signal = [&] {
    if (absl::Status s = (*controller)->Stop(); !s.ok()) {
      std::fprintf(stderr, "machinebox: halt signal: %s\n", std::string(s.message()).c_str());
    }
  };
  server_options.after_stop = [&](bool drained) -> absl::Status {
    (*controller)->RemoveObserver(&observer);
    if (log != nullptr) {
      if (absl::Status s = log->Close(); !s.ok()) return s;
    }
    std::fprintf(stderr, "machinebox: stopped, drives halted%s\n",
                 drained ? "" : " (idle client connections left open)");
    return absl::OkStatus();
  };
  if (absl::Status s = rpc::RunServer(server_options); !s.ok()) {
    (*controller)->Shutdown();
    return Fail(1, s);
  }
  return 0;
}

}  // namespace
}  // namespace vrc

int main(int argc, char** argv) {
  return vrc::Main(std::vector<std::string>(argv + 1, argv + argc));
}
