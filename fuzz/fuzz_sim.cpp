// libFuzzer target: scrubplan::robot::SimCore::handle, the simulator's request handling. Input:
// byte 0 picks the generation (2 or 3) and the state form; then records of one byte (the time
// step since the previous message, 0-255 ms) and a message up to the next '\n' (at most 64
// messages). Invariants: every reply and push the simulator sends decodes (decode_message) and
// is not empty; the clock follows the message times; the joints stay finite and within the
// arm's limits.
#include <string>

#include "fuzz_check.hpp"
#include "scrubplan/robot/arm_model.hpp"
#include "scrubplan/robot/protocol.hpp"
#include "scrubplan/robot/simulator.hpp"

namespace {
using namespace scrubplan;
using namespace scrubplan::robot;

const std::shared_ptr<const ArmModel>& arm() {
  static const auto a = rm65_arm();
  return a;
}

void check_replies(const std::vector<std::string>& replies) {
  for (const auto& r : replies) {
    fuzz::check(!r.empty(), "a reply is not empty");
    fuzz::check(decode_message(r).ok(), "every reply decodes");
  }
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  SimConfig c;
  c.generation = (data[0] & 1) ? 2 : 3;
  c.state_form = static_cast<StateForm>((data[0] >> 1) % 3);
  c.arm = arm();
  constexpr double kDeg = wire::kPi / 180.0;
  c.initial_q << 0, 20 * kDeg, 70 * kDeg, 0, 90 * kDeg, 0;  // FACTS.md §1.4's home
  c.keep_logs_in_memory = false;
  SimCore core(c);
  const Joints lo = arm()->lower(), hi = arm()->upper();
  const std::string_view in = fuzz::bytes(data + 1, size - 1);
  double t = 0;
  std::size_t pos = 0;
  for (std::uint64_t seq = 1; pos < in.size() && seq <= 64; ++seq) {
    t += static_cast<unsigned char>(in[pos++]) * 1e-3;
    std::size_t end = in.find('\n', pos);
    if (end == std::string_view::npos) end = in.size();
    check_replies(core.handle(in.substr(pos, end - pos), t, seq));
    pos = end + 1;
    fuzz::check(core.now() <= t + 1e-12, "the clock follows the messages");
    const Joints q = core.joints();
    fuzz::check(q.allFinite(), "finite joints");
    fuzz::check((q.array() >= lo.array() - 1e-9).all() && (q.array() <= hi.array() + 1e-9).all(),
                "joints within the limits");
  }
  check_replies(core.advance(t + 0.5));
  return 0;
}
