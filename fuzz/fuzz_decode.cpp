// libFuzzer target: scrubplan::robot::decode_message (RM-65 replies and pushes). Invariants: a
// failure is a protocol Status with a message; a decoded message is well-formed (finite joints
// and poses, rigid transforms, error lists without zeros, first_error the first of them) and
// decoding is deterministic (the same text gives the same kind and reply key).
#include <Eigen/Geometry>

#include "fuzz_check.hpp"
#include "scrubplan/robot/protocol.hpp"

namespace {
using namespace scrubplan;
using namespace scrubplan::robot;

void check_message(const Message& m) {
  if (const auto* s = std::get_if<ArmState>(&m)) {
    fuzz::check(s->q.allFinite() && s->work_xyzrpy_tool.allFinite(), "finite arm state");
    fuzz::check(fuzz::rigid(s->work_T_tool), "rigid arm state pose");
    for (const int e : s->errors) fuzz::check(e != 0, "no zero in the error list");
    fuzz::check(s->first_error() == (s->errors.empty() ? 0 : s->errors.front()), "first error");
  } else if (const auto* d = std::get_if<JointDegree>(&m)) {
    fuzz::check(d->q.allFinite(), "finite joint degree");
  } else if (const auto* j = std::get_if<JointState>(&m)) {
    fuzz::check(j->q.allFinite(), "finite joint state");
  } else if (const auto* p = std::get_if<PoseState>(&m)) {
    fuzz::check(p->q.allFinite() && fuzz::rigid(p->work_T_tool), "finite rigid pose state");
  } else if (const auto* t = std::get_if<ToolFrame>(&m)) {
    fuzz::check(fuzz::rigid(t->flange_T_tool) && std::isfinite(t->payload_kg) &&
                    t->flange_p_com.allFinite(),
                "finite tool frame");
  } else if (const auto* a = std::get_if<Ack>(&m)) {
    fuzz::check(!a->command.empty(), "an ack names its command");
  }
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text = fuzz::bytes(data, size);
  const auto r = decode_message(text);
  if (!r.ok()) {
    fuzz::check(r.status().code == StatusCode::protocol, "a protocol status");
    fuzz::check(!r.status().text.empty(), "a message");
    return 0;
  }
  check_message(r.value());
  const auto again = decode_message(text);
  fuzz::check(again.ok() && again.value().index() == r.value().index(), "deterministic kind");
  fuzz::check(reply_key(again.value()) == reply_key(r.value()), "deterministic key");
  return 0;
}
