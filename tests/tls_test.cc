// Mutual TLS, identities and roles (issue 14, items 1-2) on the real binaries over loopback, with
// certificates made by scripts/make-certs.sh into a temporary directory: a TLS server refuses a
// client without a certificate, with one of another CA, an expired one (and a client refuses an
// expired server certificate), and a plaintext one; accepts its CA's; --health-listen answers
// probes without a certificate and serves nothing else; a
// certificate replaced on disk is presented by the next connection without a restart; the
// authorization policy allows and refuses per identity and method (PERMISSION_DENIED naming both,
// counted in vrc_server_calls_refused_total), and a changed policy file is picked up; the machine
// box moves for no one until a policy names who may; a viewer may plan but not execute through
// the planner; plaintext needs --plaintext.
#include <gmock/gmock.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <stdlib.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/str_cat.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "internal/metrics/http_get.h"
#include "internal/rpc/tls.h"
#include "internal/testing/service_process.h"
#include "nlohmann/json.hpp"
#include "vrc/v1/collision.grpc.pb.h"
#include "vrc/v1/machinebox.grpc.pb.h"
#include "vrc/v1/planner.grpc.pb.h"

namespace vrc {
namespace {

using testing::Bin;
using testing::Exec;
using ::testing::HasSubstr;

std::string g_dir;    // the certificates of the test CA
std::string g_other;  // a planner certificate of another CA

class TlsTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    char pattern[] = "/tmp/vrc-tls-test-XXXXXX";
    ASSERT_NE(mkdtemp(pattern), nullptr);
    g_dir = std::string(pattern) + "/ca";
    g_other = std::string(pattern) + "/other";
    const std::string script = std::string(VRC_SOURCE_DIR) + "/scripts/make-certs.sh";
    ASSERT_EQ(Exec(script + " " + g_dir + " 2>&1").exit_code, 0);
    ASSERT_EQ(Exec(script + " " + g_other + " --names planner --ca-subject '/CN=other CA' 2>&1")
                  .exit_code,
              0);
  }
  static void TearDownTestSuite() {
    std::filesystem::remove_all(std::filesystem::path(g_dir).parent_path());
  }

  static std::vector<std::string> ServerTls(const std::string& name,
                                            const std::string& dir = g_dir) {
    return {"--tls-cert", dir + "/" + name + ".pem", "--tls-key", dir + "/" + name + ".key",
            "--tls-ca",   g_dir + "/ca.pem"};
  }
  // A channel of its own connection (no subchannel shared with another channel of the test).
  static std::shared_ptr<grpc::Channel> Channel(const std::string& address, rpc::TlsFlags tls) {
    absl::StatusOr<std::shared_ptr<grpc::ChannelCredentials>> credentials =
        rpc::MakeChannelCredentials(tls);
    EXPECT_TRUE(credentials.ok()) << credentials.status();
    grpc::ChannelArguments args;
    args.SetInt(GRPC_ARG_USE_LOCAL_SUBCHANNEL_POOL, 1);
    return grpc::CreateCustomChannel(address, *credentials, args);
  }
  static std::shared_ptr<grpc::Channel> As(const std::string& address, const std::string& name,
                                           const std::string& dir = g_dir) {
    return Channel(address, {.cert = dir + "/" + name + ".pem",
                             .key = dir + "/" + name + ".key",
                             .ca = g_dir + "/ca.pem",
                             .plaintext = false,
                             .reload_s = 10});
  }
  static std::unique_ptr<grpc::ClientContext> Context() {
    auto context = std::make_unique<grpc::ClientContext>();
    context->set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
    return context;
  }
  static grpc::Status Health(const std::shared_ptr<grpc::Channel>& channel) {
    grpc::health::v1::HealthCheckResponse response;
    return grpc::health::v1::Health::NewStub(channel)->Check(
        Context().get(), grpc::health::v1::HealthCheckRequest(), &response);
  }
  static grpc::Status ModelInfo(const std::shared_ptr<grpc::Channel>& channel) {
    v1::ModelInfo response;
    return v1::CollisionService::NewStub(channel)->GetModelInfo(
        Context().get(), v1::GetModelInfoRequest(), &response);
  }
  static grpc::Status BoxStop(const std::shared_ptr<grpc::Channel>& channel) {
    v1::StopRequest request;
    request.set_client_id("test");
    v1::CommandResponse response;
    return v1::MachineBoxService::NewStub(channel)->Stop(Context().get(), request, &response);
  }
  static grpc::Status BoxState(const std::shared_ptr<grpc::Channel>& channel) {
    v1::MachineBoxState response;
    return v1::MachineBoxService::NewStub(channel)->GetState(Context().get(), v1::GetStateRequest(),
                                                             &response);
  }
  static std::unique_ptr<testing::ServiceProcess> Start(const std::string& program,
                                                        std::vector<std::string> args) {
    for (const char* a : {"--listen", "127.0.0.1:0"}) args.push_back(a);
    if (std::find(args.begin(), args.end(), "--metrics-listen") == args.end()) {
      for (const char* a : {"--metrics-listen", "none"}) args.push_back(a);
    }
    absl::StatusOr<std::unique_ptr<testing::ServiceProcess>> p =
        testing::ServiceProcess::Start(Bin(program), std::move(args));
    EXPECT_TRUE(p.ok()) << p.status();
    return p.ok() ? *std::move(p) : nullptr;
  }
  // The value of `sample` (with its labels) on the process's /metrics page; -1 when absent.
  static double Metric(const testing::ServiceProcess& p, const std::string& sample) {
    absl::StatusOr<std::string> page = metrics::HttpGet(p.metrics_address(), "/metrics");
    EXPECT_TRUE(page.ok()) << page.status();
    if (!page.ok()) return -1;
    const size_t at = page->find("\n" + sample + " ");
    if (at == std::string::npos) return -1;
    return std::stod(page->substr(at + sample.size() + 2));
  }
  static void WriteFile(const std::string& path, const std::string& text) {
    const std::string tmp = path + ".new";
    std::ofstream(tmp) << text;
    std::filesystem::rename(tmp, path);
  }
};

TEST_F(TlsTest, ServerRefusesClientsWithoutACertificateOfItsCa) {
  auto pod = Start("collisiond", ServerTls("collisiond"));
  ASSERT_NE(pod, nullptr);
  const std::string& address = pod->address();
  // Its CA's planner (no policy: every identity of the CA).
  EXPECT_TRUE(ModelInfo(As(address, "planner")).ok());
  EXPECT_TRUE(ModelInfo(As(address, "viewer")).ok());
  // The pod tells how the call came (GetModelInfo's transport), and hmi presents a certificate.
  const testing::ExecResult status = Exec(
      absl::StrCat(Bin("hmi"), " status --collisiond ", address, " --tls-cert ", g_dir,
                   "/operator.pem --tls-key ", g_dir, "/operator.key --tls-ca ", g_dir, "/ca.pem"));
  EXPECT_EQ(status.exit_code, 0) << status.out;
  EXPECT_THAT(status.out, HasSubstr("SERVING  robot powercube6"));
  EXPECT_THAT(status.out, HasSubstr("(mutual TLS, caller 'spiffe://vrc/operator')"));
  // No client certificate: the handshake fails.
  grpc::Status none = ModelInfo(Channel(
      address,
      {.cert = "", .key = "", .ca = g_dir + "/ca.pem", .plaintext = false, .reload_s = 10}));
  EXPECT_EQ(none.error_code(), grpc::StatusCode::UNAVAILABLE) << none.error_message();
  // A certificate of another CA (same name, same SANs).
  grpc::Status other = ModelInfo(As(address, "planner", g_other));
  EXPECT_EQ(other.error_code(), grpc::StatusCode::UNAVAILABLE) << other.error_message();
  // Plaintext.
  grpc::Status plain = ModelInfo(Channel(address, {}));
  EXPECT_EQ(plain.error_code(), grpc::StatusCode::UNAVAILABLE) << plain.error_message();
  // The client checks the server too: a server certificate of another CA is refused.
  auto impostor = Start("collisiond", {"--tls-cert", g_other + "/planner.pem", "--tls-key",
                                       g_other + "/planner.key", "--tls-ca", g_dir + "/ca.pem"});
  ASSERT_NE(impostor, nullptr);
  grpc::Status fake = ModelInfo(As(impostor->address(), "planner"));
  EXPECT_EQ(fake.error_code(), grpc::StatusCode::UNAVAILABLE) << fake.error_message();
}

// The kubelet's gRPC probe presents no certificate: --health-listen serves it health on a
// plaintext port of its own, and nothing else, while the main port still wants mutual TLS.
TEST_F(TlsTest, HealthPortAnswersProbesWithoutACertificateAndServesNothingElse) {
  auto pod = Start("collisiond", [] {
    std::vector<std::string> args = ServerTls("collisiond");
    for (const char* a : {"--health-listen", "127.0.0.1:0"}) args.push_back(a);
    return args;
  }());
  ASSERT_NE(pod, nullptr);
  ASSERT_FALSE(pod->health_address().empty());
  ASSERT_NE(pod->health_address(), pod->address());
  const auto probe = Channel(pod->health_address(), {});
  EXPECT_TRUE(Health(probe).ok());
  grpc::health::v1::HealthCheckRequest request;
  request.set_service("vrc.v1.CollisionService");
  grpc::health::v1::HealthCheckResponse response;
  ASSERT_TRUE(
      grpc::health::v1::Health::NewStub(probe)->Check(Context().get(), request, &response).ok());
  EXPECT_EQ(response.status(), grpc::health::v1::HealthCheckResponse::SERVING);
  // Only health is registered there: the collision service is not reachable without a
  // certificate, on either port.
  const grpc::Status on_health_port = ModelInfo(probe);
  EXPECT_EQ(on_health_port.error_code(), grpc::StatusCode::UNIMPLEMENTED)
      << on_health_port.error_message();
  const grpc::Status plain_main = ModelInfo(Channel(pod->address(), {}));
  EXPECT_EQ(plain_main.error_code(), grpc::StatusCode::UNAVAILABLE) << plain_main.error_message();
  EXPECT_TRUE(ModelInfo(As(pod->address(), "planner")).ok());
  // On SIGTERM the health port turns NOT_SERVING (or is gone once the pod drained): a probe sees
  // the pod leave. (Polled: the signal takes a moment to arrive.)
  pod->Signal(SIGTERM);
  bool left = false;
  for (int i = 0; i < 100 && !left; ++i) {
    const grpc::Status after = grpc::health::v1::Health::NewStub(probe)->Check(
        Context().get(), grpc::health::v1::HealthCheckRequest(), &response);
    left = !after.ok() || response.status() == grpc::health::v1::HealthCheckResponse::NOT_SERVING;
    if (!left) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  EXPECT_TRUE(left) << "the health port still said SERVING 5 s after SIGTERM";
  EXPECT_EQ(pod->Wait(10).value_or(-1), 0);
}

// A planner certificate of the test CA that expired in 2020 (openssl ca can backdate; make-certs.sh
// cannot). Returns its directory (planner.pem, planner.key), "" when openssl fails.
std::string MakeExpiredPlannerCertificate() {
  const std::string dir = std::filesystem::path(g_dir).parent_path().string() + "/expired";
  std::filesystem::create_directories(dir + "/db");
  std::ofstream(dir + "/db/index.txt").close();
  std::ofstream(dir + "/db/serial") << "01\n";
  std::ofstream(dir + "/ca.cnf") << "[ca]\ndefault_ca = x\n[x]\ndatabase = " << dir
                                 << "/db/index.txt\nnew_certs_dir = " << dir
                                 << "/db\nserial = " << dir
                                 << "/db/serial\ndefault_md = sha256\npolicy = p\n[p]\n"
                                    "commonName = supplied\n[ext]\n"
                                    "basicConstraints = critical,CA:FALSE\n"
                                    "keyUsage = critical,digitalSignature\n"
                                    "extendedKeyUsage = serverAuth,clientAuth\n"
                                    "subjectAltName = URI:spiffe://vrc/planner,DNS:localhost,"
                                    "IP:127.0.0.1\n";
  const std::string command = absl::StrCat(
      "openssl req -new -newkey ec -pkeyopt ec_paramgen_curve:P-256 -nodes -subj /CN=planner ",
      "-keyout ", dir, "/planner.key -out ", dir, "/planner.csr 2>&1 && ",
      "openssl ca -batch -config ", dir, "/ca.cnf -cert ", g_dir, "/ca.pem -keyfile ", g_dir,
      "/ca.key -in ", dir, "/planner.csr -out ", dir, "/planner.pem -extensions ext ",
      "-startdate 20200101000000Z -enddate 20200102000000Z 2>&1");
  const testing::ExecResult made = Exec(command);
  EXPECT_EQ(made.exit_code, 0) << made.out;
  return made.exit_code == 0 ? dir : "";
}

// An expired certificate is refused both ways: a client presenting one fails the handshake, and a
// client refuses a server presenting one.
TEST_F(TlsTest, ExpiredCertificatesAreRefusedOnBothEnds) {
  const std::string expired = MakeExpiredPlannerCertificate();
  ASSERT_FALSE(expired.empty());
  auto pod = Start("collisiond", ServerTls("collisiond"));
  ASSERT_NE(pod, nullptr);
  ASSERT_TRUE(ModelInfo(As(pod->address(), "planner")).ok());  // the same identity, valid
  const grpc::Status client_expired = ModelInfo(As(pod->address(), "planner", expired));
  EXPECT_EQ(client_expired.error_code(), grpc::StatusCode::UNAVAILABLE)
      << client_expired.error_message();
  auto stale = Start("collisiond", ServerTls("planner", expired));
  ASSERT_NE(stale, nullptr);
  const grpc::Status server_expired = ModelInfo(As(stale->address(), "planner"));
  EXPECT_EQ(server_expired.error_code(), grpc::StatusCode::UNAVAILABLE)
      << server_expired.error_message();
}

TEST_F(TlsTest, RotatedCertificateIsPresentedWithoutRestart) {
  const std::string dir = g_dir + "-rotate";
  std::filesystem::remove_all(dir);
  std::filesystem::copy(g_dir, dir);
  auto pod = Start("collisiond", {"--tls-cert", dir + "/collisiond.pem", "--tls-key",
                                  dir + "/collisiond.key", "--tls-ca", g_dir + "/ca.pem",
                                  "--tls-reload-s", "1", "--metrics-listen", "none"});
  ASSERT_NE(pod, nullptr);
  // The server's certificate as a new connection sees it.
  auto presented = [&] {
    auto context = Context();
    v1::ModelInfo response;
    grpc::Status s = v1::CollisionService::NewStub(As(pod->address(), "planner"))
                         ->GetModelInfo(context.get(), v1::GetModelInfoRequest(), &response);
    EXPECT_TRUE(s.ok()) << s.error_message();
    std::vector<grpc::string_ref> pem =
        context->auth_context()->FindPropertyValues(GRPC_X509_PEM_CERT_PROPERTY_NAME);
    return pem.empty() ? std::string() : std::string(pem[0].data(), pem[0].size());
  };
  const std::string before = testing::ReadFile(dir + "/collisiond.pem");
  EXPECT_EQ(presented(), before);
  // New key and certificate (a new serial), signed by the same CA, renamed into place.
  ASSERT_EQ(Exec(std::string(VRC_SOURCE_DIR) + "/scripts/make-certs.sh " + dir +
                 " --names collisiond 2>&1")
                .exit_code,
            0);
  const std::string after = testing::ReadFile(dir + "/collisiond.pem");
  ASSERT_NE(after, before);
  std::string seen;
  for (int i = 0; i < 100 && seen != after; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    seen = presented();
  }
  EXPECT_EQ(seen, after) << "the rotated certificate was not picked up within 10 s";
  EXPECT_EQ(pod->Wait(0).status().code(), absl::StatusCode::kDeadlineExceeded) << "restarted?";
}

TEST_F(TlsTest, PolicyAllowsAndRefusesPerIdentityAndMethodAndReloads) {
  const std::string policy = g_dir + "/../policy.yaml";
  WriteFile(policy,
            "rules:\n"
            "  - name: the planner commands the box\n"
            "    identities: [spiffe://vrc/planner]\n"
            "    methods: [vrc.v1.MachineBoxService/*]\n"
            "  - name: viewers read\n"
            "    identities: [spiffe://vrc/viewer, spiffe://vrc/operator]\n"
            "    methods: [vrc.v1.MachineBoxService/GetState]\n");
  std::vector<std::string> args = ServerTls("machinebox");
  for (const char* a :
       {"--authz-policy", policy.c_str(), "--metrics-listen", "127.0.0.1:0", "--can", "virtual"}) {
    args.push_back(a);
  }
  auto box = Start("machinebox", args);
  ASSERT_NE(box, nullptr);
  const std::string& address = box->address();
  const std::string denied = "vrc_server_calls_refused_total{reason=\"permission_denied\"}";
  EXPECT_EQ(Metric(*box, denied), 0);
  EXPECT_TRUE(BoxStop(As(address, "planner")).ok());
  EXPECT_TRUE(BoxState(As(address, "viewer")).ok());
  grpc::Status s = BoxStop(As(address, "viewer"));
  EXPECT_EQ(s.error_code(), grpc::StatusCode::PERMISSION_DENIED) << s.error_message();
  EXPECT_THAT(s.error_message(), HasSubstr("'spiffe://vrc/viewer' may not call "
                                           "/vrc.v1.MachineBoxService/Stop"));
  s = BoxStop(As(address, "operator"));
  EXPECT_EQ(s.error_code(), grpc::StatusCode::PERMISSION_DENIED) << s.error_message();
  // collisiond's identity is not in the policy at all; health stays open to it.
  s = BoxState(As(address, "collisiond"));
  EXPECT_EQ(s.error_code(), grpc::StatusCode::PERMISSION_DENIED) << s.error_message();
  EXPECT_TRUE(Health(As(address, "collisiond")).ok());
  EXPECT_EQ(Metric(*box, denied), 3);
  EXPECT_EQ(Metric(*box, "vrc_server_calls_refused_total{reason=\"unauthenticated\"}"), 0);

  // The operator may now stop the box too: picked up within about a second, no restart.
  WriteFile(policy,
            "rules:\n"
            "  - identities: [spiffe://vrc/planner, spiffe://vrc/operator]\n"
            "    methods: [vrc.v1.MachineBoxService/*]\n");
  bool allowed = false;
  for (int i = 0; i < 50 && !allowed; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    allowed = BoxStop(As(address, "operator")).ok();
  }
  EXPECT_TRUE(allowed) << "the changed policy was not picked up";
  s = BoxState(As(address, "viewer"));
  EXPECT_EQ(s.error_code(), grpc::StatusCode::PERMISSION_DENIED) << s.error_message();
  // A policy that no longer parses keeps the one in force.
  WriteFile(policy, "rules: [{identities: [x]}]\n");
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  EXPECT_TRUE(BoxStop(As(address, "operator")).ok());
}

TEST_F(TlsTest, MachineBoxMovesForNoOneWithoutAPolicy) {
  std::vector<std::string> args = ServerTls("machinebox");
  for (const char* a : {"--metrics-listen", "127.0.0.1:0", "--can", "virtual"}) args.push_back(a);
  auto box = Start("machinebox", args);
  ASSERT_NE(box, nullptr);
  for (const char* who : {"planner", "operator", "viewer"}) {
    grpc::Status s = BoxStop(As(box->address(), who));
    EXPECT_EQ(s.error_code(), grpc::StatusCode::PERMISSION_DENIED) << who;
    EXPECT_THAT(s.error_message(), HasSubstr("no --authz-policy names who may"));
    v1::ExecuteTrajectoryRequest request;
    request.set_client_id("test");
    auto context = Context();
    auto reader = v1::MachineBoxService::NewStub(As(box->address(), who))
                      ->ExecuteTrajectory(context.get(), request);
    v1::ExecutionFeedback feedback;
    while (reader->Read(&feedback)) {
    }
    s = reader->Finish();
    EXPECT_EQ(s.error_code(), grpc::StatusCode::PERMISSION_DENIED) << who;
    EXPECT_THAT(
        s.error_message(),
        HasSubstr(absl::StrCat("'spiffe://vrc/", who,
                               "' may not call /vrc.v1.MachineBoxService/ExecuteTrajectory")));
    // Reading the state is not moving.
    EXPECT_TRUE(BoxState(As(box->address(), who)).ok()) << who;
  }
  EXPECT_EQ(Metric(*box, "vrc_server_calls_refused_total{reason=\"permission_denied\"}"), 6);
}

// Issue 14 item 3: each command is one JSON line with time, identity, method and outcome, the
// refused ones too, and counted.
TEST_F(TlsTest, MachineBoxAuditsEveryCommandWithTheCallersIdentity) {
  const std::string policy = g_dir + "/../audit-policy.yaml";
  const std::string audit = g_dir + "/../audit.jsonl";
  WriteFile(policy,
            "rules:\n"
            "  - identities: [spiffe://vrc/planner]\n"
            "    methods: [vrc.v1.MachineBoxService/*]\n"
            "  - identities: ['*']\n"
            "    methods: [vrc.v1.MachineBoxService/GetState]\n");
  std::vector<std::string> args = ServerTls("machinebox");
  for (const char* a : {"--authz-policy", policy.c_str(), "--audit-log", audit.c_str(),
                        "--metrics-listen", "127.0.0.1:0", "--can", "virtual"}) {
    args.push_back(a);
  }
  auto box = Start("machinebox", args);
  ASSERT_NE(box, nullptr);
  EXPECT_TRUE(BoxStop(As(box->address(), "planner")).ok());
  EXPECT_EQ(BoxStop(As(box->address(), "viewer")).error_code(),
            grpc::StatusCode::PERMISSION_DENIED);
  v1::ControlRequest pause;
  pause.set_client_id("someone else");  // ignored under TLS: the lease is the planner's
  v1::CommandResponse response;
  grpc::Status s = v1::MachineBoxService::NewStub(As(box->address(), "planner"))
                       ->Pause(Context().get(), pause, &response);
  EXPECT_TRUE(BoxState(As(box->address(), "viewer")).ok());  // not a command: not audited
  std::vector<nlohmann::json> lines;
  std::istringstream in(testing::ReadFile(audit));
  for (std::string line; std::getline(in, line);) lines.push_back(nlohmann::json::parse(line));
  ASSERT_EQ(lines.size(), 3u) << testing::ReadFile(audit);
  EXPECT_EQ(lines[0]["identity"], "spiffe://vrc/planner");
  EXPECT_EQ(lines[0]["method"], "/vrc.v1.MachineBoxService/Stop");
  EXPECT_EQ(lines[0]["outcome"], "OK");
  EXPECT_EQ(lines[0]["server"], "machinebox");
  EXPECT_THAT(lines[0]["time"].get<std::string>(), ::testing::MatchesRegex("20[0-9-]+T[0-9:.]+Z"));
  EXPECT_EQ(lines[1]["identity"], "spiffe://vrc/viewer");
  EXPECT_EQ(lines[1]["outcome"], "PERMISSION_DENIED");
  EXPECT_THAT(lines[1]["message"].get<std::string>(), HasSubstr("may not call"));
  EXPECT_EQ(lines[2]["method"], "/vrc.v1.MachineBoxService/Pause");
  EXPECT_EQ(lines[2]["identity"], "spiffe://vrc/planner");
  EXPECT_EQ(lines[2]["outcome"], (s.ok() ? "OK" : "FAILED_PRECONDITION")) << s.error_message();
  EXPECT_EQ(Metric(*box, "vrc_audit_commands_total{method=\"Stop\",outcome=\"OK\"}"), 1);
  EXPECT_EQ(Metric(*box, "vrc_audit_commands_total{method=\"Stop\",outcome=\"PERMISSION_DENIED\"}"),
            1);
}

// Debian's python3-grpcio (its own TLS stack's settings, our server): the same answers.
TEST_F(TlsTest, AClientNobodyHereWroteGetsTheSameAnswers) {
  if (Exec("/usr/bin/python3 -c 'import grpc' 2>/dev/null").exit_code != 0) {
    GTEST_SKIP() << "no python3-grpcio (apt-get install python3-grpcio)";
  }
  std::vector<std::string> args = ServerTls("machinebox");
  for (const char* a : {"--metrics-listen", "none", "--can", "virtual"}) args.push_back(a);
  auto box = Start("machinebox", args);
  ASSERT_NE(box, nullptr);
  auto python = [&](const std::string& method, const std::string& who) {
    std::string command = absl::StrCat("/usr/bin/python3 ", VRC_SOURCE_DIR, "/tests/tls_client.py ",
                                       box->address(), " ", method, " ", g_dir, "/ca.pem");
    if (!who.empty())
      absl::StrAppend(&command, " ", g_dir, "/", who, ".pem ", g_dir, "/", who, ".key");
    return Exec(command + " 2>&1").out;
  };
  // Health: SERVING (field 1 = 1).
  EXPECT_EQ(python("/grpc.health.v1.Health/Check", "viewer"), "OK|0801\n");
  EXPECT_THAT(python("/vrc.v1.MachineBoxService/Stop", "viewer"),
              HasSubstr("PERMISSION_DENIED 'spiffe://vrc/viewer' may not call "
                        "/vrc.v1.MachineBoxService/Stop"));
  EXPECT_THAT(python("/grpc.health.v1.Health/Check", ""), HasSubstr("UNAVAILABLE"));
}

TEST_F(TlsTest, ViewerMayPlanButNotExecuteThroughThePlanner) {
  const std::string policy = g_dir + "/../planner-policy.yaml";
  WriteFile(policy,
            "rules:\n"
            "  - identities: [spiffe://vrc/operator]\n"
            "    methods: [vrc.v1.PlannerService/*]\n"
            "  - identities: [spiffe://vrc/viewer]\n"
            "    methods: [vrc.v1.PlannerService/Plan, vrc.v1.PlannerService/GetPlannerInfo]\n");
  std::vector<std::string> args = ServerTls("planner");
  for (const char* a : {"--authz-policy", policy.c_str(), "--metrics-listen", "none",
                        "--machinebox", "127.0.0.1:1"}) {
    args.push_back(a);
  }
  auto planner = Start("planner", args);
  ASSERT_NE(planner, nullptr);
  v1::PlanRequest request;
  request.set_execute(v1::EXECUTE_MODE_AFTER_PLANNING);
  v1::PlanResponse response;
  grpc::Status s = v1::PlannerService::NewStub(As(planner->address(), "viewer"))
                       ->Plan(Context().get(), request, &response);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::PERMISSION_DENIED) << s.error_message();
  EXPECT_THAT(s.error_message(),
              HasSubstr("'spiffe://vrc/viewer' may not call /vrc.v1.PlannerService/Execute"));
  // The operator's request gets past the check (and fails later: the request is empty).
  s = v1::PlannerService::NewStub(As(planner->address(), "operator"))
          ->Plan(Context().get(), request, &response);
  EXPECT_NE(s.error_code(), grpc::StatusCode::PERMISSION_DENIED) << s.error_message();
  v1::PlannerInfo info;
  EXPECT_TRUE(v1::PlannerService::NewStub(As(planner->address(), "viewer"))
                  ->GetPlannerInfo(Context().get(), v1::GetPlannerInfoRequest(), &info)
                  .ok());
}

TEST_F(TlsTest, PlaintextOnlyByTheExplicitFlag) {
  for (const char* program : {"collisiond", "planner", "machinebox"}) {
    const testing::ExecResult run =
        Exec(Bin(program) + " --listen 127.0.0.1:0 --metrics-listen none 2>&1");
    EXPECT_EQ(run.exit_code, 2) << program << ": " << run.out;
    EXPECT_THAT(run.out, HasSubstr("give --tls-cert, --tls-key and --tls-ca (mutual TLS), or "
                                   "--plaintext"))
        << program;
  }
  const testing::ExecResult both = Exec(Bin("collisiond") + " --plaintext --tls-ca " + g_dir +
                                        "/ca.pem --metrics-listen none 2>&1");
  EXPECT_EQ(both.exit_code, 2) << both.out;
  EXPECT_THAT(both.out, HasSubstr("--plaintext contradicts"));
  // In plaintext the server says it has no identities.
  const std::string log = g_dir + "/../plain.log";
  absl::StatusOr<std::unique_ptr<testing::ServiceProcess>> plain = testing::ServiceProcess::Start(
      Bin("collisiond"), {"--plaintext", "--listen", "127.0.0.1:0", "--metrics-listen", "none"},
      {.await = process::StartOptions::Await::kNothing,
       .timeout_s = 60,
       .output_path = log,
       .parent_death_signal = SIGKILL,
       .stop_grace_s = 0});
  ASSERT_TRUE(plain.ok()) << plain.status();
  std::string text;
  for (int i = 0; i < 300 && text.find("listening on") == std::string::npos; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    text = testing::ReadFile(log);
  }
  EXPECT_THAT(text, HasSubstr("plaintext (--plaintext): no transport security, no client "
                              "identities"));
  // ... and its GetModelInfo too.
  const size_t at = text.find("listening on ");
  ASSERT_NE(at, std::string::npos);
  const std::string address = text.substr(at + 13, text.find('\n', at) - at - 13);
  const testing::ExecResult status = Exec(Bin("hmi") + " status --collisiond " + address);
  EXPECT_THAT(status.out, HasSubstr("(plaintext (--plaintext): no identities)")) << status.out;
}

}  // namespace
}  // namespace vrc
