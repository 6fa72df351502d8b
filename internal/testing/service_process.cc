#include "internal/testing/service_process.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"

namespace vrc::testing {
namespace {

double Now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// The address after "<marker> " on a line, or "".
std::string AddressAfter(const std::string& line, const std::string& marker) {
  const size_t at = line.find(marker);
  if (at == std::string::npos) return "";
  std::string rest = line.substr(at + marker.size());
  while (!rest.empty() && (rest.back() == '\r' || rest.back() == ' ')) rest.pop_back();
  return rest;
}

}  // namespace

std::string Bin(const std::string& name) { return std::string(VRC_BINARY_DIR) + "/bin/" + name; }

std::string ReadFile(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

ExecResult Exec(const std::string& command) {
  ExecResult run;
  FILE* pipe = popen(command.c_str(), "r");
  if (pipe == nullptr) return run;
  char buffer[65536];
  size_t n;
  while ((n = fread(buffer, 1, sizeof(buffer), pipe)) > 0) run.out.append(buffer, n);
  const int status = pclose(pipe);
  run.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return run;
}

absl::StatusOr<std::unique_ptr<ServiceProcess>> ServiceProcess::Start(const std::string& binary,
                                                                      std::vector<std::string> args,
                                                                      double timeout_s) {
  bool want_metrics = true;
  for (size_t i = 0; i + 1 < args.size(); ++i) {
    if (args[i] == "--metrics-listen" && args[i + 1] == "none") want_metrics = false;
  }
  for (const std::string& a : args) {
    if (a == "--metrics-listen=none") want_metrics = false;
  }
  int pipe_fds[2];
  if (pipe(pipe_fds) != 0) return absl::InternalError(absl::StrCat("pipe: ", strerror(errno)));
  const pid_t pid = fork();
  if (pid < 0) return absl::InternalError(absl::StrCat("fork: ", strerror(errno)));
  if (pid == 0) {
    dup2(pipe_fds[1], STDOUT_FILENO);
    close(pipe_fds[0]);
    close(pipe_fds[1]);
    std::vector<char*> argv;
    argv.push_back(const_cast<char*>(binary.c_str()));
    for (std::string& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    execv(binary.c_str(), argv.data());
    fprintf(stderr, "exec %s: %s\n", binary.c_str(), strerror(errno));
    _exit(127);
  }
  close(pipe_fds[1]);
  auto process = std::unique_ptr<ServiceProcess>(new ServiceProcess());
  process->pid_ = pid;
  process->stdout_fd_ = pipe_fds[0];

  std::string buffer, seen;
  const double deadline = Now() + timeout_s;
  while (process->address_.empty() || (want_metrics && process->metrics_.empty())) {
    const double left = deadline - Now();
    pollfd p{process->stdout_fd_, POLLIN, 0};
    if (left <= 0 || poll(&p, 1, static_cast<int>(left * 1000) + 1) <= 0) {
      return absl::UnavailableError(
          absl::StrCat(binary, " printed no address within ", timeout_s, " s; its output: ", seen));
    }
    char chunk[4096];
    const ssize_t got = read(process->stdout_fd_, chunk, sizeof(chunk));
    if (got <= 0) {
      return absl::UnavailableError(
          absl::StrCat(binary, " exited before it listened; its output: ", seen));
    }
    buffer.append(chunk, static_cast<size_t>(got));
    seen.append(chunk, static_cast<size_t>(got));
    size_t eol;
    while ((eol = buffer.find('\n')) != std::string::npos) {
      const std::string line = buffer.substr(0, eol);
      buffer.erase(0, eol + 1);
      if (std::string a = AddressAfter(line, "listening on "); !a.empty()) process->address_ = a;
      if (std::string m = AddressAfter(line, "metrics on "); !m.empty()) process->metrics_ = m;
    }
  }
  // Keep reading so that the child never blocks on a full pipe.
  const int fd = process->stdout_fd_;
  process->drain_ = std::thread([fd] {
    char chunk[4096];
    while (read(fd, chunk, sizeof(chunk)) > 0) {
    }
  });
  return process;
}

ServiceProcess::~ServiceProcess() {
  if (pid_ > 0 && !reaped_) {
    kill(pid_, SIGKILL);
    int status;
    waitpid(pid_, &status, 0);
  }
  if (drain_.joinable()) drain_.join();
  if (stdout_fd_ >= 0) close(stdout_fd_);
}

void ServiceProcess::Signal(int signal) const {
  if (pid_ > 0 && !reaped_) kill(pid_, signal);
}

absl::StatusOr<int> ServiceProcess::Wait(double timeout_s) {
  const double deadline = Now() + timeout_s;
  while (!reaped_) {
    int status = 0;
    const pid_t r = waitpid(pid_, &status, WNOHANG);
    if (r == pid_) {
      reaped_ = true;
      return WIFEXITED(status) ? WEXITSTATUS(status) : -WTERMSIG(status);
    }
    if (Now() > deadline) {
      return absl::DeadlineExceededError(
          absl::StrCat("process ", pid_, " still running after ", timeout_s, " s"));
    }
    usleep(10000);
  }
  return absl::FailedPreconditionError("process already reaped");
}

}  // namespace vrc::testing
