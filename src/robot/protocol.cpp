// RM-65 JSON codec (see include/scrubplan/robot/protocol.hpp).
#include "scrubplan/robot/protocol.hpp"

#include <algorithm>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <optional>

#include "scrubplan/robot/framing.hpp"
#include "wire_json.hpp"

namespace scrubplan::robot {

using nlohmann::json;

std::string_view status_code_name(StatusCode code) {
  switch (code) {
    case StatusCode::ok:
      return "ok";
    case StatusCode::not_connected:
      return "not connected";
    case StatusCode::connect_failed:
      return "connect failed";
    case StatusCode::timeout:
      return "timeout";
    case StatusCode::disconnected:
      return "disconnected";
    case StatusCode::protocol:
      return "protocol error";
    case StatusCode::controller:
      return "controller";
  }
  return "unknown";
}

std::string_view controller_error_text(int code) {
  switch (code) {
    case 0x0000:
      return "no error";
    case 0x1001:
      return "joint communication error";
    case 0x1002:
      return "target angle beyond the joint limit";
    case 0x1003:
      return "target unreachable (singular point)";
    case 0x1004:
      return "real-time kernel communication error";
    case 0x1005:
      return "joint communication bus error";
    case 0x1006:
      return "planning-layer kernel error";
    case 0x1007:
      return "joint overspeed";
    case 0x1008:
      return "end interface board not connected";
    case 0x1009:
      return "speed limit exceeded";
    case 0x100A:
      return "acceleration limit exceeded";
    case 0x100B:
      return "joint brake not released";
    case 0x100C:
      return "overspeed during drag teaching";
    case 0x100D:
      return "arm collision";
    case 0x100E:
      return "no such work frame";
    case 0x100F:
      return "no such tool frame";
    case 0x1010:
      return "joint disabled";
    case 0x1011:
      return "arc planning error";
    case 0x1012:
      return "self-collision";
    case 0x1013:
      return "electronic fence collision";
    case 0x1014:
      return "joint soft limit exceeded";
    case 0x2001:
      return "gripper error";
    case 0x2002:
      return "dexterous hand error";
    case 0x2003:
      return "six-axis force module error";
    case 0x2004:
      return "one-axis force module error";
    case 0x2005:
      return "output current error";
    case 0x5003:
      return "controller over-temperature";
    case 0x5005:
      return "controller over-current";
    case 0x5006:
      return "controller under-current";
    case 0x5007:
      return "controller over-voltage";
    case 0x5008:
      return "controller under-voltage";
    case 0x5009:
      return "controller real-time kernel communication error";
    default:
      return "unknown error code";
  }
}

std::string Status::describe() const {
  std::string s(status_code_name(code));
  if (controller_code != 0) {
    char buf[16];
    std::snprintf(buf, sizeof buf, " (0x%04X)", static_cast<unsigned>(controller_code));
    s += buf;
  }
  if (!text.empty()) s += ": " + text;
  return s;
}

// ---- encoders --------------------------------------------------------------------------------

namespace {

std::string finish(const json& j) {
  return j.dump() + "\r\n";
}

void require_percent(int v, int lo, const char* what) {
  detail::require(v >= lo && v <= 100, "robot: ", what, " must be in [", lo, ", 100], got ", v);
}

void require_tool_name(std::string_view name) {
  detail::require(!name.empty() && name.size() <= 10,
                  "robot: a tool name has 1 to 10 characters, got '", std::string(name), "'");
  for (const char c : name) {
    const bool ok =
        (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_';
    detail::require(ok, "robot: a tool name is [A-Za-z0-9_], got '", std::string(name), "'");
  }
}

}  // namespace

std::string encode_command(std::string_view name) {
  detail::require(!name.empty(), "robot::encode_command: empty command name");
  for (const char c : name) {
    detail::require((c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_',
                    "robot::encode_command: bad command name '", std::string(name), "'");
  }
  return finish(json{{"command", std::string(name)}});
}

std::string encode_movej(const Joints& q, int v_percent, int r_percent, bool trajectory_connect) {
  require_percent(v_percent, 1, "movej v");
  require_percent(r_percent, 0, "movej r");
  return finish(json{{"command", "movej"},
                     {"joint", wire::joints_to_wire(q)},
                     {"v", v_percent},
                     {"r", r_percent},
                     {"trajectory_connect", trajectory_connect ? 1 : 0}});
}

std::string encode_movel(const Pose3d& work_T_tool, int v_percent, int r_percent,
                         bool trajectory_connect) {
  require_percent(v_percent, 1, "movel v");
  require_percent(r_percent, 0, "movel r");
  return finish(json{{"command", "movel"},
                     {"pose", wire::pose_to_wire(work_T_tool)},
                     {"v", v_percent},
                     {"r", r_percent},
                     {"trajectory_connect", trajectory_connect ? 1 : 0}});
}

std::string encode_movej_canfd(const Joints& q, bool follow) {
  return finish(
      json{{"command", "movej_canfd"}, {"joint", wire::joints_to_wire(q)}, {"follow", follow}});
}

std::string encode_movep_canfd(const Pose3d& work_T_tool, bool follow) {
  return finish(json{
      {"command", "movep_canfd"}, {"pose", wire::pose_to_wire(work_T_tool)}, {"follow", follow}});
}

std::string encode_set_manual_tool_frame(std::string_view name, const Pose3d& flange_T_tool,
                                         double payload_kg, const Eigen::Vector3d& flange_p_com) {
  require_tool_name(name);
  detail::require(std::isfinite(payload_kg) && payload_kg >= 0.0 && payload_kg <= 5.0,
                  "robot: payload must be in [0, 5] kg, got ", payload_kg);
  std::array<std::int64_t, 3> com{};
  for (int i = 0; i < 3; ++i) {
    com[static_cast<std::size_t>(i)] = wire::to_wire(flange_p_com[i], wire::kPositionUnit);
  }
  return finish(json{{"command", "set_manual_tool_frame"},
                     {"tool_name", std::string(name)},
                     {"tool_pose", wire::pose_to_wire(flange_T_tool)},
                     {"payload", wire::to_wire(payload_kg, wire::kPayloadUnit)},
                     {"position", com}});
}

std::string encode_change_tool_frame(std::string_view name) {
  require_tool_name(name);
  return finish(json{{"command", "set_change_tool_frame"}, {"tool_name", std::string(name)}});
}

// ---- decoders --------------------------------------------------------------------------------

namespace {

using wirejson::Fail;
using wirejson::get_bool;
using wirejson::get_int;
using wirejson::get_int_array;

Result<Message> fail(const std::string& why, std::string_view text) {
  return Status::failure(StatusCode::protocol, why + " in '" + printable_excerpt(text, 80) + "'");
}

Result<Message> decode_state(const json& j, const std::string& state, std::string_view text) {
  try {
    if (state == "current_arm_state") {
      const json* as = wirejson::member(j, "arm_state");
      if (as == nullptr || !as->is_object()) throw Fail{"'arm_state' missing or not an object"};
      ArmState s;
      s.q = wire::joints_from_wire(get_int_array<6>(*as, "joint"));
      const auto pose = get_int_array<6>(*as, "pose");
      s.work_xyzrpy_tool = wire::xyzrpy_from_wire(pose);
      s.work_T_tool = pose_from_xyz_rpy<double>(s.work_xyzrpy_tool);
      const bool has_codes = wirejson::member(*as, "arm_err") != nullptr ||
                             wirejson::member(*as, "sys_err") != nullptr;
      const json* err = wirejson::member(*as, "err");
      if (!has_codes && err == nullptr) throw Fail{"no 'err' nor 'arm_err'/'sys_err'"};
      if (has_codes) {
        s.arm_err = static_cast<int>(get_int(*as, "arm_err", 0, 0xFFFFFF));
        s.sys_err = static_cast<int>(get_int(*as, "sys_err", 0, 0xFFFFFF));
        if (s.arm_err != 0) s.errors.push_back(s.arm_err);
        if (s.sys_err != 0) s.errors.push_back(s.sys_err);
      }
      if (err != nullptr) {
        if (!err->is_array() || err->size() > 24) {
          throw Fail{"'err' must be an array of at most 24 codes"};
        }
        for (const json& e : *err) {
          const auto v = wirejson::as_int(e, "err[]", 0, 0xFFFFFF);
          if (v != 0 && std::find(s.errors.begin(), s.errors.end(), v) == s.errors.end()) {
            s.errors.push_back(static_cast<int>(v));
          }
        }
      }
      s.form = has_codes && err != nullptr ? ErrorForm::both
               : has_codes                 ? ErrorForm::codes
                                           : ErrorForm::err_array;
      return Message{std::move(s)};
    }
    if (state == "joint_degree") {
      return Message{JointDegree{wire::joints_from_wire(get_int_array<6>(j, "joint"))}};
    }
    if (state == "joint_state") {
      JointState s;
      s.q = wire::joints_from_wire(get_int_array<6>(j, "joint"));
      s.arm_err = static_cast<int>(get_int(j, "arm_err", 0, 0xFFFFFF, 0));
      return Message{s};
    }
    if (state == "pose_state") {
      PoseState s;
      s.work_T_tool = wire::pose_from_wire(get_int_array<6>(j, "pose"));
      s.q = wire::joints_from_wire(get_int_array<6>(j, "joint"));
      s.arm_err = static_cast<int>(get_int(j, "arm_err", 0, 0xFFFFFF, 0));
      return Message{s};
    }
    if (state == "current_trajectory_state") {
      TrajectoryState s;
      s.arrived = get_bool(j, "trajectory_state");
      s.device = static_cast<int>(get_int(j, "device", 0, 16, 0));
      s.connect = get_int(j, "trajectory_connect", 0, 1, 0) != 0;
      return Message{s};
    }
    if (state == "current_tool_frame") {
      ToolFrame t;
      const json* name = wirejson::member(j, "tool_name");
      if (name == nullptr || !name->is_string() ||
          name->get_ref<const std::string&>().size() > 64) {
        throw Fail{"'tool_name' missing or not a short string"};
      }
      t.name = name->get<std::string>();
      t.flange_T_tool = wire::pose_from_wire(get_int_array<6>(j, "pose"));
      t.payload_kg = wire::from_wire(get_int(j, "payload", 0, 1000000, 0), wire::kPayloadUnit);
      if (wirejson::member(j, "position") != nullptr) {
        const auto p = get_int_array<3>(j, "position");
        for (int i = 0; i < 3; ++i) {
          t.flange_p_com[i] = wire::from_wire(p[static_cast<std::size_t>(i)], wire::kPositionUnit);
        }
      }
      return Message{std::move(t)};
    }
  } catch (const Fail& f) {
    return fail("'" + state + "': " + f.what, text);
  } catch (const scrubplan::Error& e) {  // e.g. a pose that is not a rotation
    return fail("'" + state + "': " + e.what(), text);
  }
  return Message{OtherMessage{state, std::string(text)}};
}

}  // namespace

Result<Message> decode_message(std::string_view text) {
  json j = json::parse(text.begin(), text.end(), nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) return fail("not valid JSON", text);
  if (!j.is_object()) return fail("not a JSON object", text);
  try {
    const json* state = wirejson::member(j, "state");
    const json* command = wirejson::member(j, "command");
    if (state != nullptr && state->is_string()) {
      if (command == nullptr) return decode_state(j, state->get<std::string>(), text);
    }
    if (command != nullptr) {
      if (!command->is_string()) return fail("'command' is not a string", text);
      Ack a;
      a.command = command->get<std::string>();
      if (a.command.empty()) return fail("'command' is empty", text);  // no request has no name
      // Query replies keyed by "command" whose booleans are data, not a result (docs/PROTOCOL.md
      // §1: get_realtime_push's "enable"); the others carry none.
      if (a.command == "get_realtime_push" || a.command == "get_DH_data" ||
          a.command == "arm_software_info") {
        return Message{OtherMessage{a.command, std::string(text)}};
      }
      // The result key: the first boolean member (receive_state, arm_stop, set_state, state, …).
      for (auto it = j.begin(); it != j.end(); ++it) {
        if (it.value().is_boolean()) {
          a.key = it.key();
          a.accepted = it.value().get<bool>();
          return Message{std::move(a)};
        }
      }
      return Message{OtherMessage{a.command, std::string(text)}};
    }
    if (state != nullptr) return fail("'state' is not a string", text);
  } catch (const json::exception& e) {
    return fail(std::string("bad JSON value: ") + e.what(), text);
  }
  return Message{OtherMessage{"", std::string(text)}};
}

ReplyKey reply_key(const Message& m) {
  struct Visitor {
    ReplyKey operator()(const Ack& a) const { return {false, a.command}; }
    ReplyKey operator()(const ArmState&) const { return {true, "current_arm_state"}; }
    ReplyKey operator()(const JointDegree&) const { return {true, "joint_degree"}; }
    ReplyKey operator()(const JointState&) const { return {true, "joint_state"}; }
    ReplyKey operator()(const PoseState&) const { return {true, "pose_state"}; }
    ReplyKey operator()(const TrajectoryState&) const { return {true, "current_trajectory_state"}; }
    ReplyKey operator()(const ToolFrame&) const { return {true, "current_tool_frame"}; }
    ReplyKey operator()(const OtherMessage& o) const { return {true, o.name}; }
  };
  return std::visit(Visitor{}, m);
}

}  // namespace scrubplan::robot
