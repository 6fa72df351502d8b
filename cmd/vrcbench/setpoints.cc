#include "cmd/vrcbench/setpoints.h"

#include <grpcpp/grpcpp.h>

#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "absl/time/clock.h"
#include "absl/time/time.h"
#include "internal/cli/flags.h"
#include "internal/cli/problem.h"
#include "internal/common/mutex.h"
#include "internal/metrics/http_get.h"
#include "internal/metrics/prometheus_text.h"
#include "internal/process/child_process.h"
#include "internal/rpc/channel.h"
#include "internal/rpc/tls.h"
#include "internal/statistics/statistics.h"
#include "vrc/v1/machinebox.grpc.pb.h"

namespace vrc::bench {
namespace {

// The paper's planner-to-robot message latency at its 25 ms cycle (s).
constexpr double kPaperLatencyS = 0.004;

int Fail(int code, const absl::Status& s) {
  std::fprintf(stderr, "vrcbench setpoints: %s\n", std::string(s.message()).c_str());
  return code;
}

nlohmann::json Figures(const statistics::BucketHistogram& h) {
  const double max_bound = statistics::BucketMaxBound(h);
  return {{"count", h.count},
          {"mean_s", h.count > 0 ? h.sum / h.count : 0.0},
          {"p50_s", statistics::BucketQuantile(h, 0.5)},
          {"p99_s", statistics::BucketQuantile(h, 0.99)},
          // null when an observation fell beyond the last finite bucket.
          {"max_le_s", std::isfinite(max_bound) ? nlohmann::json(max_bound) : nlohmann::json()}};
}

struct RunConfig {
  int cycle_ms = 25;
  double seconds = 10;
  // The same lead in time at every cycle time: one 25 ms cycle. Shorter leads stall the 1 and 4 ms
  // streams on a loaded machine (a late setpoint mid-motion: the box holds, then refuses the
  // acceleration step to the next one).
  double lead_ms = 25;
  int lead = 1;  // cycles, from lead_ms at each cycle time
  double stall_ms = 200;
  double amplitude_rad = 0.05;
  std::string machinebox;
  // The box's and the bench's transport: the bench's certificate is also the box's (--tls-*),
  // and under TLS the box needs a policy that lets that identity stream (--authz-policy).
  rpc::TlsFlags tls;
  std::string authz_policy;
  // --flood: clients that, while the stream runs, each send large ExecuteTrajectory requests
  // (kFloodRequestS of trajectory, about 7 MiB, under the box's 8 MiB limit) one after the other
  // on a connection of their own; the box, controlled by the stream, refuses them. With it,
  // bursts of flood_connections idle TCP connections every kFloodBurstPeriodS.
  int flood = 0;
  int flood_connections = 1000;
  std::string vrcbench;  // this binary: the flood runs in a child process of it
};

constexpr double kFloodRequestS = 18 * 60.0;  // a hold of 18 minutes: 43,201 points
constexpr double kFloodBurstPeriodS = 2.0;
constexpr double kFloodBurstHoldS = 0.5;

// A trajectory that holds every joint 1 rad (or m) beyond its upper limit for duration_s, sampled
// at cycle_s: the size of a real one, and refused by any box that reads it.
v1::Trajectory Hold(const v1::MachineBoxState& state, double cycle_s, double duration_s) {
  v1::Trajectory t;
  for (const std::string& name : state.joint_names()) t.add_joint_names(name);
  t.set_cycle_s(cycle_s);
  const int points = static_cast<int>(duration_s / cycle_s) + 1;
  for (int k = 0; k < points; ++k) {
    v1::TrajectoryPoint* p = t.add_points();
    p->set_time_from_start_s(k * cycle_s);
    for (int j = 0; j < state.joint_names_size(); ++j) {
      p->add_positions(j < state.limits_size() ? state.limits(j).upper() + 1 : 1e3);
      p->add_velocities(0.0);
      p->add_accelerations(0.0);
    }
  }
  return t;
}

// The abuse that runs beside the stream (--flood): refused large requests and connection bursts.
class Flood {
 public:
  Flood(const std::string& address, const v1::MachineBoxState& state, int clients,
        int connections_per_burst)
      : address_(address), connections_per_burst_(connections_per_burst) {
    *request_.mutable_trajectory() = Hold(state, 0.025, kFloodRequestS);
    int port = 0;
    if (absl::SimpleAtoi(address.substr(address.rfind(':') + 1), &port)) port_ = port;
    // The bursts need descriptors beyond the usual 1024 of this process.
    rlimit limit{};
    if (getrlimit(RLIMIT_NOFILE, &limit) == 0 && limit.rlim_cur < limit.rlim_max) {
      limit.rlim_cur = limit.rlim_max;
      setrlimit(RLIMIT_NOFILE, &limit);
    }
    for (int k = 0; k < clients; ++k) threads_.emplace_back([this, k] { Client(k); });
    if (connections_per_burst_ > 0) threads_.emplace_back([this] { Bursts(); });
  }
  ~Flood() { Stop(); }

  void Stop() {
    stop_.store(true);
    for (std::thread& t : threads_) {
      if (t.joinable()) t.join();
    }
  }

  nlohmann::json Report() {
    MutexLock lock(&mu_);
    return {{"clients", static_cast<int>(threads_.size()) - (connections_per_burst_ > 0 ? 1 : 0)},
            {"request_bytes", request_.ByteSizeLong()},
            {"requests", refused_s_.size() + other_},
            {"refused", refused_s_.size()},
            {"other_outcomes", other_},
            {"last_other", last_other_},
            {"refusal_p50_s", statistics::NearestRankQuantile(refused_s_, 0.5)},
            {"refusal_max_s",
             refused_s_.empty() ? 0.0 : *std::max_element(refused_s_.begin(), refused_s_.end())},
            {"connection_bursts", bursts_},
            {"connections_per_burst", connections_per_burst_},
            {"connections_opened", connections_opened_}};
  }

 private:
  void Client(int k) {
    grpc::ChannelArguments args;
    args.SetInt("grpc.use_local_subchannel_pool", 1);  // a connection of its own
    auto stub = v1::MachineBoxService::NewStub(
        grpc::CreateCustomChannel(address_, rpc::DefaultChannelCredentials(), args));
    v1::ExecuteTrajectoryRequest request = request_;
    request.set_client_id(absl::StrCat("flood-", k));
    while (!stop_.load()) {
      grpc::ClientContext context;
      context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
      const auto start = std::chrono::steady_clock::now();
      auto reader = stub->ExecuteTrajectory(&context, request);
      v1::ExecutionFeedback f;
      while (reader->Read(&f)) {
      }
      const grpc::Status s = reader->Finish();
      const double seconds =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      MutexLock lock(&mu_);
      if (s.error_code() == grpc::StatusCode::FAILED_PRECONDITION) {
        refused_s_.push_back(seconds);
      } else {
        ++other_;
        last_other_ = absl::StrCat(s.error_code(), ": ", s.error_message());
      }
    }
  }

  void Bursts() {
    while (!stop_.load()) {
      std::vector<int> fds;
      for (int i = 0; i < connections_per_burst_ && !stop_.load(); ++i) {
        const int fd = process::ConnectLoopback(port_);
        if (fd >= 0) fds.push_back(fd);
      }
      {
        MutexLock lock(&mu_);
        ++bursts_;
        connections_opened_ += static_cast<int64_t>(fds.size());
      }
      std::this_thread::sleep_for(
          std::chrono::milliseconds(static_cast<int>(kFloodBurstHoldS * 1e3)));
      for (int fd : fds) close(fd);
      for (int i = 0; i < 20 && !stop_.load(); ++i) {
        std::this_thread::sleep_for(std::chrono::milliseconds(
            static_cast<int>((kFloodBurstPeriodS - kFloodBurstHoldS) * 1e3 / 20)));
      }
    }
  }

  const std::string address_;
  const int connections_per_burst_;
  int port_ = 0;
  v1::ExecuteTrajectoryRequest request_;
  std::atomic<bool> stop_{false};
  std::vector<std::thread> threads_;
  Mutex mu_;
  std::vector<double> refused_s_ ABSL_GUARDED_BY(mu_);
  int64_t other_ ABSL_GUARDED_BY(mu_) = 0;
  std::string last_other_ ABSL_GUARDED_BY(mu_);
  int64_t bursts_ ABSL_GUARDED_BY(mu_) = 0;
  int64_t connections_opened_ ABSL_GUARDED_BY(mu_) = 0;
};

// One machinebox at one cycle time: the stream, then the box's figures. An error is returned
// only when the bench cannot run; a stream the box ended early is reported in the row.
absl::StatusOr<nlohmann::json> RunOne(const RunConfig& config) {
  const int stall_cycles =
      std::max(4, static_cast<int>(std::ceil(config.stall_ms / config.cycle_ms)));
  std::vector<std::string> box_args = config.tls.ServerArgs();
  if (!config.authz_policy.empty()) {
    for (const std::string& a : {std::string("--authz-policy"), config.authz_policy}) {
      box_args.push_back(a);
    }
  }
  for (const std::string& a :
       {std::string("--listen"), std::string("127.0.0.1:0"), std::string("--metrics-listen"),
        std::string("127.0.0.1:0"), std::string("--can"), std::string("virtual"),
        std::string("--cycle-ms"), absl::StrCat(config.cycle_ms), std::string("--stall-cycles"),
        absl::StrCat(stall_cycles)}) {
    box_args.push_back(a);
  }
  absl::StatusOr<std::unique_ptr<process::ChildProcess>> box =
      process::ChildProcess::Start(config.machinebox, std::move(box_args));
  if (!box.ok()) return box.status();
  auto channel = rpc::MakeChannel((*box)->address());
  auto stub = v1::MachineBoxService::NewStub(channel);
  v1::MachineBoxState state;
  {
    grpc::ClientContext c;
    c.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
    grpc::Status s = stub->GetState(&c, v1::GetStateRequest(), &state);
    if (!s.ok()) return absl::UnavailableError(absl::StrCat("GetState: ", s.error_message()));
  }
  const int n = state.joint_names_size();
  if (n == 0 || state.measured().values_size() != n || state.limits_size() != n) {
    return absl::InternalError(absl::StrCat("machinebox reports ", n, " joints, ",
                                            state.measured().values_size(), " measured, ",
                                            state.limits_size(), " limits"));
  }

  // The motion: every joint q0 + dir * A * (1 - cos(2 pi t / T)) over one period T = the run,
  // starting and ending at rest at the measured position; dir points into the joint's range, A
  // shrunk so that velocity and acceleration stay within half their limits.
  const double cycle_s = config.cycle_ms * 1e-3;
  const int points = static_cast<int>(std::lround(config.seconds / cycle_s)) + 1;
  const double w = 2 * M_PI / config.seconds;
  std::vector<double> q0(n), amplitude(n);
  for (int j = 0; j < n; ++j) {
    const v1::JointLimits& l = state.limits(j);
    q0[j] = state.measured().values(j);
    double a = std::min(
        {config.amplitude_rad, 0.5 * l.max_velocity() / w, 0.5 * l.max_acceleration() / (w * w)});
    const double room_up = l.upper() - q0[j], room_down = q0[j] - l.lower();
    a = std::min(a, 0.25 * std::max(room_up, room_down));
    amplitude[j] = room_up >= room_down ? a : -a;
  }
  auto setpoint = [&](int64_t k, v1::SetpointMessage* m) {
    const double t = static_cast<double>(k) * cycle_s;
    for (int j = 0; j < n; ++j) {
      m->mutable_positions()->add_values(q0[j] + amplitude[j] * 0.5 * (1 - std::cos(w * t)));
    }
  };

  absl::StatusOr<std::string> text = metrics::HttpGet((*box)->metrics_address(), "/metrics");
  if (!text.ok()) return text.status();
  const std::vector<std::string> names = {"vrc_machinebox_setpoint_transport_latency_seconds",
                                          "vrc_machinebox_setpoint_queueing_latency_seconds",
                                          "vrc_machinebox_cycle_jitter_seconds",
                                          "vrc_machinebox_cycle_period_seconds"};
  const std::string missed_name = "vrc_machinebox_missed_cycles_total";
  std::vector<statistics::BucketHistogram> before;
  for (const std::string& name : names) {
    absl::StatusOr<statistics::BucketHistogram> h = metrics::ParseHistogram(*text, name);
    if (!h.ok()) return h.status();
    before.push_back(*h);
  }
  absl::StatusOr<double> missed_before = metrics::ParseSample(*text, missed_name);
  if (!missed_before.ok()) return missed_before.status();

  // The stream, paced by the feedback: the setpoints 0..lead-1 first; then on the feedback of
  // cycle c every setpoint up to the slot of cycle c + lead (the slot of setpoint s is the
  // cycle that played setpoint 0, plus s).
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() +
                       std::chrono::milliseconds(static_cast<int64_t>(config.seconds * 1e3)) +
                       std::chrono::seconds(60));
  auto stream = stub->StreamSetpoints(&context);
  using Steady = std::chrono::steady_clock;
  std::vector<Steady::time_point> sent_at(static_cast<size_t>(points));
  int64_t next = 0;
  bool closed = false, write_failed = false;
  auto send_up_to = [&](int64_t last) {
    for (; next <= last && next < points && !write_failed; ++next) {
      v1::SetpointMessage m;
      if (next == 0) m.set_client_id("vrcbench");
      m.set_sequence(next);
      setpoint(next, &m);
      sent_at[static_cast<size_t>(next)] = Steady::now();
      m.set_client_send_time_unix_ns(absl::ToUnixNanos(absl::Now()));
      write_failed = !stream->Write(m);
    }
    if (next == points && !closed && !write_failed) {
      closed = true;
      write_failed = !stream->WritesDone();
    }
  };
  send_up_to(config.lead - 1);
  int64_t first_cycle = -1, feedback = 0, played = 0, late = 0, stalls = 0, last_played = -1;
  std::vector<double> roundtrip_s;
  // The client's view of the cycle: the time between consecutive feedback messages (the box's
  // cycle plus the transport's jitter), per cycle of difference.
  std::vector<double> feedback_gap_s;
  Steady::time_point last_feedback_at{};
  int64_t last_feedback_cycle = -1;
  std::unique_ptr<process::ChildProcess> flood_child;
  bool flood_stopped = false;
  const std::string flood_report =
      absl::StrCat("/tmp/vrcbench-flood-", getpid(), "-", config.cycle_ms, ".json");
  v1::StreamFeedback f;
  while (stream->Read(&f)) {
    ++feedback;
    const Steady::time_point now = Steady::now();
    if (last_feedback_cycle >= 0 && f.cycle() > last_feedback_cycle) {
      feedback_gap_s.push_back(std::chrono::duration<double>(now - last_feedback_at).count() /
                               static_cast<double>(f.cycle() - last_feedback_cycle));
    }
    last_feedback_at = now;
    last_feedback_cycle = f.cycle();
    // The flood starts once the stream plays (the box is controlled and busy), in a process of
    // its own, as other clients' would be: in this one its gRPC threads and its 7 MiB messages
    // would starve the stream's own sending (stalls of the client, not of the box).
    if (config.flood > 0 && flood_child == nullptr && f.stream_sequence() >= 0) {
      std::vector<std::string> flood_args = {"setpoints",
                                             "--flood-target",
                                             (*box)->address(),
                                             "--flood",
                                             absl::StrCat(config.flood),
                                             "--flood-connections",
                                             absl::StrCat(config.flood_connections)};
      for (const std::string& a : config.tls.ServerArgs()) flood_args.push_back(a);
      process::StartOptions options;
      options.await = process::StartOptions::Await::kNothing;
      options.output_path = flood_report;
      absl::StatusOr<std::unique_ptr<process::ChildProcess>> child =
          process::ChildProcess::Start(config.vrcbench, flood_args, options);
      if (!child.ok()) return child.status();
      flood_child = *std::move(child);
    }
    if (f.late()) ++late;
    if (f.stream_sequence() >= 0) {
      ++played;
      last_played = f.stream_sequence();
      if (first_cycle < 0) first_cycle = f.cycle() - f.stream_sequence();
      if (f.stream_sequence() < points) {
        roundtrip_s.push_back(std::chrono::duration<double>(
                                  Steady::now() - sent_at[static_cast<size_t>(f.stream_sequence())])
                                  .count());
      }
    } else if (first_cycle >= 0 && f.state() == v1::MACHINE_STATE_STREAM &&
               last_played < points - 1) {
      ++stalls;  // a slot whose setpoint had not arrived
    }
    if (first_cycle >= 0) send_up_to(f.cycle() - first_cycle + config.lead);
    // Every setpoint is sent: the flood ends while the box still plays the queued ones (after
    // the stream the box is idle and free, and takes a request whole).
    if (closed && flood_child != nullptr && !flood_stopped) {
      flood_child->Signal(SIGTERM);
      flood_stopped = true;
    }
  }
  const grpc::Status finished = stream->Finish();
  nlohmann::json flood_figures;  // null without --flood
  if (flood_child != nullptr) {
    if (!flood_stopped) flood_child->Signal(SIGTERM);
    absl::StatusOr<int> code = flood_child->Wait(60);
    if (!code.ok() || *code != 0) {
      return absl::InternalError(absl::StrCat("the flood process failed (", flood_report, ")"));
    }
    // Its stderr shares the file: the report is its last line that is a JSON object.
    std::ifstream in(flood_report);
    std::string line, report;
    while (std::getline(in, line)) {
      if (!line.empty() && line.front() == '{') report = line;
    }
    std::remove(flood_report.c_str());
    flood_figures = nlohmann::json::parse(report, nullptr, /*allow_exceptions=*/false);
    if (report.empty() || flood_figures.is_discarded()) {
      return absl::InternalError("the flood process printed no JSON report");
    }
  }

  text = metrics::HttpGet((*box)->metrics_address(), "/metrics");
  if (!text.ok()) return text.status();
  nlohmann::json row = {{"cycle_ms", config.cycle_ms},
                        {"seconds", config.seconds},
                        {"lead", config.lead},
                        {"stall_cycles", stall_cycles},
                        {"setpoints", points},
                        {"sent", next},
                        {"feedback", feedback},
                        {"played", played},
                        {"late", late},
                        {"stalls", stalls},
                        {"stream_status", finished.ok() ? std::string("OK")
                                                        : absl::StrCat(finished.error_code(), ": ",
                                                                       finished.error_message())}};
  const std::vector<std::string> keys = {"transport", "queueing", "jitter", "period"};
  for (size_t i = 0; i < names.size(); ++i) {
    absl::StatusOr<statistics::BucketHistogram> after = metrics::ParseHistogram(*text, names[i]);
    if (!after.ok()) return after.status();
    absl::StatusOr<statistics::BucketHistogram> window = statistics::Difference(*after, before[i]);
    if (!window.ok()) return window.status();
    row[keys[i]] = Figures(*window);
  }
  absl::StatusOr<double> missed_after = metrics::ParseSample(*text, missed_name);
  if (!missed_after.ok()) return missed_after.status();
  row["missed_cycles"] = *missed_after - *missed_before;
  // The box's own start-to-start periods are the cycle gap: p50/p99 from its histogram
  // (bucketed), the maximum exact (its gauge, since the box started: this run's box); the
  // feedback's arrival gaps are exact but include the transport.
  absl::StatusOr<double> period_max =
      metrics::ParseSample(*text, "vrc_machinebox_cycle_period_max_seconds");
  if (!period_max.ok()) return period_max.status();
  row["cycle_gap"] = {
      {"p50_s", row["period"]["p50_s"]}, {"p99_s", row["period"]["p99_s"]}, {"max_s", *period_max}};
  double max_gap = 0;
  for (double x : feedback_gap_s) max_gap = std::max(max_gap, x);
  row["feedback_gap"] = {{"count", feedback_gap_s.size()},
                         {"p50_s", statistics::NearestRankQuantile(feedback_gap_s, 0.5)},
                         {"p99_s", statistics::NearestRankQuantile(feedback_gap_s, 0.99)},
                         {"max_s", max_gap}};
  row["flood"] = flood_figures;
  double max_rt = 0, sum_rt = 0;
  for (double x : roundtrip_s) {
    max_rt = std::max(max_rt, x);
    sum_rt += x;
  }
  row["send_to_feedback"] = {{"count", roundtrip_s.size()},
                             {"mean_s", roundtrip_s.empty() ? 0.0 : sum_rt / roundtrip_s.size()},
                             {"p50_s", statistics::NearestRankQuantile(roundtrip_s, 0.5)},
                             {"p99_s", statistics::NearestRankQuantile(roundtrip_s, 0.99)},
                             {"max_s", max_rt}};
  return row;
}

// --flood-target: the flood against `address` until SIGTERM or SIGINT, then its figures as JSON
// on stdout. The exit code: 0, or 1 when the box cannot be reached.
int RunFlood(const std::string& address, int clients, int connections_per_burst) {
  // Blocked before any thread starts, so that every thread inherits the mask and sigwait below
  // takes the signal.
  sigset_t stop;
  sigemptyset(&stop);
  sigaddset(&stop, SIGTERM);
  sigaddset(&stop, SIGINT);
  pthread_sigmask(SIG_BLOCK, &stop, nullptr);
  auto stub = v1::MachineBoxService::NewStub(rpc::MakeChannel(address));
  v1::MachineBoxState state;
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
  if (grpc::Status s = stub->GetState(&context, v1::GetStateRequest(), &state); !s.ok()) {
    return Fail(1, absl::UnavailableError(absl::StrCat("GetState: ", s.error_message())));
  }
  Flood flood(address, state, clients, connections_per_burst);
  int signal_number = 0;
  sigwait(&stop, &signal_number);
  flood.Stop();
  std::cout << flood.Report().dump() << "\n";
  return 0;
}

std::string Ms(const nlohmann::json& v) {
  if (v.is_null()) return ">10000";
  return absl::StrFormat("%.3f", v.get<double>() * 1e3);
}

}  // namespace

int Setpoints(const std::vector<std::string>& args) {
  cli::FlagSet flags("vrcbench setpoints [flags]");
  std::string cycles = "25,4,1";
  RunConfig config;
  bool json = false;
  flags.Add("cycles-ms", &cycles, "comma-separated interpolation cycles (ms), one box per cycle");
  flags.Add("seconds", &config.seconds, "stream length per cycle time (s)");
  flags.Add("lead-ms", &config.lead_ms,
            "how far ahead the client sends: on the feedback of cycle c, the setpoints up to "
            "cycle c + L, L = max(1, round(lead-ms / cycle)) (a late setpoint stalls the motion, "
            "which the box then refuses: keep L above the client's and the box's hiccups)");
  flags.Add("stall-ms", &config.stall_ms,
            "the box's watchdog: --stall-cycles = max(4, stall-ms / cycle)");
  flags.Add("amplitude", &config.amplitude_rad,
            "peak excursion of every joint from its start (rad or m; shrunk to fit its limits)");
  flags.Add("machinebox", &config.machinebox, "machinebox binary (default: beside vrcbench)");
  flags.Add("json", &json, "print all figures as one JSON object");
  flags.Add("flood", &config.flood,
            "abuse the box while it streams: N clients each sending ~7 MiB ExecuteTrajectory "
            "requests that the box (controlled by the stream) refuses, one after the other on "
            "connections of their own, and bursts of --flood-connections idle connections every "
            "2 s; 0: none");
  flags.Add("flood-connections", &config.flood_connections,
            "with --flood: idle TCP connections opened per burst (held 0.5 s)");
  std::string flood_target;
  flags.Add("flood-target", &flood_target,
            "internal (what --flood starts in a child process): only flood the box at "
            "HOST:PORT until SIGTERM, then print the flood's figures as JSON");
  config.tls.Register(&flags);
  flags.Add("authz-policy", &config.authz_policy,
            "the box's authorization policy (needed with TLS: it must let the bench's identity "
            "call StreamSetpoints)");
  if (absl::Status s = flags.Parse(args); !s.ok()) return Fail(2, s);
  if (absl::Status s = rpc::ConfigureClientTransport(config.tls); !s.ok()) return Fail(2, s);
  if (config.tls.tls() && config.authz_policy.empty()) {
    return Fail(2, absl::InvalidArgumentError(
                       "with --tls-cert the box moves for no one without --authz-policy"));
  }
  if (flags.help_requested()) {
    std::cout << flags.Help();
    return 0;
  }
  if (!(config.seconds > 0)) {
    return Fail(
        2, absl::InvalidArgumentError(absl::StrCat("--seconds ", config.seconds, " must be > 0")));
  }
  if (!(config.lead_ms >= 0)) {
    return Fail(
        2, absl::InvalidArgumentError(absl::StrCat("--lead-ms ", config.lead_ms, " must be >= 0")));
  }
  if (config.flood < 0 || config.flood_connections < 0) {
    return Fail(2, absl::InvalidArgumentError(
                       absl::StrCat("--flood ", config.flood, " and --flood-connections ",
                                    config.flood_connections, " must be >= 0")));
  }
  if (!flood_target.empty()) return RunFlood(flood_target, config.flood, config.flood_connections);
  if (!(config.amplitude_rad > 0)) {
    return Fail(2, absl::InvalidArgumentError(
                       absl::StrCat("--amplitude ", config.amplitude_rad, " must be > 0")));
  }
  std::vector<int> cycle_list;
  for (absl::string_view c : absl::StrSplit(cycles, ',', absl::SkipEmpty())) {
    int ms = 0;
    if (!absl::SimpleAtoi(c, &ms) || ms < 1 || ms > 50) {
      return Fail(2, absl::InvalidArgumentError(
                         absl::StrCat("--cycles-ms: '", c, "' is not a cycle of 1..50 ms")));
    }
    cycle_list.push_back(ms);
  }
  if (cycle_list.empty()) return Fail(2, absl::InvalidArgumentError("--cycles-ms is empty"));
  if (config.machinebox.empty()) config.machinebox = cli::ExecutableDir() + "/machinebox";
  config.vrcbench = cli::ExecutableDir() + "/vrcbench";

  nlohmann::json rows = nlohmann::json::array();
  bool all_ok = true;
  for (int ms : cycle_list) {
    config.cycle_ms = ms;
    config.lead = std::max(1, static_cast<int>(std::lround(config.lead_ms / ms)));
    absl::StatusOr<nlohmann::json> row = RunOne(config);
    if (!row.ok()) return Fail(1, row.status());
    all_ok = all_ok && (*row)["stream_status"] == "OK";
    rows.push_back(*std::move(row));
  }
  const std::string source =
      "transport, queueing, jitter, period: the box's /metrics histograms over the stream "
      "(p50/p99 interpolated in 1-2-5 buckets, mean exact, max_le = bucket bound); missed "
      "cycles: its counter; late, stalls, send_to_feedback: the client's view of the feedback";
  if (json) {
    std::cout << nlohmann::json{{"experiment", "setpoints"},
                                {"source", source},
                                {"paper_latency_s", kPaperLatencyS},
                                {"paper_cycle_ms", 25},
                                {"lead_ms", config.lead_ms},
                                {"flood", config.flood},
                                {"rows", rows}}
                     .dump(1)
              << "\n";
    return all_ok ? 0 : 1;
  }
  std::printf(
      "machinebox --can virtual on loopback, %.3g s stream per cycle, lead %.3g ms (at least "
      "one cycle); all in ms\n%s\n",
      config.seconds, config.lead_ms, source.c_str());
  std::printf("%5s %4s %6s %4s %5s %6s | %-31s | %-31s | %-31s | %-31s | %s\n", "cycle", "lead",
              "sent", "late", "stall", "missed", "transport mean/p50/p99/max",
              "queueing mean/p50/p99/max", "jitter mean/p50/p99/max",
              "send->feedback mean/p50/p99/max", "paper");
  for (const nlohmann::json& r : rows) {
    auto four = [&](const nlohmann::json& h, const char* max_key) {
      return absl::StrCat(Ms(h["mean_s"]), "/", Ms(h["p50_s"]), "/", Ms(h["p99_s"]), "/",
                          Ms(h[max_key]));
    };
    const std::string paper =
        r["cycle_ms"] == 25 ? absl::StrFormat("~%.0f", kPaperLatencyS * 1e3) : "-";
    std::printf("%5d %4d %6lld %4lld %5lld %6.0f | %-31s | %-31s | %-31s | %-31s | %s\n",
                r["cycle_ms"].get<int>(), r["lead"].get<int>(),
                static_cast<long long>(r["sent"].get<int64_t>()),
                static_cast<long long>(r["late"].get<int64_t>()),
                static_cast<long long>(r["stalls"].get<int64_t>()),
                r["missed_cycles"].get<double>(), four(r["transport"], "max_le_s").c_str(),
                four(r["queueing"], "max_le_s").c_str(), four(r["jitter"], "max_le_s").c_str(),
                four(r["send_to_feedback"], "max_s").c_str(), paper.c_str());
    if (!r["flood"].is_null()) {
      const nlohmann::json& fl = r["flood"];
      std::printf(
          "      flood: %d clients, %lld of %lld requests refused (p50 %.3f s, max %.3f s), "
          "%lld bursts of %d connections; cycle gap p50/p99/max %s/%s/%s\n",
          fl["clients"].get<int>(), static_cast<long long>(fl["refused"].get<int64_t>()),
          static_cast<long long>(fl["requests"].get<int64_t>()), fl["refusal_p50_s"].get<double>(),
          fl["refusal_max_s"].get<double>(),
          static_cast<long long>(fl["connection_bursts"].get<int64_t>()),
          fl["connections_per_burst"].get<int>(), Ms(r["cycle_gap"]["p50_s"]).c_str(),
          Ms(r["cycle_gap"]["p99_s"]).c_str(), Ms(r["cycle_gap"]["max_s"]).c_str());
    }
    if (r["stream_status"] != "OK") {
      std::printf("      stream ended: %s\n", r["stream_status"].get<std::string>().c_str());
    }
  }
  return all_ok ? 0 : 1;
}

}  // namespace vrc::bench
