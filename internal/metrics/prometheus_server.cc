#include "internal/metrics/prometheus_server.h"

#include <signal.h>
#include <unistd.h>

#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/time/clock.h"
#include "internal/metrics/http_get.h"

namespace vrc::metrics {
namespace {

// The last `bytes` of a file (a child's log), for error messages.
std::string FileTail(const std::string& path, size_t bytes = 1500) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  std::string text = ss.str();
  if (text.size() > bytes) text = "..." + text.substr(text.size() - bytes);
  return text;
}

}  // namespace

std::string PrometheusTime(absl::Time t) {
  return absl::StrFormat("%.3f", absl::ToDoubleSeconds(t - absl::UnixEpoch()));
}

absl::StatusOr<std::vector<PrometheusServer::Sample>> ParseInstantVector(const std::string& body,
                                                                         const std::string& expr) {
  const nlohmann::json j = nlohmann::json::parse(body, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded() || !j.is_object() || j.value("status", "") != "success" ||
      !j.contains("data") || j["data"].value("resultType", "") != "vector" ||
      !j["data"]["result"].is_array()) {
    return absl::InternalError(
        absl::StrCat("prometheus query '", expr, "' answered '", body.substr(0, 500), "'"));
  }
  std::vector<PrometheusServer::Sample> out;
  for (const nlohmann::json& r : j["data"]["result"]) {
    PrometheusServer::Sample s;
    if (r.contains("metric") && r["metric"].is_object()) {
      for (const auto& [k, v] : r["metric"].items()) {
        if (v.is_string()) s.labels[k] = v.get<std::string>();
      }
    }
    if (!r.contains("value") || !r["value"].is_array() || r["value"].size() != 2 ||
        !r["value"][1].is_string()) {
      return absl::InternalError(
          absl::StrCat("prometheus query '", expr, "': a sample without a value: ", r.dump()));
    }
    // strtod reads Prometheus's "NaN", "+Inf" and "-Inf" as well as numbers.
    const std::string text = r["value"][1].get<std::string>();
    char* end = nullptr;
    s.value = std::strtod(text.c_str(), &end);
    if (end == text.c_str()) {
      return absl::InternalError(
          absl::StrCat("prometheus query '", expr, "': value '", text, "' is not a number"));
    }
    out.push_back(std::move(s));
  }
  return out;
}

absl::StatusOr<std::unique_ptr<PrometheusServer>> PrometheusServer::Start(
    const std::string& binary, const std::string& dir, const std::string& config_yaml,
    double timeout_s) {
  const std::string config_path = dir + "/prometheus.yml";
  {
    std::ofstream out(config_path);
    out << config_yaml;
    if (!out) {
      return absl::InvalidArgumentError(absl::StrCat("cannot write ", config_path));
    }
  }
  if (access(binary.c_str(), X_OK) != 0) {
    return absl::InternalError(absl::StrCat("prometheus binary '", binary, "' is not executable"));
  }
  std::string last_error;
  // A port taken between FreeLoopbackPort and the child's bind: try again on another.
  for (int attempt = 1; attempt <= 3; ++attempt) {
    absl::StatusOr<int> port = process::FreeLoopbackPort();
    if (!port.ok()) return port.status();
    auto server = std::unique_ptr<PrometheusServer>(new PrometheusServer());
    server->address_ = absl::StrCat("127.0.0.1:", *port);
    server->log_path_ = absl::StrCat(dir, "/prometheus.log");
    process::StartOptions options;
    options.await = process::StartOptions::Await::kNothing;
    options.output_path = server->log_path_;
    options.parent_death_signal = SIGTERM;
    options.stop_grace_s = 10;
    absl::StatusOr<std::unique_ptr<process::ChildProcess>> child = process::ChildProcess::Start(
        binary,
        {"--config.file=" + config_path, "--storage.tsdb.path=" + dir + "/data",
         "--web.listen-address=" + server->address_, "--log.level=info"},
        options);
    if (!child.ok()) return child.status();
    server->process_ = *std::move(child);
    const absl::Time deadline = absl::Now() + absl::Seconds(timeout_s);
    bool exited = false;
    while (absl::Now() < deadline) {
      if (server->process_->Wait(0).ok()) {
        exited = true;
        break;
      }
      if (HttpGet(server->address_, "/-/ready", 2).ok()) return server;
      absl::SleepFor(absl::Milliseconds(100));
    }
    last_error = FileTail(server->log_path_);
    if (!exited) {
      return absl::UnavailableError(absl::StrCat("prometheus at ", server->address_,
                                                 " not ready within ", timeout_s,
                                                 " s; its log ends: ", last_error));
    }
  }
  return absl::UnavailableError(
      absl::StrCat("prometheus exited at start (3 attempts); its log ends: ", last_error));
}

PrometheusServer::~PrometheusServer() = default;

pid_t PrometheusServer::pid() const { return process_->pid(); }

absl::StatusOr<std::vector<PrometheusServer::Sample>> PrometheusServer::Query(
    const std::string& expr, absl::Time time) const {
  std::string path = absl::StrCat("/api/v1/query?query=", UrlEncode(expr));
  if (time != absl::InfinitePast()) absl::StrAppend(&path, "&time=", PrometheusTime(time));
  absl::StatusOr<std::string> body = HttpGet(address_, path, 10);
  if (!body.ok()) return body.status();
  return ParseInstantVector(*body, expr);
}

absl::StatusOr<double> PrometheusServer::QueryValue(const std::string& expr,
                                                    absl::Time time) const {
  absl::StatusOr<std::vector<Sample>> v = Query(expr, time);
  if (!v.ok()) return v.status();
  if (v->empty()) {
    return absl::NotFoundError(absl::StrCat("prometheus query '", expr, "' has no series"));
  }
  if (v->size() > 1) {
    return absl::InternalError(
        absl::StrCat("prometheus query '", expr, "' has ", v->size(), " series, expected one"));
  }
  return (*v)[0].value;
}

absl::Status PrometheusServer::WaitForScrapesAfter(const std::string& selector, int expected,
                                                   absl::Time after, double timeout_s) const {
  const absl::Time deadline = absl::Now() + absl::Seconds(timeout_s);
  std::string seen = "nothing";
  while (true) {
    absl::StatusOr<std::vector<PrometheusServer::Sample>> ts =
        Query(absl::StrCat("timestamp(", selector, ")"));
    if (!ts.ok()) return ts.status();
    int fresh = 0;
    for (const PrometheusServer::Sample& s : *ts) {
      if (s.value > absl::ToDoubleSeconds(after - absl::UnixEpoch())) ++fresh;
    }
    seen = absl::StrCat(ts->size(), " series, ", fresh, " scraped after ", PrometheusTime(after));
    if (fresh >= expected && static_cast<int>(ts->size()) == expected) return absl::OkStatus();
    if (absl::Now() > deadline) {
      return absl::DeadlineExceededError(absl::StrCat("prometheus did not scrape ", expected,
                                                      " target(s) of ", selector, " within ",
                                                      timeout_s, " s (saw ", seen, ")"));
    }
    absl::SleepFor(absl::Milliseconds(100));
  }
}

}  // namespace vrc::metrics
