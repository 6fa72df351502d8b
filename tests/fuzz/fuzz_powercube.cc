// The PowerCube frame decoders (drives/powercube_protocol.h) and the two sides that decode frames
// off the bus: the host's PowerCubeGroup reading answers (Discover, CollectState) and the simulated
// modules reading requests. Input: byte 0 chooses the side (even: host, odd: modules), then frames
// of [id low, id high | extended flag in bit 7, dlc, data...] taken by FuzzedDataProvider. Every
// frame also goes through DecodeRequest, DecodeAnswer and the parameter accessors.
#include <fuzzer/FuzzedDataProvider.h>

#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

#include "internal/canbus/virtual_bus.h"
#include "internal/common/clock.h"
#include "internal/drives/powercube_group.h"
#include "internal/drives/powercube_protocol.h"
#include "internal/drives/simulated_powercube.h"

namespace {

namespace pc = vrc::drives::powercube;

// At most this many frames per input: enough for a Discover's answers of three modules.
constexpr int kMaxFrames = 64;

vrc::canbus::CanFrame TakeFrame(FuzzedDataProvider& in) {
  vrc::canbus::CanFrame frame;
  const uint16_t id = in.ConsumeIntegral<uint16_t>();
  frame.extended = (id & 0x8000) != 0;
  frame.id =
      frame.extended ? (id & 0x7FFF) | (in.ConsumeIntegral<uint32_t>() & 0x1FFF8000u) : id & 0x7FF;
  frame.dlc = in.ConsumeIntegralInRange<uint8_t>(0, 8);
  for (int i = 0; i < frame.dlc; ++i)
    frame.data[static_cast<size_t>(i)] = in.ConsumeIntegral<uint8_t>();
  return frame;
}

void Decode(const vrc::canbus::CanFrame& frame) {
  if (absl::StatusOr<pc::Request> request = pc::DecodeRequest(frame); request.ok()) {
    for (int offset = 0; offset < 8; ++offset) {
      (void)request->F32At(offset);
      (void)request->U32At(offset);
      (void)request->U16At(offset);
    }
  }
  absl::StatusOr<pc::Answer> answer = pc::DecodeAnswer(frame);
  if (!answer.ok()) return;
  for (pc::Param param : {pc::Param::kActFPos, pc::Param::kActState, pc::Param::kDefVersion}) {
    (void)pc::ParamFloat(*answer, param);
    (void)pc::ParamU32(*answer, param);
    (void)pc::ParamU16(*answer, param);
  }
  (void)pc::DecodeExtended(*answer);
  (void)pc::IsAckOf(*answer, pc::Command::kSetMove, static_cast<uint8_t>(pc::MotionType::kFStep));
  if (absl::StatusOr<uint32_t> state = pc::ParamU32(*answer, pc::Param::kActState); state.ok()) {
    (void)pc::DecodeState(*state);
  }
}

// Answers from "modules" 1..3 (the input) to a PowerCubeGroup's Discover and state polls.
void RunHost(FuzzedDataProvider& in) {
  vrc::FakeClock clock;
  vrc::canbus::VirtualBus bus;
  std::unique_ptr<vrc::canbus::CanBus> host = bus.Attach();
  vrc::drives::PowerCubeGroupOptions options;
  options.module_ids = {1, 2, 3};
  // Only Reset and Home wait for these (not called here); the calls below wait for nothing.
  options.poll_interval = absl::Milliseconds(1);
  options.answer_timeout = absl::Milliseconds(1);
  absl::StatusOr<std::unique_ptr<vrc::drives::PowerCubeGroup>> group =
      vrc::drives::PowerCubeGroup::Create(*host, clock, options);
  if (!group.ok()) std::abort();
  for (int i = 0; i < kMaxFrames && in.remaining_bytes() > 0; ++i) {
    const vrc::canbus::CanFrame frame = TakeFrame(in);
    Decode(frame);
    (void)bus.Inject(frame);
    switch (in.ConsumeIntegralInRange<int>(0, 3)) {
      case 0:
        (void)(*group)->Discover(absl::ZeroDuration());
        break;
      case 1:
        (void)(*group)->RequestState();
        (void)(*group)->CollectState(absl::ZeroDuration());
        break;
      default:
        break;  // more frames queue up first
    }
  }
  (void)(*group)->CollectState(absl::ZeroDuration());
}

// Requests (the input) to three simulated modules, the clock moving between frames.
void RunModules(FuzzedDataProvider& in) {
  vrc::FakeClock clock;
  vrc::canbus::VirtualBus bus;
  absl::StatusOr<std::unique_ptr<vrc::drives::SimulatedArm>> arm =
      vrc::drives::SimulatedArm::Create(bus, clock, 3);
  if (!arm.ok()) std::abort();
  std::unique_ptr<vrc::canbus::CanBus> host = bus.Attach();
  for (int i = 0; i < kMaxFrames && in.remaining_bytes() > 0; ++i) {
    const vrc::canbus::CanFrame frame = TakeFrame(in);
    Decode(frame);
    (void)host->Send(frame);
    clock.Advance(std::chrono::milliseconds(in.ConsumeIntegralInRange<int>(0, 200)));
    while (true) {
      absl::StatusOr<vrc::canbus::TimedFrame> answer = host->Receive(absl::ZeroDuration());
      if (!answer.ok()) break;
      Decode(answer->frame);
    }
  }
  (void)(*arm)->positions();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  FuzzedDataProvider in(data + 1, size - 1);
  if ((data[0] & 1) == 0) {
    RunHost(in);
  } else {
    RunModules(in);
  }
  return 0;
}
