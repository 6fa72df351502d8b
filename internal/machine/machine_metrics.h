// The machine box's Prometheus metrics, fed by the motion controller's observer calls:
//   vrc_machinebox_cycle_period_seconds, vrc_machinebox_cycle_jitter_seconds (histograms of the
//     cycle schedule), vrc_machinebox_setpoint_transport_latency_seconds and
//     vrc_machinebox_setpoint_queueing_latency_seconds (per stream setpoint),
//   vrc_machinebox_can_frames_sent_total, vrc_machinebox_can_send_errors_total (the bus's
//     CountingBus), vrc_machinebox_watchdog_trips_total, vrc_machinebox_faults_total,
//     vrc_machinebox_missed_cycles_total (the controller's stats, brought up to date every cycle),
//   vrc_machinebox_cycle_realtime (gauge: 1 when the cycle thread runs SCHED_FIFO),
//   vrc_machinebox_memory_locked (gauge: 1 when the process's memory is locked, --mlock),
//   vrc_machinebox_cycle_period_max_seconds (gauge: the longest start-to-start period since the
//     box started, exact where the period histogram's buckets are coarse).
// Every cycle it also hands the candump log's lines over (CandumpWriter::Flush), when there is one.
//
// Thread-safety: the observer calls come from the controller's cycle thread, one at a time;
// ReportCycleThread and ReportMemoryLock from any thread.
#pragma once

#include <cstdint>

#include "internal/canbus/candump.h"
#include "internal/canbus/counting_bus.h"
#include "internal/machine/cycle_thread.h"
#include "internal/machine/motion_controller.h"
#include "prometheus/counter.h"
#include "prometheus/gauge.h"
#include "prometheus/histogram.h"
#include "prometheus/registry.h"

namespace vrc::machine {

class MachineMetrics final : public MachineObserver {
 public:
  // Registers the metric families in `registry`. `controller` and `bus` are read every cycle;
  // `log` (may be null) is flushed every cycle. All must outlive the observer; register it with
  // controller.AddObserver.
  MachineMetrics(prometheus::Registry& registry, const MotionController& controller,
                 const canbus::CountingBus& bus, canbus::CandumpWriter* log);

  // Sets vrc_machinebox_cycle_realtime from the cycle thread's scheduling (after Start).
  void ReportCycleThread(const CycleThreadStats& stats);
  // Sets vrc_machinebox_memory_locked from what LockProcessMemory did (0 when it was not tried).
  void ReportMemoryLock(const MemoryLock& lock);

  void OnCycle(const CycleFeedback& feedback) override;
  void OnCycleTiming(const CycleTiming& timing) override;
  void OnSetpointLatency(const SetpointLatency& latency) override;

 private:
  const MotionController& controller_;
  const canbus::CountingBus& bus_;
  canbus::CandumpWriter* log_;
  prometheus::Histogram *period_, *jitter_, *transport_, *queueing_;
  prometheus::Counter *frames_, *frame_errors_, *watchdog_trips_, *faults_, *missed_;
  prometheus::Gauge* realtime_;
  prometheus::Gauge* memory_locked_;
  prometheus::Gauge* period_max_;
  double period_max_s_ = 0;
  int64_t last_frames_ = 0, last_frame_errors_ = 0, last_trips_ = 0, last_faults_ = 0,
          last_missed_ = 0;
};

}  // namespace vrc::machine
