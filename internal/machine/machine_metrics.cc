#include "internal/machine/machine_metrics.h"

#include <algorithm>
#include <chrono>
#include <string>

#include "internal/metrics/metrics.h"

namespace vrc::machine {
namespace {

// Brings a counter up to the monotonic count `now`, which was `*last` at the previous call.
void Bump(prometheus::Counter* c, int64_t now, int64_t* last) {
  if (now > *last) c->Increment(static_cast<double>(now - *last));
  *last = now;
}

double Seconds(Nanos d) { return std::chrono::duration<double>(d).count(); }

}  // namespace

MachineMetrics::MachineMetrics(prometheus::Registry& registry, const MotionController& controller,
                               const canbus::CountingBus& bus, canbus::CandumpWriter* log)
    : controller_(controller), bus_(bus), log_(log) {
  auto hist = [&](const std::string& name, const std::string& help) -> prometheus::Histogram& {
    return prometheus::BuildHistogram().Name(name).Help(help).Register(registry).Add(
        {}, metrics::LatencyBucketsSeconds());
  };
  auto counter = [&](const std::string& name, const std::string& help) -> prometheus::Counter& {
    return prometheus::BuildCounter().Name(name).Help(help).Register(registry).Add({});
  };
  // The period's buckets are fractions of the configured cycle (the latency buckets' 1-2-5 steps
  // put every period of a 25 ms cycle in one bucket, (20, 50] ms): its quantiles mean something.
  const double cycle_s = absl::ToDoubleSeconds(controller.config().cycle_period);
  prometheus::Histogram::BucketBoundaries period_buckets;
  for (double f : {0.5, 0.9, 0.96, 0.99, 1.01, 1.04, 1.1, 1.2, 1.5, 2.0, 3.0, 4.0, 6.0, 10.0}) {
    period_buckets.push_back(f * cycle_s);
  }
  period_ = &prometheus::BuildHistogram()
                 .Name("vrc_machinebox_cycle_period_seconds")
                 .Help("start-to-start time of the cycles")
                 .Register(registry)
                 .Add({}, period_buckets);
  jitter_ = &hist("vrc_machinebox_cycle_jitter_seconds", "cycle wake-up minus its slot time");
  transport_ = &hist("vrc_machinebox_setpoint_transport_latency_seconds",
                     "stream setpoint: client send time to arrival at the controller");
  queueing_ = &hist("vrc_machinebox_setpoint_queueing_latency_seconds",
                    "stream setpoint: arrival to its frames sent");
  frames_ = &counter("vrc_machinebox_can_frames_sent_total", "CAN frames sent");
  frame_errors_ = &counter("vrc_machinebox_can_send_errors_total", "CAN sends that failed");
  watchdog_trips_ = &counter("vrc_machinebox_watchdog_trips_total",
                             "stream watchdog trips (stalls, mid-stream disconnects)");
  faults_ = &counter("vrc_machinebox_faults_total", "entries into FAULT");
  missed_ = &counter("vrc_machinebox_missed_cycles_total", "cycle slots skipped (overruns)");
  // 0 when the cycle thread was refused real-time scheduling (a container without
  // CAP_SYS_NICE): its cycles then compete with every other process on the node.
  realtime_ = &prometheus::BuildGauge()
                   .Name("vrc_machinebox_cycle_realtime")
                   .Help("1 when the cycle thread runs SCHED_FIFO (--rt-priority), else 0")
                   .Register(registry)
                   .Add({});
  // 0 when the pages of the cycle may be swapped or dropped (a container without CAP_IPC_LOCK
  // and a bounded RLIMIT_MEMLOCK, or --mlock=off): a page fault on the cycle path costs what a
  // missed cycle does.
  memory_locked_ = &prometheus::BuildGauge()
                        .Name("vrc_machinebox_memory_locked")
                        .Help("1 when the process's memory is locked (mlockall, --mlock), else 0")
                        .Register(registry)
                        .Add({});
  period_max_ = &prometheus::BuildGauge()
                     .Name("vrc_machinebox_cycle_period_max_seconds")
                     .Help("the longest start-to-start time of two cycles since the box started")
                     .Register(registry)
                     .Add({});
}

void MachineMetrics::ReportMemoryLock(const MemoryLock& lock) {
  memory_locked_->Set(lock.locked ? 1 : 0);
}

void MachineMetrics::ReportCycleThread(const CycleThreadStats& stats) {
  realtime_->Set(stats.realtime ? 1 : 0);
}

void MachineMetrics::OnCycle(const CycleFeedback&) {
  if (log_ != nullptr) {
    // Errors are kept by the writer and reported at exit; the cycle goes on without its log.
    (void)log_->Flush();
  }
  const MachineStats s = controller_.stats();
  Bump(frames_, static_cast<int64_t>(bus_.sent()), &last_frames_);
  Bump(frame_errors_, static_cast<int64_t>(bus_.errors()), &last_frame_errors_);
  Bump(watchdog_trips_, s.watchdog_trips, &last_trips_);
  Bump(faults_, s.faults, &last_faults_);
  Bump(missed_, s.missed_cycles, &last_missed_);
}

void MachineMetrics::OnCycleTiming(const CycleTiming& t) {
  if (t.period.count() > 0) {
    period_->Observe(Seconds(t.period));
    if (Seconds(t.period) > period_max_s_) {
      period_max_s_ = Seconds(t.period);
      period_max_->Set(period_max_s_);
    }
  }
  jitter_->Observe(Seconds(t.jitter));
}

void MachineMetrics::OnSetpointLatency(const SetpointLatency& l) {
  transport_->Observe(std::max(0.0, Seconds(l.transport)));
  queueing_->Observe(Seconds(l.queueing));
}

}  // namespace vrc::machine
