// What a controller tells a client at connect (see include/scrubplan/robot/controller_info.hpp).
#include "scrubplan/robot/controller_info.hpp"

#include <array>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>

#include "scrubplan/robot/client.hpp"
#include "wire_json.hpp"

namespace scrubplan::robot {

using nlohmann::json;

namespace {

Status bad(const std::string& what, std::string_view text) {
  std::string shown(text.substr(0, 120));
  if (text.size() > 120) shown += "…";
  return Status::failure(StatusCode::protocol, what + " in " + shown);
}

// The reply as an object whose `key` is `value`, or a status.
Result<json> object_with(std::string_view text, const char* key, const std::string& value) {
  json j = json::parse(text.begin(), text.end(), nullptr, false);
  if (!j.is_object()) return bad("not a JSON object", text);
  const json* v = wirejson::member(j, key);
  if (v == nullptr || !v->is_string() || v->get<std::string>() != value)
    return bad(std::string("'") + key + "' is not \"" + value + "\"", text);
  return j;
}

std::string string_or_empty(const json& j, const char* key) {
  const json* v = wirejson::member(j, key);
  return v != nullptr && v->is_string() ? v->get<std::string>() : std::string();
}

std::string describe_joint(const char* what, int i, double model, double ctrl, double scale,
                           const char* unit) {
  char buf[160];
  std::snprintf(buf, sizeof buf, "joint %d %s: model %.3f %s, controller %.3f %s", i + 1, what,
                model * scale, unit, ctrl * scale, unit);
  return buf;
}

}  // namespace

bool ControllerInfo::work_frame_is_base() const {
  const double angle = Eigen::AngleAxisd(base_T_work.linear()).angle();
  return base_T_work.translation().norm() <= 1e-6 && std::abs(angle) <= 1e-3;
}

Result<SoftwareInfo> decode_software_info(std::string_view text) {
  auto j = object_with(text, "command", "arm_software_info");
  if (!j.ok()) return j.status();
  SoftwareInfo s;
  s.product = string_or_empty(j.value(), "Product_version");
  if (const json* ctrl = wirejson::member(j.value(), "ctrl_info"); ctrl != nullptr) {
    if (!ctrl->is_object()) return bad("'ctrl_info' is not an object", text);
    s.controller_version = string_or_empty(*ctrl, "version");
  }
  return s;
}

Result<RealtimePushConfig> decode_realtime_push_config(std::string_view text) {
  auto r = object_with(text, "command", "get_realtime_push");
  if (!r.ok()) return r.status();
  const json& j = r.value();
  RealtimePushConfig p;
  try {
    p.cycle = static_cast<int>(wirejson::get_int(j, "cycle", 0, 1000000));
    p.enable = wirejson::get_bool(j, "enable");
    p.port = static_cast<std::uint16_t>(wirejson::get_int(j, "port", 0, 65535));
    p.force_coordinate = static_cast<int>(wirejson::get_int(j, "force_coordinate", -1, 2, -1));
    p.ip = string_or_empty(j, "ip");
    if (const json* c = wirejson::member(j, "custom"); c != nullptr) {
      if (!c->is_object()) throw wirejson::Fail{"'custom' is not an object"};
      p.joint_speed = wirejson::get_bool(*c, "joint_speed", false);
      p.arm_current_status = wirejson::get_bool(*c, "arm_current_status", false);
      p.lift_state = wirejson::get_bool(*c, "lift_state", false);
      p.expand_state = wirejson::get_bool(*c, "expand_state", false);
      p.hand_state = wirejson::get_bool(*c, "hand", false);
      p.aloha_state = wirejson::get_bool(*c, "aloha_state", false);
    } else {
      p.joint_speed = p.arm_current_status = false;
    }
  } catch (const wirejson::Fail& f) {
    return bad(f.what, text);
  }
  return p;
}

Result<Joints> decode_joint_array(std::string_view text, const std::string& state,
                                  const std::string& key, double unit) {
  auto r = object_with(text, "state", state);
  if (!r.ok()) return r.status();
  try {
    const auto w = wirejson::get_int_array<6>(r.value(), key.c_str());
    Joints q;
    for (int i = 0; i < 6; ++i) q[i] = wire::from_wire(w[std::size_t(i)], unit);
    return q;
  } catch (const wirejson::Fail& f) {
    return bad(f.what, text);
  }
}

Result<std::pair<std::string, Pose3d>> decode_work_frame(std::string_view text) {
  auto r = object_with(text, "state", "current_work_frame");
  if (!r.ok()) return r.status();
  try {
    const json* name = wirejson::member(r.value(), "frame_name");
    if (name == nullptr || !name->is_string()) throw wirejson::Fail{"'frame_name' missing"};
    const Pose3d T = wire::pose_from_wire(wirejson::get_int_array<6>(r.value(), "pose"));
    return std::make_pair(name->get<std::string>(), T);
  } catch (const wirejson::Fail& f) {
    return bad(f.what, text);
  }
}

Result<Eigen::Vector3d> decode_install_pose(std::string_view text) {
  auto r = object_with(text, "state", "install_pose");
  if (!r.ok()) return r.status();
  try {
    const auto w = wirejson::get_int_array<3>(r.value(), "pose");
    return Eigen::Vector3d(double(w[0]), double(w[1]), double(w[2]));
  } catch (const wirejson::Fail& f) {
    return bad(f.what, text);
  }
}

namespace {

// One query's reply text (an OtherMessage, the replies this layer does not model).
Result<std::string> ask(Client& c, const char* command, const char* reply_name) {
  Result<Message> r = c.request(encode_command(command), ReplyKey{true, reply_name});
  if (!r.ok()) return r.status();
  if (const auto* o = std::get_if<OtherMessage>(&r.value())) return o->json;
  return Status::failure(StatusCode::protocol, std::string(command) + ": unexpected reply");
}

// The generation and the software info: get_arm_software_info, else (no reply: the link closed)
// get_arm_software_version after a reconnect.
Status read_generation(Client& c, ControllerInfo& info) {
  const Result<std::string> sw = ask(c, "get_arm_software_info", "arm_software_info");
  if (sw.ok()) {
    const auto s = decode_software_info(sw.value());
    if (!s.ok()) return s.status();
    info.product = s.value().product;
    info.controller_version = s.value().controller_version;
    info.generation = info.product.empty() ? 2 : 3;
    return Status::success();
  }
  if (sw.status().code != StatusCode::timeout) return sw.status();
  if (Status s = c.reconnect(); !s.ok()) return s;
  const Result<std::string> v = ask(c, "get_arm_software_version", "arm_software_version");
  if (!v.ok()) {
    return Status::failure(v.status().code,
                           "neither get_arm_software_info nor get_arm_software_version was "
                           "answered (" +
                               v.status().describe() + ")");
  }
  info.generation = 2;
  return Status::success();
}

}  // namespace

namespace {

// An optional query: its reply text, or nullopt when the controller did not answer it (the
// link, closed by the timeout, re-dialed) — its name then added to `unanswered`. Another failure
// is the status.
Result<std::optional<std::string>> ask_optional(Client& c, const char* command,
                                                const char* reply_name,
                                                std::vector<std::string>& unanswered) {
  auto t = ask(c, command, reply_name);
  if (t.ok()) return std::optional<std::string>(std::move(t).value());
  if (t.status().code != StatusCode::timeout) return t.status();
  if (Status s = c.reconnect(); !s.ok()) return s;
  unanswered.emplace_back(command);
  return std::optional<std::string>();
}

// The joint limits and speeds (required) and accelerations (optional).
Status read_joint_limits(Client& c, ControllerInfo& info) {
  struct Query {
    const char* command;
    const char* state;
    const char* key;
    double unit;
    Joints* out;
  };
  const std::array<Query, 3> required{
      {{"get_joint_min_pos", "joint_min_pos", "min_pos", wire::kJointUnit, &info.lower},
       {"get_joint_max_pos", "joint_max_pos", "max_pos", wire::kJointUnit, &info.upper},
       {"get_joint_max_speed", "joint_max_speed", "joint_speed", wire::kJointSpeedUnit,
        &info.max_speed}}};
  for (const Query& q : required) {
    const auto t = ask(c, q.command, q.state);
    if (!t.ok()) return t.status();
    auto v = decode_joint_array(t.value(), q.state, q.key, q.unit);
    if (!v.ok()) return v.status();
    *q.out = v.value();
  }
  if (!(info.lower.array() < info.upper.array()).all() || !(info.max_speed.array() > 0).all()) {
    return Status::failure(StatusCode::protocol,
                           "the controller's joint limits are not usable (lower < upper and "
                           "speeds > 0 required)");
  }
  auto acc = ask_optional(c, "get_joint_max_acc", "joint_max_acc", info.unanswered);
  if (!acc.ok()) return acc.status();
  if (acc.value()) {
    auto v = decode_joint_array(*acc.value(), "joint_max_acc", "joint_acc", wire::kJointAccelUnit);
    if (!v.ok()) return v.status();
    info.max_accel = v.value();
  }
  return Status::success();
}

}  // namespace

Result<ControllerInfo> read_controller_info(Client& c) {
  ControllerInfo info;
  if (Status s = read_generation(c, info); !s.ok()) return s;
  c.set_generation(info.generation);
  if (info.generation == 3) {
    auto t = ask_optional(c, "get_realtime_push", "get_realtime_push", info.unanswered);
    if (!t.ok()) return t.status();
    if (t.value()) {
      auto p = decode_realtime_push_config(*t.value());
      if (!p.ok()) return p.status();
      info.push = p.value();
    }
  }
  {
    auto t = ask_optional(c, "get_current_work_frame", "current_work_frame", info.unanswered);
    if (!t.ok()) return t.status();
    if (t.value()) {
      auto w = decode_work_frame(*t.value());
      if (!w.ok()) return w.status();
      info.work_frame = w.value().first;
      info.base_T_work = w.value().second;
    }
  }
  {
    auto tool = c.get_current_tool_frame();
    if (!tool.ok()) return tool.status();
    info.tool = tool.value();
  }
  {
    auto t = ask_optional(c, "get_install_pose", "install_pose", info.unanswered);
    if (!t.ok()) return t.status();
    if (t.value()) {
      auto ip = decode_install_pose(*t.value());
      if (!ip.ok()) return ip.status();
      info.install_pose_deg = ip.value();
    }
  }
  if (Status s = read_joint_limits(c, info); !s.ok()) return s;
  return info;
}

Status set_realtime_push(Client& c, const RealtimePushConfig& p) {
  detail::require(p.cycle >= 1 && p.cycle <= 100 && p.port != 0,
                  "set_realtime_push: cycle must be 1..100 and the port > 0, got ", p.cycle, ", ",
                  p.port);
  json j{{"command", "set_realtime_push"},
         {"cycle", p.cycle},
         {"enable", p.enable},
         {"port", p.port},
         {"ip", p.ip},
         {"custom",
          {{"joint_speed", p.joint_speed},
           {"arm_current_status", p.arm_current_status},
           {"lift_state", p.lift_state},
           {"expand_state", p.expand_state},
           {"hand", p.hand_state},
           {"aloha_state", p.aloha_state}}}};
  if (p.force_coordinate >= 0) j["force_coordinate"] = p.force_coordinate;
  Result<Message> r = c.request(j.dump() + "\r\n", ReplyKey{false, "set_realtime_push"});
  if (!r.ok()) return r.status();
  const auto* a = std::get_if<Ack>(&r.value());
  if (a == nullptr || !a->accepted) {
    return Status::failure(StatusCode::controller, "set_realtime_push refused (to " + p.ip + ":" +
                                                       std::to_string(p.port) + ")");
  }
  return Status::success();
}

Status set_realtime_push(Client& c, const std::string& ip, std::uint16_t port, int cycle) {
  RealtimePushConfig p;
  p.ip = ip;
  p.port = port;
  p.cycle = cycle;
  p.enable = p.joint_speed = p.arm_current_status = true;
  return set_realtime_push(c, p);
}

LimitsCheck tighter_limits(const Joints& lo, const Joints& hi, const Joints& speed,
                           const ControllerInfo& info) {
  LimitsCheck c{
      lo.cwiseMax(info.lower), hi.cwiseMin(info.upper), speed.cwiseMin(info.max_speed), {}};
  constexpr double kDegPerRad = 180.0 / wire::kPi;
  const double pos_tol = wire::kJointUnit, speed_tol = wire::kJointSpeedUnit;
  for (int i = 0; i < 6; ++i) {
    if (std::abs(lo[i] - info.lower[i]) > pos_tol)
      c.differences.push_back(
          describe_joint("lower limit", i, lo[i], info.lower[i], kDegPerRad, "°"));
    if (std::abs(hi[i] - info.upper[i]) > pos_tol)
      c.differences.push_back(
          describe_joint("upper limit", i, hi[i], info.upper[i], kDegPerRad, "°"));
    if (std::abs(speed[i] - info.max_speed[i]) > speed_tol)
      c.differences.push_back(
          describe_joint("max speed", i, speed[i], info.max_speed[i], kDegPerRad, "°/s"));
  }
  return c;
}

}  // namespace scrubplan::robot
