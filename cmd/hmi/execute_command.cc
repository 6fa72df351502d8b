#include "cmd/hmi/execute_command.h"

#include <grpcpp/grpcpp.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "absl/status/statusor.h"
#include "absl/strings/str_cat.h"
#include "internal/cli/flags.h"
#include "internal/rpc/status.h"
#include "vrc/v1/machinebox.grpc.pb.h"

namespace vrc::hmi {
namespace {

constexpr int kMaxMessageBytes = 64 << 20;

int Fail(int code, const absl::Status& status) {
  std::fprintf(stderr, "hmi: %s\n", std::string(status.message()).c_str());
  return code;
}

// The trajectory of a plan file (see the header). FAILED_PRECONDITION for a plan that failed
// (nothing to execute); INVALID_ARGUMENT naming the field for a malformed file.
absl::StatusOr<v1::Trajectory> ReadTrajectory(const std::string& path) {
  std::ifstream file(path);
  if (!file) return absl::NotFoundError(absl::StrCat("cannot read ", path));
  std::stringstream text;
  text << file.rdbuf();
  nlohmann::json doc = nlohmann::json::parse(text.str(), nullptr, /*allow_exceptions=*/false);
  if (doc.is_discarded() || !doc.is_object()) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": not a JSON object"));
  }
  if (doc.contains("success") && doc["success"].is_boolean() && !doc["success"].get<bool>()) {
    std::string error = doc.contains("error") && doc["error"].is_string()
                            ? doc["error"].get<std::string>()
                            : "unknown error";
    return absl::FailedPreconditionError(
        absl::StrCat(path, ": the plan failed (", error, "): nothing to execute"));
  }
  const nlohmann::json& t = doc.contains("trajectory") ? doc["trajectory"] : doc;
  if (!t.is_object() || !t.contains("points") || !t["points"].is_array()) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": no trajectory.points array"));
  }
  v1::Trajectory out;
  if (t.contains("joint_names")) {
    if (!t["joint_names"].is_array()) {
      return absl::InvalidArgumentError(absl::StrCat(path, ": trajectory.joint_names not a list"));
    }
    for (const nlohmann::json& name : t["joint_names"]) {
      if (!name.is_string()) {
        return absl::InvalidArgumentError(
            absl::StrCat(path, ": trajectory.joint_names has a non-string entry"));
      }
      out.add_joint_names(name.get<std::string>());
    }
  }
  if (t.contains("cycle_s") && t["cycle_s"].is_number())
    out.set_cycle_s(t["cycle_s"].get<double>());
  auto numbers = [&](const nlohmann::json& p, const char* key, size_t k,
                     google::protobuf::RepeatedField<double>* dst) -> absl::Status {
    if (!p.contains(key)) return absl::OkStatus();
    if (!p[key].is_array()) {
      return absl::InvalidArgumentError(
          absl::StrCat(path, ": trajectory.points[", k, "].", key, " is not a list"));
    }
    for (const nlohmann::json& v : p[key]) {
      // JSON has no NaN: nlohmann writes one as null, which reaches the box as NaN so that the
      // box, not the file reader, refuses it (naming point and joint).
      if (v.is_null()) {
        dst->Add(std::nan(""));
      } else if (v.is_number()) {
        dst->Add(v.get<double>());
      } else {
        return absl::InvalidArgumentError(
            absl::StrCat(path, ": trajectory.points[", k, "].", key, " has a non-number"));
      }
    }
    return absl::OkStatus();
  };
  size_t k = 0;
  for (const nlohmann::json& p : t["points"]) {
    if (!p.is_object() || !p.contains("time_from_start_s") || !p["time_from_start_s"].is_number()) {
      return absl::InvalidArgumentError(
          absl::StrCat(path, ": trajectory.points[", k, "] has no time_from_start_s"));
    }
    v1::TrajectoryPoint* o = out.add_points();
    o->set_time_from_start_s(p["time_from_start_s"].get<double>());
    if (absl::Status s = numbers(p, "positions", k, o->mutable_positions()); !s.ok()) return s;
    if (absl::Status s = numbers(p, "velocities", k, o->mutable_velocities()); !s.ok()) return s;
    if (absl::Status s = numbers(p, "accelerations", k, o->mutable_accelerations()); !s.ok()) {
      return s;
    }
    ++k;
  }
  return out;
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
  if (absl::Status s = flags.Parse(args); !s.ok()) return Fail(2, s);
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
  absl::StatusOr<v1::Trajectory> trajectory = ReadTrajectory(flags.positional().front());
  if (!trajectory.ok()) {
    return Fail(trajectory.status().code() == absl::StatusCode::kFailedPrecondition ? 1 : 2,
                trajectory.status());
  }
  if (client_id.empty()) client_id = DefaultClientId();

  grpc::ChannelArguments channel_args;
  channel_args.SetMaxReceiveMessageSize(kMaxMessageBytes);
  channel_args.SetMaxSendMessageSize(kMaxMessageBytes);
  auto stub = v1::MachineBoxService::NewStub(
      grpc::CreateCustomChannel(machinebox, grpc::InsecureChannelCredentials(), channel_args));
  grpc::ClientContext context;
  if (timeout_s > 0) {
    context.set_deadline(std::chrono::system_clock::now() +
                         std::chrono::microseconds(static_cast<int64_t>(timeout_s * 1e6)));
  }
  v1::ExecuteTrajectoryRequest request;
  request.set_client_id(client_id);
  *request.mutable_trajectory() = *std::move(trajectory);
  const size_t points = static_cast<size_t>(request.trajectory().points_size());
  std::unique_ptr<grpc::ClientReader<v1::ExecutionFeedback>> reader =
      stub->ExecuteTrajectory(&context, request);
  const bool tty = isatty(STDERR_FILENO) == 1;
  v1::ExecutionFeedback feedback;
  int64_t cycles = 0;
  int last_decile = -1;
  double max_following_error = 0;
  while (reader->Read(&feedback)) {
    ++cycles;
    for (double e : feedback.following_error().values()) {
      max_following_error = std::max(max_following_error, std::abs(e));
    }
    if (quiet || feedback.trajectory_end_s() <= 0) continue;
    const double fraction = feedback.trajectory_time_s() / feedback.trajectory_end_s();
    if (tty) {
      std::fprintf(stderr, "\r  ... %5.1f %% (t %.2f of %.2f s)", 100 * fraction,
                   feedback.trajectory_time_s(), feedback.trajectory_end_s());
    } else if (const int decile = static_cast<int>(fraction * 10); decile > last_decile) {
      last_decile = decile;
      std::fprintf(stderr, "  ... %3d %% (t %.2f of %.2f s)\n", decile * 10,
                   feedback.trajectory_time_s(), feedback.trajectory_end_s());
    }
  }
  if (tty && !quiet) std::fprintf(stderr, "\n");
  const grpc::Status status = reader->Finish();
  if (!status.ok()) {
    const bool transport = status.error_code() == grpc::StatusCode::UNAVAILABLE ||
                           status.error_code() == grpc::StatusCode::DEADLINE_EXCEEDED;
    return Fail(
        1, rpc::FromGrpcStatus(status, transport ? absl::StrCat("machinebox ", machinebox) : ""));
  }
  std::cout << "executed " << points << " points in " << cycles << " cycles, max following error "
            << max_following_error << "\n";
  return 0;
}

}  // namespace vrc::hmi
