#include "internal/machine/machine_metrics.h"

#include <gtest/gtest.h>

#include <chrono>
#include <memory>
#include <string>
#include <vector>

#include "internal/canbus/virtual_bus.h"
#include "internal/machine/fake_drive_group.h"

namespace vrc::machine {
namespace {

using std::chrono::milliseconds;

MachineConfig TwoJoints() {
  MachineConfig c;
  c.joints.resize(2);
  for (int j = 0; j < 2; ++j) {
    c.joints[static_cast<size_t>(j)].name = j == 0 ? "a1" : "a2";
    c.joints[static_cast<size_t>(j)].module_index = j;
    c.joints[static_cast<size_t>(j)].limits = {-2, 2, 1, 2};
  }
  return c;
}

// The value of the sample without labels of family `name` (a counter or gauge), or of the
// histogram's sample count; -1 when the registry has no such family.
double Sample(prometheus::Registry& registry, const std::string& name) {
  for (const prometheus::MetricFamily& family : registry.Collect()) {
    if (family.name != name || family.metric.empty()) continue;
    const prometheus::ClientMetric& m = family.metric.front();
    switch (family.type) {
      case prometheus::MetricType::Counter:
        return m.counter.value;
      case prometheus::MetricType::Gauge:
        return m.gauge.value;
      case prometheus::MetricType::Histogram:
        return static_cast<double>(m.histogram.sample_count);
      default:
        return -1;
    }
  }
  return -1;
}

class MachineMetricsTest : public ::testing::Test {
 protected:
  MachineMetricsTest()
      : drives_({1, 2}, {{-10, 10, 5, 10}, {-10, 10, 5, 10}}, &clock_),
        counting_(bus_.Attach()),
        peer_(bus_.Attach()) {
    absl::StatusOr<std::unique_ptr<MotionController>> c =
        MotionController::Create(TwoJoints(), drives_, clock_);
    EXPECT_TRUE(c.ok()) << c.status();
    controller_ = *std::move(c);
    metrics_ = std::make_unique<MachineMetrics>(registry_, *controller_, counting_, nullptr);
    controller_->AddObserver(metrics_.get());
  }
  ~MachineMetricsTest() override { controller_->RemoveObserver(metrics_.get()); }

  void Cycle() {
    controller_->RunCycle();
    clock_.Advance(milliseconds(25));
  }

  FakeClock clock_;
  testing::FakeDriveGroup drives_;
  canbus::VirtualBus bus_;
  canbus::CountingBus counting_;
  std::unique_ptr<canbus::CanBus> peer_;
  prometheus::Registry registry_;
  std::unique_ptr<MotionController> controller_;
  std::unique_ptr<MachineMetrics> metrics_;
};

TEST_F(MachineMetricsTest, CountersFollowTheBusAndTheControllerEveryCycle) {
  canbus::CanFrame frame;
  frame.id = 0x100;
  frame.dlc = 2;
  ASSERT_TRUE(counting_.Send(frame).ok());
  ASSERT_TRUE(counting_.Send(frame).ok());
  frame.dlc = 9;
  EXPECT_FALSE(counting_.Send(frame).ok());
  EXPECT_EQ(Sample(registry_, "vrc_machinebox_can_frames_sent_total"), 0);  // until a cycle
  Cycle();
  EXPECT_EQ(Sample(registry_, "vrc_machinebox_can_frames_sent_total"), 2);
  EXPECT_EQ(Sample(registry_, "vrc_machinebox_can_send_errors_total"), 1);
  EXPECT_EQ(Sample(registry_, "vrc_machinebox_faults_total"), 0);

  drives_.SetFault(1, "watchdog timeout");
  Cycle();
  EXPECT_EQ(Sample(registry_, "vrc_machinebox_faults_total"), 1);
  Cycle();  // still in FAULT: no new one
  EXPECT_EQ(Sample(registry_, "vrc_machinebox_faults_total"), 1);
  EXPECT_EQ(Sample(registry_, "vrc_machinebox_can_frames_sent_total"), 2);
  EXPECT_EQ(Sample(registry_, "vrc_machinebox_watchdog_trips_total"), 0);
}

TEST_F(MachineMetricsTest, ScheduleAndLatencyHistogramsAndTheRealtimeGauge) {
  CycleTiming first{.jitter = Nanos(milliseconds(1)), .period = Nanos(0)};
  controller_->RecordCycleTiming(first);  // the first cycle has no period
  CycleTiming late{
      .jitter = Nanos(milliseconds(2)), .period = Nanos(milliseconds(50)), .missed = 1};
  controller_->RecordCycleTiming(late);
  EXPECT_EQ(Sample(registry_, "vrc_machinebox_cycle_jitter_seconds"), 2);
  EXPECT_EQ(Sample(registry_, "vrc_machinebox_cycle_period_seconds"), 1);
  Cycle();
  EXPECT_EQ(Sample(registry_, "vrc_machinebox_missed_cycles_total"), 1);

  SetpointLatency latency;
  latency.transport = Nanos(-5);  // the clocks disagree: counted as 0
  latency.queueing = milliseconds(25);
  metrics_->OnSetpointLatency(latency);
  EXPECT_EQ(Sample(registry_, "vrc_machinebox_setpoint_transport_latency_seconds"), 1);
  EXPECT_EQ(Sample(registry_, "vrc_machinebox_setpoint_queueing_latency_seconds"), 1);

  EXPECT_EQ(Sample(registry_, "vrc_machinebox_cycle_realtime"), 0);
  CycleThreadStats realtime;
  realtime.realtime = true;
  metrics_->ReportCycleThread(realtime);
  EXPECT_EQ(Sample(registry_, "vrc_machinebox_cycle_realtime"), 1);
}

}  // namespace
}  // namespace vrc::machine
