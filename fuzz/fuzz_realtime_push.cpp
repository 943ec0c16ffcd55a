// libFuzzer target: the realtime push and the connect replies, as the client reads them —
// scrubplan::robot::decode_realtime_datagram (the UDP datagram) and the controller_info.hpp
// decoders (software info, realtime-push configuration, joint arrays, work frame, installation
// pose), each on the same input. Invariants: never a throw or a crash; a decoded datagram has
// finite joints (and speeds), a rigid waypoint, an error list without zeros, and decodes the same
// with a CRLF after it; decoded limits and frames are finite.
#include <Eigen/Geometry>
#include <string>

#include "fuzz_check.hpp"
#include "scrubplan/robot/controller_info.hpp"
#include "scrubplan/robot/realtime_push.hpp"

using namespace scrubplan;
using namespace scrubplan::robot;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text = fuzz::bytes(data, size);
  const auto d = decode_realtime_datagram(text);
  if (d.ok()) {
    const RealtimeState& s = d.value();
    fuzz::check(s.q.allFinite(), "finite joints");
    fuzz::check(!s.qd || s.qd->allFinite(), "finite joint speeds");
    fuzz::check(fuzz::rigid(s.work_T_tool), "a rigid waypoint");
    for (const int e : s.errors) fuzz::check(e > 0, "no zero or negative code in the list");
    fuzz::check(s.first_error() == (s.errors.empty() ? 0 : s.errors.front()), "first error");
    if (text.size() < 2 || text.substr(text.size() - 2) != "\r\n") {
      const auto again = decode_realtime_datagram(std::string(text) + "\r\n");
      fuzz::check(again.ok() && again.value().q == s.q, "the same with a CRLF after it");
    }
  } else {
    fuzz::check(d.status().code == StatusCode::protocol && !d.status().text.empty(),
                "a failure is a protocol status with a message");
  }
  (void)decode_software_info(text);
  if (const auto p = decode_realtime_push_config(text); p.ok()) {
    fuzz::check(p.value().port <= 65535 && p.value().force_coordinate >= -1, "push in range");
  }
  if (const auto j =
          decode_joint_array(text, "joint_max_speed", "joint_speed", wire::kJointSpeedUnit);
      j.ok()) {
    fuzz::check(j.value().allFinite(), "finite joint array");
  }
  if (const auto w = decode_work_frame(text); w.ok()) {
    fuzz::check(fuzz::rigid(w.value().second), "a rigid work frame");
  }
  if (const auto i = decode_install_pose(text); i.ok()) {
    fuzz::check(i.value().allFinite(), "finite install pose");
  }
  return 0;
}
