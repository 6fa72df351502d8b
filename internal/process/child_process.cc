#include "internal/process/child_process.h"

#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/prctl.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"

namespace vrc::process {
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

// The value of --FLAG in `args` (as "--FLAG V" or "--FLAG=V"; the last one wins), or `absent`.
std::string FlagValue(const std::vector<std::string>& args, const std::string& flag,
                      const std::string& absent) {
  std::string value = absent;
  const std::string dashed = "--" + flag;
  for (size_t i = 0; i < args.size(); ++i) {
    if (args[i].rfind(dashed + "=", 0) == 0) value = args[i].substr(dashed.size() + 1);
    if (args[i] == dashed && i + 1 < args.size()) value = args[i + 1];
  }
  return value;
}

}  // namespace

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

absl::StatusOr<std::string> FindOnPath(const std::string& name) {
  const char* path = std::getenv("PATH");
  for (absl::string_view dir : absl::StrSplit(path ? path : "", ':', absl::SkipEmpty())) {
    const std::string candidate = absl::StrCat(dir, "/", name);
    if (access(candidate.c_str(), X_OK) == 0) return candidate;
  }
  return absl::NotFoundError(absl::StrCat("no ", name, " on PATH"));
}

absl::StatusOr<int> FreeLoopbackPort() {
  const int fd = socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return absl::InternalError(absl::StrCat("socket: ", strerror(errno)));
  sockaddr_in sa{};
  sa.sin_family = AF_INET;
  sa.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  sa.sin_port = 0;
  socklen_t len = sizeof(sa);
  if (bind(fd, reinterpret_cast<sockaddr*>(&sa), sizeof(sa)) != 0 ||
      getsockname(fd, reinterpret_cast<sockaddr*>(&sa), &len) != 0) {
    const std::string error = strerror(errno);
    close(fd);
    return absl::InternalError(absl::StrCat("cannot bind a loopback port: ", error));
  }
  const int port = ntohs(sa.sin_port);
  close(fd);
  return port;
}

int ConnectLoopback(int port, const std::string& prefix) {
  const int fd = socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return -1;
  sockaddr_in sa{};
  sa.sin_family = AF_INET;
  sa.sin_port = htons(static_cast<uint16_t>(port));
  sa.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (connect(fd, reinterpret_cast<sockaddr*>(&sa), sizeof(sa)) != 0 ||
      (!prefix.empty() &&
       write(fd, prefix.data(), prefix.size()) != static_cast<ssize_t>(prefix.size()))) {
    const int saved = errno;
    close(fd);
    errno = saved;
    return -1;
  }
  return fd;
}

absl::StatusOr<std::unique_ptr<ChildProcess>> ChildProcess::Start(const std::string& binary,
                                                                  std::vector<std::string> args,
                                                                  const StartOptions& options) {
  const bool await_lines = options.await == StartOptions::Await::kServiceLines;
  if (await_lines && !options.output_path.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "cannot await ", binary, "'s address lines with its output in ", options.output_path));
  }
  if (access(binary.c_str(), X_OK) != 0) {
    return absl::InternalError(absl::StrCat("'", binary, "' is not executable"));
  }
  const bool want_metrics = await_lines && FlagValue(args, "metrics-listen", "") != "none";
  const bool want_health = await_lines && FlagValue(args, "health-listen", "none") != "none";
  // Everything the child needs is built before fork: this process may run other threads, so the
  // child makes only async-signal-safe calls until exec.
  std::vector<char*> argv;
  argv.push_back(const_cast<char*>(binary.c_str()));
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  int out_fd = -1, read_fd = -1;
  if (options.output_path.empty()) {
    int pipe_fds[2];
    if (pipe2(pipe_fds, O_CLOEXEC) != 0) {
      return absl::InternalError(absl::StrCat("pipe: ", strerror(errno)));
    }
    read_fd = pipe_fds[0];
    out_fd = pipe_fds[1];
  } else {
    out_fd = open(options.output_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (out_fd < 0) {
      return absl::InvalidArgumentError(
          absl::StrCat("cannot write ", options.output_path, ": ", strerror(errno)));
    }
  }
  const int null_fd = open("/dev/null", O_RDONLY | O_CLOEXEC);
  const bool output_to_file = !options.output_path.empty();
  const int death_signal = options.parent_death_signal;
  const pid_t parent = getpid();
  const pid_t pid = fork();
  if (pid < 0) {
    const std::string error = strerror(errno);
    close(out_fd);
    if (read_fd >= 0) close(read_fd);
    if (null_fd >= 0) close(null_fd);
    return absl::InternalError(absl::StrCat("fork: ", error));
  }
  if (pid == 0) {
    prctl(PR_SET_PDEATHSIG, death_signal);
    if (getppid() != parent) _exit(127);  // the parent died before prctl
    if (null_fd >= 0) dup2(null_fd, STDIN_FILENO);
    dup2(out_fd, STDOUT_FILENO);
    if (output_to_file) dup2(out_fd, STDERR_FILENO);
    execv(argv[0], argv.data());
    _exit(127);
  }
  close(out_fd);
  if (null_fd >= 0) close(null_fd);
  auto process = std::unique_ptr<ChildProcess>(new ChildProcess());
  process->pid_ = pid;
  process->stop_grace_s_ = options.stop_grace_s;
  process->stdout_fd_ = read_fd;

  std::string buffer, seen;
  const double deadline = Now() + options.timeout_s;
  while (await_lines && (process->address_.empty() || (want_metrics && process->metrics_.empty()) ||
                         (want_health && process->health_.empty()))) {
    const double left = deadline - Now();
    pollfd p{process->stdout_fd_, POLLIN, 0};
    if (left <= 0 || poll(&p, 1, static_cast<int>(left * 1000) + 1) <= 0) {
      return absl::UnavailableError(absl::StrCat(binary, " printed no address within ",
                                                 options.timeout_s, " s; its output: ", seen));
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
      if (std::string h = AddressAfter(line, "health on "); !h.empty()) process->health_ = h;
    }
  }
  if (read_fd >= 0) {
    // Keep reading so that the child never blocks on a full pipe. Polled, not a blocking read:
    // a grandchild may hold the pipe open after the child is gone, and the destructor must not
    // wait for it.
    ChildProcess* self = process.get();
    process->drain_ = std::thread([self, read_fd] {
      char chunk[4096];
      while (!self->stop_drain_.load()) {
        pollfd p{read_fd, POLLIN, 0};
        const int ready = poll(&p, 1, 100);
        if (ready < 0 && errno != EINTR) return;
        if (ready > 0 && read(read_fd, chunk, sizeof(chunk)) <= 0) return;
      }
    });
  }
  return process;
}

ChildProcess::~ChildProcess() {
  if (pid_ > 0 && !reaped_) {
    if (stop_grace_s_ > 0) {
      kill(pid_, SIGTERM);
      if (!Wait(stop_grace_s_).ok()) kill(pid_, SIGKILL);
    } else {
      kill(pid_, SIGKILL);
    }
    if (!reaped_) {
      int status;
      waitpid(pid_, &status, 0);
    }
  }
  stop_drain_.store(true);
  if (drain_.joinable()) drain_.join();
  if (stdout_fd_ >= 0) close(stdout_fd_);
}

void ChildProcess::Signal(int signal) const {
  if (pid_ > 0 && !reaped_) kill(pid_, signal);
}

absl::StatusOr<int> ChildProcess::Wait(double timeout_s) {
  const double deadline = Now() + timeout_s;
  while (!reaped_) {
    int status = 0;
    const pid_t r = waitpid(pid_, &status, WNOHANG);
    if (r == pid_) {
      reaped_ = true;
      return WIFEXITED(status) ? WEXITSTATUS(status) : -WTERMSIG(status);
    }
    if (Now() >= deadline) {
      return absl::DeadlineExceededError(
          absl::StrCat("process ", pid_, " still running after ", timeout_s, " s"));
    }
    usleep(10000);
  }
  return absl::FailedPreconditionError(absl::StrCat("process ", pid_, " already reaped"));
}

}  // namespace vrc::process
