#include "internal/process/child_process.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>

namespace vrc::process {
namespace {

using ::testing::HasSubstr;

constexpr char kSh[] = "/bin/sh";

StartOptions Options(StartOptions::Await await, double timeout_s = 60) {
  StartOptions options;
  options.await = await;
  options.timeout_s = timeout_s;
  return options;
}

// A shell script as a child: `sh -c SCRIPT sh ARGS...` (ARGS are the script's $1...).
absl::StatusOr<std::unique_ptr<ChildProcess>> StartScript(const std::string& script,
                                                          std::vector<std::string> extra = {},
                                                          StartOptions options = {}) {
  std::vector<std::string> args = {"-c", script, "sh"};
  args.insert(args.end(), extra.begin(), extra.end());
  return ChildProcess::Start(kSh, std::move(args), options);
}

bool Alive(pid_t pid) { return kill(pid, 0) == 0 || errno != ESRCH; }

TEST(ChildProcessTest, AwaitsBothAddressLines) {
  auto p = StartScript(
      "echo 'starting'; echo 'demo listening on 127.0.0.1:4711'; sleep 0.2; "
      "echo 'demo metrics on 127.0.0.1:4712 '; exec sleep 30");
  ASSERT_TRUE(p.ok()) << p.status();
  EXPECT_EQ((*p)->address(), "127.0.0.1:4711");
  EXPECT_EQ((*p)->metrics_address(), "127.0.0.1:4712");  // trailing blank dropped
  EXPECT_GT((*p)->pid(), 0);
}

TEST(ChildProcessTest, MetricsListenNoneAwaitsOnlyTheAddress) {
  for (std::vector<std::string> flag :
       {std::vector<std::string>{"--metrics-listen", "none"}, {"--metrics-listen=none"}}) {
    auto p = StartScript("echo \"demo listening on 127.0.0.1:4711 $1\"; exec sleep 30", flag,
                         Options(StartOptions::Await::kServiceLines, 10));
    ASSERT_TRUE(p.ok()) << p.status();
    EXPECT_THAT((*p)->address(), HasSubstr("127.0.0.1:4711"));
    EXPECT_EQ((*p)->metrics_address(), "");
  }
}

TEST(ChildProcessTest, AnEarlyExitIsUnavailableQuotingTheOutput) {
  auto p = StartScript("echo 'cannot bind 127.0.0.1:1'; exit 3");
  EXPECT_EQ(p.status().code(), absl::StatusCode::kUnavailable);
  EXPECT_THAT(p.status().message(), HasSubstr("exited before it listened"));
  EXPECT_THAT(p.status().message(), HasSubstr("cannot bind 127.0.0.1:1"));
}

TEST(ChildProcessTest, SilenceTimesOut) {
  const auto t0 = std::chrono::steady_clock::now();
  auto p = StartScript(
      "echo 'demo listening on 127.0.0.1:4711'; exec sleep 30", {},
      Options(StartOptions::Await::kServiceLines, 0.3));  // the metrics line never comes
  EXPECT_EQ(p.status().code(), absl::StatusCode::kUnavailable);
  EXPECT_THAT(p.status().message(), HasSubstr("printed no address within 0.3 s"));
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 5);
}

TEST(ChildProcessTest, RefusesAProgramThatIsNotExecutable) {
  auto p = ChildProcess::Start("/nonexistent/program", {});
  EXPECT_EQ(p.status().code(), absl::StatusCode::kInternal);
  EXPECT_THAT(p.status().message(), HasSubstr("'/nonexistent/program' is not executable"));
}

TEST(ChildProcessTest, RefusesToAwaitLinesThatGoToAFile) {
  StartOptions options;
  options.output_path = "/tmp/never-written.log";  // and the default await: the address lines
  auto p = StartScript("exit 0", {}, options);
  EXPECT_EQ(p.status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(ChildProcessTest, SignalThenWaitGivesTheSignal) {
  auto p = StartScript("echo 'x listening on a'; echo 'x metrics on b'; exec sleep 30");
  ASSERT_TRUE(p.ok()) << p.status();
  EXPECT_EQ((*p)->Wait(0).status().code(), absl::StatusCode::kDeadlineExceeded);
  (*p)->Signal(SIGTERM);
  absl::StatusOr<int> code = (*p)->Wait(10);
  ASSERT_TRUE(code.ok()) << code.status();
  EXPECT_EQ(*code, -SIGTERM);
  EXPECT_EQ((*p)->Wait(1).status().code(), absl::StatusCode::kFailedPrecondition);
}

TEST(ChildProcessTest, WaitGivesTheExitCode) {
  auto p = StartScript("sleep 0.2; exit 7", {}, Options(StartOptions::Await::kNothing));
  ASSERT_TRUE(p.ok()) << p.status();
  absl::StatusOr<int> code = (*p)->Wait(10);
  ASSERT_TRUE(code.ok()) << code.status();
  EXPECT_EQ(*code, 7);
}

TEST(ChildProcessTest, DestructionKillsAndReaps) {
  pid_t pid = -1;
  {
    auto p = StartScript("exec sleep 30", {}, Options(StartOptions::Await::kNothing));
    ASSERT_TRUE(p.ok()) << p.status();
    pid = (*p)->pid();
    EXPECT_TRUE(Alive(pid));
  }
  EXPECT_FALSE(Alive(pid)) << "pid " << pid << " survived (or was left a zombie)";
}

TEST(ChildProcessTest, DestructionWithGraceLetsTheChildStop) {
  char dir[] = "/tmp/child-process-test-XXXXXX";
  ASSERT_NE(mkdtemp(dir), nullptr);
  const std::string log = std::string(dir) + "/out.log";
  StartOptions graceful = Options(StartOptions::Await::kNothing);
  graceful.output_path = log;
  graceful.stop_grace_s = 10;
  {
    auto p = StartScript(
        "trap 'echo stopped on TERM; exit 0' TERM; echo started; "
        "while true; do sleep 0.05; done",
        {}, graceful);
    ASSERT_TRUE(p.ok()) << p.status();
    usleep(300000);  // the trap is set
  }
  std::ifstream in(log);
  std::stringstream text;
  text << in.rdbuf();
  EXPECT_THAT(text.str(), HasSubstr("started"));
  EXPECT_THAT(text.str(), HasSubstr("stopped on TERM"));
  std::remove(log.c_str());
  rmdir(dir);
}

TEST(ChildProcessTest, AGrandchildHoldingThePipeDoesNotBlockDestruction) {
  const auto t0 = std::chrono::steady_clock::now();
  {
    // The shell forks sleep (no exec), which keeps the stdout pipe open after the shell dies.
    auto p = StartScript("echo 'x listening on a'; echo 'x metrics on b'; sleep 3; true");
    ASSERT_TRUE(p.ok()) << p.status();
  }
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 2.5);
}

TEST(ExecTest, CapturesStdoutAndTheExitCode) {
  const ExecResult ok = Exec("echo hello; echo world");
  EXPECT_EQ(ok.exit_code, 0);
  EXPECT_EQ(ok.out, "hello\nworld\n");
  const ExecResult failed = Exec("echo partial; exit 3");
  EXPECT_EQ(failed.exit_code, 3);
  EXPECT_EQ(failed.out, "partial\n");
}

TEST(FindOnPathTest, FindsTheShellAndNamesWhatIsMissing) {
  absl::StatusOr<std::string> sh = FindOnPath("sh");
  ASSERT_TRUE(sh.ok()) << sh.status();
  EXPECT_EQ(access(sh->c_str(), X_OK), 0) << *sh;
  EXPECT_THAT(*sh, ::testing::EndsWith("/sh"));
  absl::StatusOr<std::string> missing = FindOnPath("no-such-program-vrc");
  EXPECT_EQ(missing.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(missing.status().message(), HasSubstr("no no-such-program-vrc on PATH"));
}

TEST(FreeLoopbackPortTest, ThePortCanBeBound) {
  absl::StatusOr<int> port = FreeLoopbackPort();
  ASSERT_TRUE(port.ok()) << port.status();
  ASSERT_GT(*port, 0);
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in sa{};
  sa.sin_family = AF_INET;
  sa.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  sa.sin_port = htons(static_cast<uint16_t>(*port));
  EXPECT_EQ(bind(fd, reinterpret_cast<sockaddr*>(&sa), sizeof(sa)), 0) << strerror(errno);
  close(fd);
}

}  // namespace
}  // namespace vrc::process
