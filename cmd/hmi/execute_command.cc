#include "cmd/hmi/execute_command.h"

#include <unistd.h>

#include <cstdio>
#include <iostream>

#include "absl/status/statusor.h"
#include "absl/strings/str_cat.h"
#include "absl/time/time.h"
#include "internal/cli/flags.h"
#include "internal/cli/plan_json.h"
#include "internal/machinebox_service/machinebox_client.h"
#include "internal/rpc/convert.h"
#include "internal/rpc/tls.h"

namespace vrc::hmi {
namespace {

int Fail(int code, const absl::Status& status) {
  std::fprintf(stderr, "hmi: %s\n", std::string(status.message()).c_str());
  return code;
}

std::string DefaultClientId() {
  char host[256] = {};
  if (gethostname(host, sizeof(host) - 1) != 0) host[0] = '\0';
  return absl::StrCat("hmi-", host, "-", getpid());
}

}  // namespace

int Execute(const std::vector<std::string>& args) {
  cli::FlagSet flags(
      "hmi execute --machinebox HOST:PORT [--client-id NAME] [--timeout-s S] [--quiet] "
      "traj.json");
  std::string machinebox, client_id;
  double timeout_s = 0;
  bool quiet = false;
  flags.Add("machinebox", &machinebox, "address of the machine box (HOST:PORT)");
  flags.Add("client-id", &client_id, "name this client takes control under (default hmi-HOST-PID)");
  flags.Add("timeout-s", &timeout_s, "deadline of the whole execution (s); 0: none");
  flags.Add("quiet", &quiet, "no progress output");
  rpc::TlsFlags tls;
  tls.Register(&flags);
  if (absl::Status s = flags.Parse(args); !s.ok()) return Fail(2, s);
  if (absl::Status s = rpc::ConfigureClientTransport(tls); !s.ok()) return Fail(2, s);
  if (flags.help_requested()) {
    std::cout << flags.Help();
    return 0;
  }
  if (machinebox.empty()) {
    return Fail(2, absl::InvalidArgumentError("hmi execute needs --machinebox HOST:PORT"));
  }
  if (flags.positional().size() != 1) {
    return Fail(2,
                absl::InvalidArgumentError(
                    "hmi execute needs exactly one trajectory file (hmi plan --out writes one)"));
  }
  absl::StatusOr<cli::PlanFileTrajectory> plan =
      cli::ReadPlanTrajectory(flags.positional().front());
  if (!plan.ok()) {
    return Fail(plan.status().code() == absl::StatusCode::kFailedPrecondition ? 1 : 2,
                plan.status());
  }
  if (client_id.empty()) client_id = DefaultClientId();
  v1::Trajectory trajectory;
  rpc::TrajectoryToProto(plan->trajectory, plan->cycle_s, &trajectory);

  rpc::MachineBoxClient box(machinebox);
  const bool tty = isatty(STDERR_FILENO) == 1;
  int last_decile = -1;
  const rpc::ExecutionObserver progress = [&](const v1::ExecutionProgress& p) {
    if (quiet || p.trajectory_end_s() <= 0) return true;
    const double fraction = p.trajectory_time_s() / p.trajectory_end_s();
    if (tty) {
      std::fprintf(stderr, "\r  ... %5.1f %% (t %.2f of %.2f s)", 100 * fraction,
                   p.trajectory_time_s(), p.trajectory_end_s());
    } else if (const int decile = static_cast<int>(fraction * 10); decile > last_decile) {
      last_decile = decile;
      std::fprintf(stderr, "  ... %3d %% (t %.2f of %.2f s)\n", decile * 10, p.trajectory_time_s(),
                   p.trajectory_end_s());
    }
    return true;
  };
  const absl::Duration timeout =
      timeout_s > 0 ? absl::Seconds(timeout_s) : absl::InfiniteDuration();
  absl::StatusOr<rpc::ExecutionSummary> summary =
      box.Execute(trajectory, client_id, progress, timeout);
  if (tty && !quiet) std::fprintf(stderr, "\n");
  if (!summary.ok()) return Fail(1, summary.status());
  std::cout << "executed " << trajectory.points_size() << " points in " << summary->cycles
            << " cycles, max following error " << summary->max_following_error << "\n";
  return 0;
}

}  // namespace vrc::hmi
