// hmi: the calling instance of the paper.
//   hmi plan --local ...            plans in-process (no services)
//   hmi plan --planner HOST:PORT    the same problem and flags, planned by a planner service
//   hmi status --planner HOST:PORT [--collisiond TARGET ...]   health and model of each service
//                                   (and every robot a planner serves)
//   hmi move --planner HOST:PORT [plan flags] [--stream]   plan on the planner and execute the
//                                   plan on the planner's machine box, from where the arm is
// A planner of several robots (planner --robots) is told which with --robot-name (plan, move,
// status); with one robot it is the default.
//
// `plan` loads the problem here in both modes (scenario or URDF, scene, start, goal, constraint)
// and, with --planner, sends it with the model hash of the robot as loaded here, so the planner
// refuses to plan for a robot other than the one the problem describes. Its summary and --json
// output are those of --local (the response is converted back to the core's PlanResult).
//
// Exit codes: 0 success, 1 planning failed or refused (the error is printed, and in the JSON),
// or a service is unreachable or unhealthy; 2 bad usage or bad input.
#include <grpcpp/grpcpp.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "cmd/hmi/execute_command.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "internal/cli/flags.h"
#include "internal/cli/plan_command.h"
#include "internal/cli/plan_json.h"
#include "internal/cli/problem.h"
#include "internal/collision/allowed_collision_matrix.h"
#include "internal/collision/fcl_checker.h"
#include "internal/planner_service/plan_convert.h"
#include "internal/planning/planner.h"
#include "internal/rpc/channel.h"
#include "internal/rpc/process.h"
#include "internal/rpc/status.h"
#include "internal/rpc/tls.h"
#include "internal/scene/scene.h"
#include "vrc/v1/collision.grpc.pb.h"
#include "vrc/v1/planner.grpc.pb.h"

namespace vrc {
namespace {

constexpr char kUsage[] =
    "hmi <command> [flags]\n\ncommands:\n"
    "  plan --local            plan in-process and print the result (see hmi plan --help)\n"
    "  plan --planner ADDR     plan on a planner service, same flags and output\n"
    "  status --planner ADDR [--collisiond TARGET ...]   health and model hash of services\n"
    "  move --planner ADDR     plan and execute on the planner's machine box (see hmi move "
    "--help)\n"
    "  execute --machinebox ADDR traj.json   play a saved plan on a machine box\n";

int Fail(int code, const absl::Status& status) {
  std::fprintf(stderr, "hmi: %s\n", std::string(status.message()).c_str());
  return code;
}

// --robot-name, alike in plan, move and status.
void AddRobotNameFlag(cli::FlagSet* flags, std::string* robot_name) {
  flags->Add("robot-name", robot_name,
             "which of the planner's robots (hmi status lists them); empty: its only robot");
}

void SetTimeout(grpc::ClientContext* context, double seconds) {
  if (seconds > 0) {
    context->set_deadline(std::chrono::system_clock::now() +
                          std::chrono::microseconds(static_cast<int64_t>(seconds * 1e6)));
  }
}

void PrintProgressLine(int iteration, int tree_size, uint64_t cd_queries, double closest_m) {
  std::fprintf(stderr, "  ... iteration %d: tree %d nodes, %llu CD queries, closest %.3f m\n",
               iteration, tree_size, static_cast<unsigned long long>(cd_queries), closest_m);
}

// The planner's errors about the plan (refused input, no path, a colliding motion) keep their
// message as planning::Plan words it, so that --planner and --local report the same text; the
// transport's errors say which service failed.
absl::Status PlannerError(const grpc::Status& status, const std::string& planner) {
  switch (status.error_code()) {
    case grpc::StatusCode::UNAVAILABLE:
    case grpc::StatusCode::DEADLINE_EXCEEDED:
    case grpc::StatusCode::CANCELLED:
    case grpc::StatusCode::UNKNOWN:
    case grpc::StatusCode::INTERNAL:
    case grpc::StatusCode::UNIMPLEMENTED:
    case grpc::StatusCode::RESOURCE_EXHAUSTED:
      return rpc::FromGrpcStatus(status, absl::StrCat("planner ", planner));
    default:
      return rpc::FromGrpcStatus(status);
  }
}

// Plans on the planner at `address` with PlanStream; progress on stderr unless `quiet`.
absl::StatusOr<planning::PlanResult> PlanRemotely(const std::string& address,
                                                  const std::string& robot_name,
                                                  const cli::Problem& problem,
                                                  const planning::PlanRequest& request,
                                                  const std::string& model_hash, double deadline_s,
                                                  bool quiet) {
  v1::PlanRequest wire;
  rpc::PlanRequestToProto(request, &problem.scene, model_hash, problem.robot->content_hash(),
                          &wire);
  wire.set_robot_name(robot_name);
  auto stub = v1::PlannerService::NewStub(rpc::MakeChannel(address));
  grpc::ClientContext context;
  SetTimeout(&context, deadline_s);
  std::unique_ptr<grpc::ClientReader<v1::PlanEvent>> reader = stub->PlanStream(&context, wire);
  // On a terminal the progress is one line updated in place; in a log, a line every 5000
  // iterations as --local prints them.
  const bool tty = isatty(STDERR_FILENO) == 1;
  bool line_open = false;
  v1::PlanEvent event;
  std::optional<v1::PlanResponse> response;
  while (reader->Read(&event)) {
    if (event.has_result()) {
      response = std::move(*event.mutable_result());
    } else if (event.has_progress() && !quiet) {
      const v1::PlanProgress& p = event.progress();
      if (tty) {
        std::fprintf(stderr,
                     "\r  ... iteration %d: tree %d nodes, %llu CD queries, closest %.3f m, "
                     "%.1f s ",
                     p.iteration(), p.tree_size(), static_cast<unsigned long long>(p.cd_queries()),
                     p.best_goal_distance_m(), p.elapsed_s());
        line_open = true;
      } else if (p.iteration() % 5000 == 0) {
        PrintProgressLine(p.iteration(), p.tree_size(), p.cd_queries(), p.best_goal_distance_m());
      }
    }
  }
  if (line_open) std::fprintf(stderr, "\n");
  const grpc::Status status = reader->Finish();
  if (!status.ok()) return PlannerError(status, address);
  if (!response.has_value()) {
    return absl::InternalError(
        absl::StrCat("planner ", address, ": the stream ended without a result"));
  }
  if (response->model_hash() != model_hash) {
    return absl::FailedPreconditionError(absl::StrCat(
        "planner ", address, " planned with model ", response->model_hash(), ", not ", model_hash));
  }
  return rpc::PlanResultFromProto(*response);
}

int Plan(const std::vector<std::string>& args) {
  cli::FlagSet flags(
      "hmi plan (--local | --planner HOST:PORT) (--scenario pick-place | --robot URDF "
      "[--scene YAML] --start-joints ... (--goal-joints ... | --goal-pose x,y,z,rx,ry,rz)) "
      "[--type connect|ptp|lin|circ|rrt] [--json]");
  cli::ProblemFlags problem_flags;
  cli::PlannerFlags planner_flags;
  bool local = false, json = false, quiet = false;
  std::string planner, out, robot_name;
  double deadline_s = 0;
  flags.Add("local", &local, "plan in this process (no planner service)");
  flags.Add("planner", &planner, "plan on the planner service at HOST:PORT (any gRPC target)");
  AddRobotNameFlag(&flags, &robot_name);
  flags.Add("deadline-s", &deadline_s, "with --planner: give up after this many seconds (0: none)");
  problem_flags.Register(&flags);
  planner_flags.Register(&flags);
  flags.Add("json", &json, "print one JSON object instead of the summary");
  flags.Add("out", &out, "also write the JSON object to this file");
  flags.Add("quiet", &quiet, "no progress lines on stderr");
  rpc::TlsFlags tls;
  tls.Register(&flags);
  if (absl::Status s = flags.Parse(args); !s.ok()) return Fail(2, s);
  if (absl::Status s = rpc::ConfigureClientTransport(tls); !s.ok()) return Fail(2, s);
  if (flags.help_requested()) {
    std::cout << flags.Help();
    return 0;
  }
  if (local == !planner.empty()) {
    return Fail(2, absl::InvalidArgumentError(
                       "hmi plan: give exactly one of --local (plan in-process) and --planner "
                       "HOST:PORT (plan on a planner service)"));
  }
  if (!(deadline_s >= 0)) {
    return Fail(2, absl::InvalidArgumentError("--deadline-s must be >= 0"));
  }
  if (local && !robot_name.empty()) {
    return Fail(2, absl::InvalidArgumentError(
                       "--robot-name names a planner's robot: it needs --planner, not --local"));
  }
  absl::StatusOr<cli::Problem> problem = cli::LoadProblem(problem_flags);
  if (!problem.ok()) return Fail(2, problem.status());
  absl::StatusOr<planning::PlanRequest> request = cli::BuildRequest(*problem, planner_flags);
  if (!request.ok()) return Fail(2, request.status());
  collision::FclOptions fcl_options;
  fcl_options.padding_m = planner_flags.padding_m;

  absl::StatusOr<planning::PlanResult> result = absl::UnknownError("not planned");
  std::string model_hash;
  if (local) {
    auto checker =
        collision::FclCollisionChecker::Create(*problem->robot, problem->scene, fcl_options);
    if (!checker.ok()) return Fail(2, checker.status());
    if (!quiet && !json) {
      request->rrt.progress_every = 5000;
      request->rrt.on_progress = [](const planning::RrtProgress& p) {
        PrintProgressLine(p.iteration, p.tree_size, p.cd_queries, p.best_goal_distance_m);
      };
    }
    result = planning::Plan(*problem->robot, **checker, *request);
    model_hash = (*checker)->checker_hash();
  } else {
    if (absl::Status s = rpc::CheckRequestRepresentable(*request); !s.ok()) return Fail(2, s);
    if (!(planner_flags.padding_m >= 0)) {
      return Fail(2, absl::InvalidArgumentError("--padding must be >= 0"));
    }
    // The collision model the problem describes: what the planner must have loaded.
    const collision::AllowedCollisionMatrix acm =
        collision::ComputeAllowedCollisionMatrix(*problem->robot);
    const std::string collision_model_hash =
        collision::CollisionModelHash(*problem->robot, planner_flags.padding_m, acm);
    result = PlanRemotely(planner, robot_name, *problem, *request, collision_model_hash, deadline_s,
                          quiet || json);
    model_hash = collision::CheckerHash(collision_model_hash, scene::SceneHash(problem->scene));
  }
  const nlohmann::json report = cli::PlanToJson(*request, result, model_hash);
  if (!out.empty()) {
    std::ofstream file(out);
    file << report.dump(1) << "\n";
    if (!file) return Fail(1, absl::InternalError(absl::StrCat("cannot write --out ", out)));
  }
  if (json) {
    std::cout << report.dump() << "\n";
  } else {
    std::cout << cli::PlanSummary(*problem, *request, result);
  }
  if (!result.ok()) {
    if (json) std::fprintf(stderr, "hmi: %s\n", std::string(result.status().message()).c_str());
    return 1;
  }
  return 0;
}

// ------------------------------------------------------------------------------------------------
// status

struct ServiceStatus {
  std::string kind;  // planner | collisiond
  std::string target;
  std::string health;  // SERVING, NOT_SERVING, ... or UNREACHABLE
  std::string error;
  std::string robot_name;
  std::string model_hash;
  // A planner: the collision model of every robot it serves (a pod must hold one of them).
  std::vector<std::string> model_hashes;
  nlohmann::json details = nlohmann::json::object();
  bool ok() const { return health == "SERVING" && error.empty(); }
};

std::string HealthOf(const std::shared_ptr<grpc::Channel>& channel, double timeout_s,
                     std::string* error) {
  auto stub = grpc::health::v1::Health::NewStub(channel);
  grpc::ClientContext context;
  SetTimeout(&context, timeout_s);
  grpc::health::v1::HealthCheckRequest request;  // "": the server as a whole
  grpc::health::v1::HealthCheckResponse response;
  const grpc::Status s = stub->Check(&context, request, &response);
  if (!s.ok()) {
    *error = absl::StrCat("health: ", rpc::FromGrpcStatus(s).ToString());
    return s.error_code() == grpc::StatusCode::UNAVAILABLE ||
                   s.error_code() == grpc::StatusCode::DEADLINE_EXCEEDED
               ? "UNREACHABLE"
               : "UNKNOWN";
  }
  return grpc::health::v1::HealthCheckResponse::ServingStatus_Name(response.status());
}

// The planner's health and robots; robot_name and model_hash those of `robot_name` ("": its first
// robot, what a one-robot planner reports), an error when it serves no such robot.
ServiceStatus PlannerStatus(const std::string& target, const std::string& robot_name,
                            double timeout_s) {
  ServiceStatus st;
  st.kind = "planner";
  st.target = target;
  auto channel = rpc::MakeChannel(target);
  st.health = HealthOf(channel, timeout_s, &st.error);
  if (st.health == "UNREACHABLE") return st;
  auto stub = v1::PlannerService::NewStub(channel);
  grpc::ClientContext context;
  SetTimeout(&context, timeout_s);
  v1::PlannerInfo info;
  const grpc::Status s = stub->GetPlannerInfo(&context, v1::GetPlannerInfoRequest(), &info);
  if (!s.ok()) {
    st.error = absl::StrCat("GetPlannerInfo: ", rpc::FromGrpcStatus(s).ToString());
    return st;
  }
  st.robot_name = info.robot_name();
  st.model_hash = info.model_hash();
  nlohmann::json robots = nlohmann::json::array();
  std::vector<std::string> names;
  bool named_found = false;
  for (const v1::RobotInfo& r : info.robots()) {
    st.model_hashes.push_back(r.model_hash());
    names.push_back(r.name());
    if (r.name() == robot_name) {
      named_found = true;
      st.robot_name = r.name();
      st.model_hash = r.model_hash();
    }
    robots.push_back({{"name", r.name()},
                      {"model_name", r.model_name()},
                      {"joints", r.joints_size()},
                      {"model_hash", r.model_hash()},
                      {"robot_hash", r.robot_hash()},
                      {"tip_link", r.tip_link()},
                      {"machinebox", r.machinebox()},
                      {"collision_target", r.collision_target()}});
  }
  if (info.robots_size() == 0) st.model_hashes.push_back(info.model_hash());  // an older planner
  if (!robot_name.empty() && !named_found) {
    st.error = absl::StrCat("--robot-name ", robot_name, ": the planner serves ",
                            names.empty() ? st.robot_name : absl::StrJoin(names, ", "));
  }
  st.details = {{"joints", info.joints_size()},
                {"robot_hash", info.robot_hash()},
                {"collision", info.collision()},
                {"collision_target", info.collision_target()},
                {"machinebox", info.machinebox()},
                {"transport", info.transport()},
                {"pod_model_hashes", std::vector<std::string>(info.pod_model_hashes().begin(),
                                                              info.pod_model_hashes().end())},
                {"robots", robots}};
  return st;
}

// A pod's health, the model it was started with ("none" for collisiond --robot none), and which
// of `planner_models` (the planner's collision-model hashes) it holds now. A pod that lacks one
// still serves it: the planner sends the model inline with its first check.
ServiceStatus CollisiondStatus(const std::string& target, double timeout_s,
                               const std::vector<std::string>& planner_models) {
  ServiceStatus st;
  st.kind = "collisiond";
  st.target = target;
  auto channel = rpc::MakeChannel(target);
  st.health = HealthOf(channel, timeout_s, &st.error);
  if (st.health == "UNREACHABLE") return st;
  auto stub = v1::CollisionService::NewStub(channel);
  // GetModelInfo of the model named by `hash` ("": the pod's start model).
  auto model_info = [&](const std::string& hash, v1::ModelInfo* info) {
    grpc::ClientContext context;
    SetTimeout(&context, timeout_s);
    v1::GetModelInfoRequest request;
    request.set_model_hash(hash);
    return stub->GetModelInfo(&context, request, info);
  };
  v1::ModelInfo info;
  const grpc::Status s = model_info("", &info);
  if (s.error_code() == grpc::StatusCode::INVALID_ARGUMENT) {
    st.robot_name = "none";  // started with --robot none: it holds what clients register
  } else if (!s.ok()) {
    st.error = absl::StrCat("GetModelInfo: ", rpc::FromGrpcStatus(s).ToString());
    return st;
  } else {
    st.robot_name = info.robot_name();
    st.model_hash = info.model_hash();
  }
  std::vector<std::string> held;
  for (const std::string& hash : planner_models) {
    v1::ModelInfo held_info;
    const grpc::Status h = model_info(hash, &held_info);
    if (h.ok()) {
      held.push_back(hash);
    } else if (h.error_code() != grpc::StatusCode::NOT_FOUND) {
      st.error = absl::StrCat("GetModelInfo ", hash, ": ", rpc::FromGrpcStatus(h).ToString());
      return st;
    }
  }
  st.details = {{"joints", info.joints_size()},
                {"padding_m", info.padding_m()},
                {"triangles", info.triangles()},
                {"max_batch_configurations", info.max_batch_configurations()},
                {"transport", info.transport()},
                {"planner_models_held", held}};
  return st;
}

int Status(const std::vector<std::string>& args) {
  cli::FlagSet flags(
      "hmi status [--planner HOST:PORT [--robot-name NAME]] [--collisiond TARGET ...] [--json]");
  std::string planner, robot_name;
  std::vector<std::string> collisiond;
  double timeout_s = 5;
  bool json = false;
  flags.Add("planner", &planner, "planner service address HOST:PORT");
  AddRobotNameFlag(&flags, &robot_name);
  flags.Add("collisiond", &collisiond, "collisiond address or gRPC target (repeatable)");
  flags.Add("timeout-s", &timeout_s, "deadline of each call (s)");
  flags.Add("json", &json, "print one JSON object");
  rpc::TlsFlags tls;
  tls.Register(&flags);
  if (absl::Status s = flags.Parse(args); !s.ok()) return Fail(2, s);
  if (absl::Status s = rpc::ConfigureClientTransport(tls); !s.ok()) return Fail(2, s);
  if (flags.help_requested()) {
    std::cout << flags.Help();
    return 0;
  }
  if (planner.empty() && collisiond.empty()) {
    return Fail(2, absl::InvalidArgumentError(
                       "hmi status: give --planner HOST:PORT and/or --collisiond TARGET"));
  }
  if (!(timeout_s > 0)) return Fail(2, absl::InvalidArgumentError("--timeout-s must be > 0"));
  std::vector<ServiceStatus> services;
  if (!planner.empty()) services.push_back(PlannerStatus(planner, robot_name, timeout_s));
  // The planner's distinct models (robots of one model share it).
  std::vector<std::string> planner_models;
  if (!planner.empty() && services[0].ok()) {
    for (const std::string& hash : services[0].model_hashes) {
      if (std::find(planner_models.begin(), planner_models.end(), hash) == planner_models.end()) {
        planner_models.push_back(hash);
      }
    }
  }
  for (const std::string& target : collisiond) {
    services.push_back(CollisiondStatus(target, timeout_s, planner_models));
  }
  // A pod need not hold the planner's models: the planner sends a model a pod lacks with its
  // first check (collision.proto). What matters is that every service answers.
  std::vector<std::string> problems;
  for (const ServiceStatus& s : services) {
    if (!s.ok())
      problems.push_back(absl::StrCat(s.kind, " ", s.target, ": ", s.health, " ", s.error));
  }
  if (json) {
    nlohmann::json j;
    j["ok"] = problems.empty();
    j["services"] = nlohmann::json::array();
    for (const ServiceStatus& s : services) {
      nlohmann::json o = {
          {"kind", s.kind},        {"target", s.target},         {"health", s.health},
          {"robot", s.robot_name}, {"model_hash", s.model_hash}, {"details", s.details}};
      if (!s.error.empty()) o["error"] = s.error;
      j["services"].push_back(o);
    }
    j["problems"] = problems;
    std::cout << j.dump() << "\n";
  } else {
    for (const ServiceStatus& s : services) {
      std::string line = absl::StrFormat("%-10s %-24s %s", s.kind, s.target, s.health);
      if (!s.model_hash.empty()) {
        absl::StrAppend(&line, "  robot ", s.robot_name, "  model ", s.model_hash);
      } else if (s.kind == "collisiond" && s.robot_name == "none") {
        absl::StrAppend(&line, "  robot none (serves the models clients send)");
      }
      if (s.kind == "collisiond" && !planner_models.empty() &&
          s.details.contains("planner_models_held")) {
        absl::StrAppend(&line, "  holds ", s.details["planner_models_held"].size(), " of the ",
                        planner_models.size(), " planner models");
      }
      if (s.kind == "planner" && s.details.contains("collision")) {
        absl::StrAppend(&line, "  collision ", s.details["collision"].get<std::string>());
        const std::string target = s.details["collision_target"].get<std::string>();
        if (!target.empty()) absl::StrAppend(&line, " via ", target);
        const std::string box = s.details["machinebox"].get<std::string>();
        if (!box.empty()) absl::StrAppend(&line, "  machine box ", box);
      }
      if (s.details.contains("transport")) {
        absl::StrAppend(&line, "  (", s.details["transport"].get<std::string>(), ")");
      }
      std::cout << line << "\n";
      // Every robot of a planner, one line each (the first is its default when alone).
      if (s.kind == "planner" && s.details.contains("robots")) {
        for (const nlohmann::json& r : s.details["robots"]) {
          std::string robot_line = absl::StrFormat(
              "           robot %s (%s, %d joints, tip %s)  model %s", r["name"].get<std::string>(),
              r["model_name"].get<std::string>(), r["joints"].get<int>(),
              r["tip_link"].get<std::string>(), r["model_hash"].get<std::string>());
          const std::string box = r["machinebox"].get<std::string>();
          if (!box.empty()) absl::StrAppend(&robot_line, "  machine box ", box);
          const std::string pods = r["collision_target"].get<std::string>();
          if (!pods.empty()) absl::StrAppend(&robot_line, "  pods ", pods);
          std::cout << robot_line << "\n";
        }
      }
      if (!s.error.empty()) std::cout << "           " << s.error << "\n";
    }
    for (const std::string& p : problems) std::cout << "problem: " << p << "\n";
  }
  return problems.empty() ? 0 : 1;
}

// ------------------------------------------------------------------------------------------------
// move

constexpr char kMoveUsage[] =
    "hmi move --planner HOST:PORT [--robot-name NAME] (--scenario pick-place | --robot URDF "
    "[--scene YAML] --start-joints ...) (--goal-joints ... | --goal-pose x,y,z,rx,ry,rz) [--type "
    "connect|ptp|lin|circ|rrt] [--stream] [--out FILE]\n\n"
    "Plans on the planner and executes the plan on the planner's machine box (planner\n"
    "--machinebox; with several robots, --robot-name's own box). Planning starts from where the "
    "arm IS (the box's measured joints); a\n"
    "--start-joints given here must match them within the box's start tolerance (0.005 rad or\n"
    "m), else the move is refused. A scenario's own start is not used. --stream sends the\n"
    "trajectory to the box as a setpoint stream, one sample per box cycle, instead of whole.\n"
    "Exit codes: 0 executed, 1 refused or failed (planner's or box's message printed), 2 usage.";

int Move(const std::vector<std::string>& args) {
  cli::FlagSet flags(kMoveUsage);
  cli::ProblemFlags problem_flags;
  cli::PlannerFlags planner_flags;
  bool stream = false, quiet = false, wait_for_cell = false;
  std::string planner, out, client_id, robot_name;
  double deadline_s = 0;
  flags.Add("planner", &planner, "the planner service at HOST:PORT (started with --machinebox)");
  AddRobotNameFlag(&flags, &robot_name);
  flags.Add("stream", &stream, "execute as a setpoint stream (default: the whole trajectory)");
  flags.Add("wait-for-cell", &wait_for_cell,
            "in a shared cell: wait for the other arms' motions to be out of the way (until "
            "--deadline-s) instead of being refused");
  flags.Add("client-id", &client_id, "name the planner takes the box's control under");
  flags.Add("deadline-s", &deadline_s,
            "give up (stopping the arm) after this many seconds; 0: none");
  problem_flags.Register(&flags);
  planner_flags.Register(&flags);
  flags.Add("out", &out, "write the plan's JSON object (as hmi plan --out) to this file");
  flags.Add("quiet", &quiet, "no progress lines on stderr");
  rpc::TlsFlags tls;
  tls.Register(&flags);
  if (absl::Status s = flags.Parse(args); !s.ok()) return Fail(2, s);
  if (absl::Status s = rpc::ConfigureClientTransport(tls); !s.ok()) return Fail(2, s);
  if (flags.help_requested()) {
    std::cout << flags.Help();
    return 0;
  }
  if (planner.empty()) {
    return Fail(2, absl::InvalidArgumentError("hmi move needs --planner HOST:PORT"));
  }
  if (absl::Status s = flags.ExpectNoPositional(); !s.ok()) return Fail(2, s);
  if (!(deadline_s >= 0)) return Fail(2, absl::InvalidArgumentError("--deadline-s must be >= 0"));
  if (!(planner_flags.padding_m >= 0)) {
    return Fail(2, absl::InvalidArgumentError("--padding must be >= 0"));
  }
  const bool start_given = !problem_flags.start_joints.empty();
  absl::StatusOr<cli::Problem> problem = cli::LoadProblem(problem_flags);
  if (!problem.ok()) return Fail(2, problem.status());
  absl::StatusOr<planning::PlanRequest> request = cli::BuildRequest(*problem, planner_flags);
  if (!request.ok()) return Fail(2, request.status());
  if (absl::Status s = rpc::CheckRequestRepresentable(*request); !s.ok()) return Fail(2, s);

  const collision::AllowedCollisionMatrix acm =
      collision::ComputeAllowedCollisionMatrix(*problem->robot);
  const std::string collision_model_hash =
      collision::CollisionModelHash(*problem->robot, planner_flags.padding_m, acm);
  v1::PlanRequest wire;
  rpc::PlanRequestToProto(*request, &problem->scene, collision_model_hash,
                          problem->robot->content_hash(), &wire);
  // The planner plans from the measured joints; a start named here is only checked against them.
  if (!start_given) wire.clear_start();
  wire.set_robot_name(robot_name);
  wire.set_execute(stream ? v1::EXECUTE_MODE_STREAM : v1::EXECUTE_MODE_AFTER_PLANNING);
  wire.set_wait_for_cell(wait_for_cell);
  wire.set_client_id(client_id.empty() ? absl::StrCat("hmi-move-", getpid()) : client_id);

  auto stub = v1::PlannerService::NewStub(rpc::MakeChannel(planner));
  grpc::ClientContext context;
  SetTimeout(&context, deadline_s);
  std::unique_ptr<grpc::ClientReader<v1::PlanEvent>> reader = stub->PlanStream(&context, wire);
  const bool tty = isatty(STDERR_FILENO) == 1;
  bool line_open = false;
  int last_decile = -1;
  v1::PlanEvent event;
  std::optional<v1::PlanResponse> response;
  std::optional<v1::ExecutionResult> execution;
  while (reader->Read(&event)) {
    if (event.has_result()) {
      if (line_open) std::fprintf(stderr, "\n");
      line_open = false;
      response = std::move(*event.mutable_result());
      if (!quiet) {
        std::fprintf(stderr, "  planned in %.3f s; executing %.2f s of trajectory %s\n",
                     response->stats().planning_time_s(),
                     response->trajectory().points_size() > 0
                         ? response->trajectory()
                               .points(response->trajectory().points_size() - 1)
                               .time_from_start_s()
                         : 0.0,
                     stream ? "as a setpoint stream" : "on the machine box");
      }
    } else if (event.has_execution_result()) {
      execution = std::move(*event.mutable_execution_result());
    } else if (event.has_execution() && !quiet) {
      const v1::ExecutionProgress& p = event.execution();
      if (p.trajectory_end_s() <= 0) continue;
      const double fraction = p.trajectory_time_s() / p.trajectory_end_s();
      if (tty) {
        std::fprintf(stderr, "\r  ... executing %5.1f %% (t %.2f of %.2f s, cycle %lld)",
                     100 * fraction, p.trajectory_time_s(), p.trajectory_end_s(),
                     static_cast<long long>(p.cycle()));
        line_open = true;
      } else if (const int decile = static_cast<int>(fraction * 10); decile > last_decile) {
        last_decile = decile;
        std::fprintf(stderr, "  ... executing %3d %% (t %.2f of %.2f s)\n", decile * 10,
                     p.trajectory_time_s(), p.trajectory_end_s());
      }
    } else if (event.has_progress() && !quiet) {
      const v1::PlanProgress& p = event.progress();
      if (tty) {
        std::fprintf(stderr, "\r  ... iteration %d: tree %d nodes, closest %.3f m, %.1f s ",
                     p.iteration(), p.tree_size(), p.best_goal_distance_m(), p.elapsed_s());
        line_open = true;
      } else if (p.iteration() % 5000 == 0) {
        PrintProgressLine(p.iteration(), p.tree_size(), p.cd_queries(), p.best_goal_distance_m());
      }
    }
  }
  if (line_open) std::fprintf(stderr, "\n");
  const grpc::Status status = reader->Finish();

  // The plan, when there was one, is reported as hmi plan reports it, from the measured start.
  if (response.has_value()) {
    absl::StatusOr<planning::PlanResult> result = rpc::PlanResultFromProto(*response);
    if (result.ok() && !result->trajectory.points.empty()) {
      request->q_start = result->trajectory.points.front().positions;
    }
    const std::string model_hash =
        collision::CheckerHash(collision_model_hash, scene::SceneHash(problem->scene));
    if (!out.empty()) {
      std::ofstream file(out);
      file << cli::PlanToJson(*request, result, model_hash).dump(1) << "\n";
      if (!file) return Fail(1, absl::InternalError(absl::StrCat("cannot write --out ", out)));
    }
    std::cout << cli::PlanSummary(*problem, *request, result);
  }
  if (!status.ok()) {
    std::cout << "move failed: " << status.error_message() << "\n";
    return Fail(1, PlannerError(status, planner));
  }
  if (!response.has_value() || !execution.has_value()) {
    return Fail(1,
                absl::InternalError(absl::StrCat(
                    "planner ", planner, ": the stream ended without the plan and its execution")));
  }
  const v1::Trajectory& t = response->trajectory();
  const double duration_s =
      t.points_size() > 0 ? t.points(t.points_size() - 1).time_from_start_s() : 0;
  std::cout << absl::StrFormat(
      "executed on machine box %s (%s): %.3f s trajectory planned in %.3f s, %lld cycles played, "
      "max following error %.6f\n",
      execution->machinebox(), stream ? "setpoint stream" : "whole trajectory", duration_s,
      response->stats().planning_time_s(), static_cast<long long>(execution->cycles()),
      execution->max_following_error());
  return 0;
}

}  // namespace
}  // namespace vrc

int main(int argc, char** argv) {
  (void)vrc::rpc::ConfigureProcess();  // with no poll strategy it cannot fail
  std::vector<std::string> args(argv + 1, argv + argc);
  if (args.empty() || args[0] == "--help" || args[0] == "-h" || args[0] == "help") {
    std::cout << vrc::kUsage;
    return args.empty() ? 2 : 0;
  }
  const std::string command = args[0];
  args.erase(args.begin());
  if (command == "plan") return vrc::Plan(args);
  if (command == "status") return vrc::Status(args);
  if (command == "execute") return vrc::hmi::Execute(args);
  if (command == "move") return vrc::Move(args);
  std::fprintf(stderr, "hmi: unknown command '%s'\n%s", command.c_str(), vrc::kUsage);
  return 2;
}
