// The RM-65 controller model without sockets (see include/scrubplan/robot/simulator.hpp).
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <nlohmann/json.hpp>

#include "scrubplan/robot/simulator.hpp"
#include "sim_info.hpp"
#include "wire_json.hpp"

namespace scrubplan::robot {

using nlohmann::json;

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kLimitTol = 1e-9;  // rad: wire rounding of a limit value

// Path parameter s ∈ [0, 1] over time: from (s0, v0) at t0 either to s = 1 at rest (run) or to
// rest as fast as `a` allows (stop). Trapezoid: accelerate, cruise at vp, decelerate.
struct Profile {
  double t0 = 0, s0 = 0, v0 = 0, a_acc = 0, a_dec = 0, vp = 0, t1 = 0, t2 = 0, t3 = 0;
  double s_end = 1;
  bool stop = false;

  static Profile run(double t0, double s0, double v0, double vmax, double a) {
    Profile p;
    p.t0 = t0;
    p.s0 = s0;
    p.v0 = v0;
    p.a_acc = p.a_dec = a;
    const double d = 1.0 - s0;
    if (d <= 0 || !std::isfinite(vmax) || !std::isfinite(a)) return p;  // zero-length move
    if (v0 > 0 && v0 * v0 / (2 * a) >= d) {                             // must brake now
      p.vp = v0;
      p.a_dec = v0 * v0 / (2 * d);
      p.t3 = v0 / p.a_dec;
      return p;
    }
    p.vp = std::min(vmax, std::sqrt(a * d + v0 * v0 / 2));
    p.t1 = (p.vp - v0) / a;
    p.t3 = p.vp / a;
    const double ramps = (p.vp * p.vp - v0 * v0) / (2 * a) + p.vp * p.vp / (2 * a);
    p.t2 = std::max(0.0, d - ramps) / p.vp;
    return p;
  }
  static Profile halt(double t0, double s0, double v0, double a) {
    Profile p;
    p.t0 = t0;
    p.s0 = s0;
    p.v0 = v0;
    p.vp = v0;
    p.a_acc = p.a_dec = a;
    p.stop = true;
    p.t3 = v0 > 0 ? v0 / a : 0;
    p.s_end = std::min(1.0, s0 + v0 * p.t3 / 2);
    return p;
  }
  double end() const { return t0 + t1 + t2 + t3; }
  void eval(double t, double& s, double& v) const {
    const double tau = std::max(0.0, t - t0);
    if (tau < t1) {
      s = s0 + v0 * tau + a_acc * tau * tau / 2;
      v = v0 + a_acc * tau;
    } else if (tau < t1 + t2) {
      s = s0 + v0 * t1 + a_acc * t1 * t1 / 2 + vp * (tau - t1);
      v = vp;
    } else if (tau < t1 + t2 + t3) {
      const double u = tau - t1 - t2;
      s = s0 + v0 * t1 + a_acc * t1 * t1 / 2 + vp * t2 + vp * u - a_dec * u * u / 2;
      v = vp - a_dec * u;
    } else {
      s = s_end;
      v = 0;
      return;
    }
    s = std::min(s, s_end);
  }
};

struct Move {
  std::string command;
  std::vector<Joints> path;  // joint samples, uniform in s
  double v_s = kInf, a_s = kInf;
  Profile prof;
  bool started = false;
  bool paused = false;   // a stop profile that holds (set_arm_pause)
  bool discard = false;  // a stop profile that ends the trajectory (set_arm_slow_stop)

  Joints at(double s) const {
    if (path.size() == 1) return path.front();
    const double x = std::clamp(s, 0.0, 1.0) * static_cast<double>(path.size() - 1);
    const auto i = std::min(static_cast<std::size_t>(x), path.size() - 2);
    const double f = x - static_cast<double>(i);
    return path[i] + f * (path[i + 1] - path[i]);
  }
};

std::string fmt_row(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.9g", v);
  return buf;
}

}  // namespace

struct SimCore::Impl {
  SimConfig cfg;
  Joints lower, upper, vmax;
  Joints q;
  double t_now = 0;
  std::deque<Move> queue;
  bool discard_after_arrival = false;  // slow stop during the final braking of a move
  // Pass-through.
  bool canfd = false;
  bool follow = true;
  Joints canfd_target;
  // High follow: the straight line in joint space from canfd_from (the joints at canfd_t0, when
  // the frame came) to canfd_target, covered in canfd_interval; q_t is the time of q.
  Joints canfd_from = Joints::Zero();
  double canfd_t0 = 0, canfd_interval = 0.01, q_t = 0;
  Joints qd = Joints::Zero();        // rad/s over the last tick (the push's joint_speed)
  std::string motion_mode = "idle";  // the last tick's mode (ExecRecord::mode)
  double last_frame_t = -kInf;
  // The last intervals between pass-through frames (a ring): their median is the stream's
  // nominal period, the longest a high-follow setpoint is paced over.
  std::array<double, 8> frame_intervals{};
  std::size_t n_intervals = 0;
  // Errors and tools.
  int arm_err = 0;
  int latched = 0;  // an injected fault: motion refused with it until clear_system_err
  int sys_err = 0;
  std::map<std::string, Pose3d> tools{{"Arm_Tip", Pose3d::Identity()}};
  std::string tool = "Arm_Tip";
  // Logs.
  std::vector<ExecRecord> exec;
  std::vector<CommandRecord> cmds;
  std::ofstream exec_csv, cmd_csv;
  std::string last_mode = "idle";
  Joints last_logged;
  SimCounters counters;
  RealtimePush push;           // set_realtime_push (SimServer sends it)
  std::string canfd_command;   // movej_canfd or movep_canfd: the pass-through in progress
  std::string peer_ip;         // the sender of the message being handled
  std::vector<SimOutput> out;  // replies and pushes of the current call
  std::string last_command;    // the command name of the message handled last ("" if none)

  explicit Impl(SimConfig c) : cfg(std::move(c)), push(cfg.realtime_push) {
    detail::require(cfg.arm != nullptr, "SimCore: config.arm is required");
    detail::require(cfg.generation == 2 || cfg.generation == 3,
                    "SimCore: generation must be 2 or 3, got ", cfg.generation);
    detail::require(cfg.tick_s > 0 && cfg.accel_per_speed > 0 && cfg.line_speed > 0 &&
                        cfg.line_accel > 0 && cfg.angular_speed > 0 && cfg.angular_accel > 0 &&
                        cfg.low_follow_time_constant_s > 0 && cfg.max_frame_interval_s > 0,
                    "SimCore: rates and time constants must be > 0");
    lower = cfg.arm->lower();
    upper = cfg.arm->upper();
    vmax = cfg.arm->max_speed();
    detail::require(within(cfg.initial_q),
                    "SimCore: initial_q outside the joint limits: ", cfg.initial_q.transpose());
    q = cfg.initial_q;
    canfd_target = q;
    last_logged = q;
    if (!cfg.exec_log_path.empty()) {
      exec_csv.open(cfg.exec_log_path);
      detail::require(exec_csv.good(), "SimCore: cannot open ", cfg.exec_log_path);
      exec_csv << "t,mode,q1,q2,q3,q4,q5,q6,x,y,z,roll,pitch,yaw\n";
    }
    if (!cfg.command_log_path.empty()) {
      cmd_csv.open(cfg.command_log_path);
      detail::require(cmd_csv.good(), "SimCore: cannot open ", cfg.command_log_path);
      cmd_csv << "t,seq,command,accepted,error_code,q1,q2,q3,q4,q5,q6\n";
    }
  }

  bool within(const Joints& j) const {
    return j.allFinite() &&
           ((j.array() >= lower.array() - kLimitTol) && (j.array() <= upper.array() + kLimitTol))
               .all();
  }
  std::size_t queue_depth() const { return cfg.generation == 2 ? 10 : 300; }
  const Pose3d& flange_T_tool() const { return tools.at(tool); }

  // ---- logging ----
  // An executed record at t when the joints or the mode changed since the last one.
  void log_if_changed(double t, const std::string& mode) {
    if ((q - last_logged).cwiseAbs().maxCoeff() > 0 || mode != last_mode) log_exec(t, mode);
    last_logged = q;
    last_mode = mode;
  }

  void log_exec(double t, const std::string& mode) {
    const Pose3d T = cfg.arm->forward(q);
    if (exec_csv.is_open()) {
      const XyzRpy<double> v = pose_to_xyz_rpy<double>(T);
      exec_csv << fmt_row(t) << ',' << mode;
      for (int i = 0; i < 6; ++i) exec_csv << ',' << fmt_row(q[i]);
      for (int i = 0; i < 6; ++i) exec_csv << ',' << fmt_row(v[i]);
      exec_csv << '\n';
    }
    if (cfg.keep_logs_in_memory && exec.size() < cfg.max_log_records) {
      exec.push_back({t, mode, q, T});
    }
  }
  void log_command(double t, std::uint64_t seq, const std::string& name, bool accepted, int code,
                   const Joints& target) {
    if (cmd_csv.is_open()) {
      cmd_csv << fmt_row(t) << ',' << seq << ',' << name << ',' << (accepted ? 1 : 0) << ','
              << code;
      for (int i = 0; i < 6; ++i) cmd_csv << ',' << fmt_row(target[i]);
      cmd_csv << '\n';
    }
    if (cfg.keep_logs_in_memory && cmds.size() < cfg.max_log_records) {
      cmds.push_back({t, seq, name, accepted, code, target});
    }
  }

  // ---- replies ----
  void reply(const json& j) { out.push_back({j.dump(), false}); }
  void ack(const std::string& command, const char* key, bool value) {
    reply(json{{"command", command}, {key, value}});
  }
  void push_trajectory(bool arrived) {
    ++counters.pushes;
    out.push_back({json{{"state", "current_trajectory_state"},
                        {"trajectory_state", arrived},
                        {"device", 0},
                        {"trajectory_connect", 0}}
                       .dump(),
                   true});
  }
  json err_fields(json j) const {
    siminfo::put_errors(j, cfg, arm_err, sys_err);
    return j;
  }
  // Poses on the wire are work_T_tool (the current work frame, SimControllerInfo).
  wire::WirePose tool_pose_wire() const {
    return wire::pose_to_wire(cfg.info.base_T_work.inverse() * cfg.arm->forward(q) *
                              flange_T_tool());
  }

  // ---- motion ----
  Joints plan_start() const { return queue.empty() ? q : queue.back().path.back(); }

  void halt_planned(bool push_false) {
    if (!queue.empty() && push_false) push_trajectory(false);
    queue.clear();
    discard_after_arrival = false;
  }

  void start_front(double t0) {
    Move& m = queue.front();
    m.prof = Profile::run(t0, 0.0, 0.0, m.v_s, m.a_s);
    m.started = true;
  }

  void step(double t) {
    const double dt = cfg.tick_s;
    const Joints q_before = q;
    const double t_before = q_t;
    std::string mode = "idle";
    if (canfd) {
      mode = "canfd";
      if (follow) {
        follow_to(t);
      } else {
        for (int i = 0; i < 6; ++i) {
          const double err = canfd_target[i] - q[i];
          const double d = err * (1.0 - std::exp(-dt / cfg.low_follow_time_constant_s));
          const double cap = vmax[i] * dt;
          if (std::abs(err) <= 1e-12 || (std::abs(d - err) == 0 && std::abs(err) <= cap)) {
            q[i] = canfd_target[i];  // arrived (exactly, not q + (target − q))
          } else {
            q[i] += std::clamp(d, -cap, cap);
          }
        }
      }
    } else if (!queue.empty()) {
      Move& m = queue.front();
      mode = m.command;
      if (!m.started) start_front(t - dt);
      double s = 0, v = 0;
      m.prof.eval(t, s, v);
      q = m.at(s);
      if (t >= m.prof.end() - 1e-12 && !m.paused) {
        const bool arrived = !m.prof.stop;
        const double t_end = m.prof.end();
        queue.pop_front();
        push_trajectory(arrived);
        if (!arrived || discard_after_arrival) {
          halt_planned(false);
        } else if (!queue.empty()) {
          start_front(t_end);
        }
      }
    }
    qd = t > t_before ? Joints((q - q_before) / (t - t_before)) : Joints::Zero();
    q_t = t;
    motion_mode = mode;
    log_if_changed(t, mode);
  }

  void advance(double t) {
    while (t_now + cfg.tick_s <= t + 1e-12) {
      t_now += cfg.tick_s;
      step(t_now);
    }
  }

  // Slows the running planned move to rest along its path; `hold` keeps it (pause).
  void brake(bool hold) {
    if (queue.empty() || !queue.front().started) {
      if (!hold) halt_planned(!queue.empty());
      return;
    }
    Move& m = queue.front();
    double s = 0, v = 0;
    m.prof.eval(t_now, s, v);
    if (m.prof.stop) {  // already braking
      if (!hold) {
        m.paused = false;
        m.discard = true;
      }
      return;
    }
    if (v * v / (2 * m.a_s) >= 1.0 - s) {  // already in the final braking: let it arrive
      if (!hold) discard_after_arrival = true;
      return;
    }
    m.prof = Profile::halt(t_now, s, v, m.a_s);
    m.paused = hold;
    m.discard = !hold;
  }

  // ---- command handlers ----
  std::optional<Joints> parse_joints(const json& j, const char* key) {
    try {
      return wire::joints_from_wire(wirejson::get_int_array<6>(j, key));
    } catch (const wirejson::Fail&) {
      ++counters.bad_arguments;
      return std::nullopt;
    }
  }
  std::optional<Pose3d> parse_pose(const json& j, const char* key) {
    try {
      if (const json* pq = wirejson::member(j, "pose_quat"); pq != nullptr && key[0] == 'p') {
        const auto w = wirejson::get_int_array<7>(j, "pose_quat");
        Eigen::Quaterniond qu(
            wire::from_wire(w[3], wire::kQuatUnit), wire::from_wire(w[4], wire::kQuatUnit),
            wire::from_wire(w[5], wire::kQuatUnit), wire::from_wire(w[6], wire::kQuatUnit));
        if (qu.norm() < 0.5) throw wirejson::Fail{"quaternion far from unit"};
        qu.normalize();
        Pose3d T = Pose3d::Identity();
        T.linear() = qu.toRotationMatrix();
        T.translation() << wire::from_wire(w[0], wire::kPositionUnit),
            wire::from_wire(w[1], wire::kPositionUnit), wire::from_wire(w[2], wire::kPositionUnit);
        return T;
      }
      return wire::pose_from_wire(wirejson::get_int_array<6>(j, key));
    } catch (const wirejson::Fail&) {
      ++counters.bad_arguments;
      return std::nullopt;
    }
  }
  // A motion target ("pose" or "pose_quat", in the work frame) as base_T_tool.
  std::optional<Pose3d> parse_target_pose(const json& j) {
    const auto work_T_tool = parse_pose(j, "pose");
    if (!work_T_tool) return std::nullopt;
    return Pose3d(cfg.info.base_T_work * *work_T_tool);
  }
  std::optional<int> parse_v(const json& j) {
    try {
      const auto v = wirejson::get_int(j, "v", 1, 100);
      (void)wirejson::get_int(j, "r", 0, 100, 0);
      (void)wirejson::get_int(j, "trajectory_connect", 0, 1, 0);
      return static_cast<int>(v);
    } catch (const wirejson::Fail&) {
      ++counters.bad_arguments;
      return std::nullopt;
    }
  }

  void refuse_move(const std::string& name, double t, std::uint64_t seq, int code,
                   const Joints& target) {
    if (code != 0) arm_err = code;
    ack(name, "receive_state", false);
    log_command(t, seq, name, false, code, target);
  }

  void accept_move(Move m, double t, std::uint64_t seq) {
    arm_err = 0;  // a new motion command clears the errors (FACTS.md §3.5)
    sys_err = 0;
    canfd = false;
    log_command(t, seq, m.command, true, 0, m.path.back());
    ack(m.command, "receive_state", true);
    queue.push_back(std::move(m));
    if (queue.size() == 1) start_front(t_now);
  }

  void on_movej(const json& j, double t, std::uint64_t seq) {
    const auto target = parse_joints(j, "joint");
    const auto v = parse_v(j);
    if (!target || !v) return refuse_move("movej", t, seq, 0, Joints::Zero());
    if (!within(*target)) return refuse_move("movej", t, seq, 0x1002, *target);
    if (queue.size() >= queue_depth()) return refuse_move("movej", t, seq, 0, *target);
    Move m;
    m.command = "movej";
    const Joints start = canfd ? q : plan_start();
    m.path = {start, *target};
    const double pct = *v / 100.0;
    for (int i = 0; i < 6; ++i) {
      const double d = std::abs((*target)[i] - start[i]);
      if (d > 0) m.v_s = std::min(m.v_s, pct * vmax[i] / d);
    }
    m.a_s = cfg.accel_per_speed * m.v_s;
    accept_move(std::move(m), t, seq);
  }

  void on_movel(const json& j, double t, std::uint64_t seq) {
    const auto pose = parse_target_pose(j);
    const auto v = parse_v(j);
    if (!pose || !v) return refuse_move("movel", t, seq, 0, Joints::Zero());
    if (queue.size() >= queue_depth()) return refuse_move("movel", t, seq, 0, Joints::Zero());
    const Joints start = canfd ? q : plan_start();
    const Pose3d tool_T_flange = flange_T_tool().inverse();
    const Pose3d start_flange = cfg.arm->forward(start);
    const Pose3d start_tool = start_flange * flange_T_tool();
    const Eigen::Vector3d p0 = start_tool.translation(), p1 = pose->translation();
    const Eigen::Quaterniond r0(start_tool.linear()), r1(pose->linear());
    const double L = (p1 - p0).norm();
    const double theta = r0.angularDistance(r1);
    const auto n = static_cast<std::size_t>(
        std::clamp(std::ceil(std::max(L / 0.0005, theta / 0.002)), 1.0, 4000.0));
    Move m;
    m.command = "movel";
    m.path.reserve(n + 1);
    m.path.push_back(start);
    for (std::size_t k = 1; k <= n; ++k) {
      const double s = static_cast<double>(k) / static_cast<double>(n);
      Pose3d T = Pose3d::Identity();
      T.linear() = r0.slerp(s, r1).toRotationMatrix();
      T.translation() = p0 + s * (p1 - p0);
      const IkOutcome ik = cfg.arm->inverse(T * tool_T_flange, m.path.back());
      if (!ik.q) return refuse_move("movel", t, seq, ik.error_code, Joints::Zero());
      // A branch flip or a pass near a singularity shows as a jump between close samples.
      if ((*ik.q - m.path.back()).cwiseAbs().maxCoeff() > 0.1 || !within(*ik.q)) {
        return refuse_move("movel", t, seq, 0x1003, *ik.q);
      }
      m.path.push_back(*ik.q);
    }
    const double pct = *v / 100.0;
    m.v_s = std::min(L > 0 ? pct * cfg.line_speed / L : kInf,
                     theta > 0 ? pct * cfg.angular_speed / theta : kInf);
    m.a_s = std::min(L > 0 ? pct * cfg.line_accel / L : kInf,
                     theta > 0 ? pct * cfg.angular_accel / theta : kInf);
    // Never faster than the joints allow.
    for (std::size_t k = 0; k + 1 < m.path.size(); ++k) {
      const Joints dq_ds = (m.path[k + 1] - m.path[k]) * static_cast<double>(n);
      for (int i = 0; i < 6; ++i) {
        if (std::abs(dq_ds[i]) > 0) m.v_s = std::min(m.v_s, vmax[i] / std::abs(dq_ds[i]));
      }
    }
    accept_move(std::move(m), t, seq);
  }

  // The lower median of the recorded frame intervals (n_intervals ≥ 1).
  double nominal_frame_interval() const {
    const std::size_t n = std::min(n_intervals, frame_intervals.size());
    auto v = frame_intervals;
    const auto mid = v.begin() + (n - 1) / 2;
    std::nth_element(v.begin(), mid, v.begin() + n);
    return *mid;
  }

  // High follow at time t (a tick, or a frame's arrival between ticks): the point of the current
  // line at t, approached at most at the joint speed limits over the time since q_t. Sampled at
  // the frame's own time, not at the tick before it: a frame that arrives a little early (send
  // jitter) leaves the previous step short by that little, not by the tick's share of it.
  void follow_to(double t) {
    const double s = std::clamp((t - canfd_t0) / canfd_interval, 0.0, 1.0);
    const double dt = std::max(t - q_t, 0.0);
    for (int i = 0; i < 6; ++i) {
      const double want =
          s >= 1.0 ? canfd_target[i] : canfd_from[i] + s * (canfd_target[i] - canfd_from[i]);
      const double err = want - q[i];
      const double cap = vmax[i] * dt;
      q[i] = std::abs(err) <= cap ? want : q[i] + std::copysign(cap, err);
    }
    q_t = std::max(q_t, t);
  }

  // High follow reaches a setpoint in the interval since the previous frame, but never slower
  // than the stream's nominal period: a frame that comes late (the client's send was held back)
  // is reached one period after it arrives, not spread over the whole gap — which would leave the
  // arm short of it when the next frame, a period later, takes over, and cut the corner there.
  void set_canfd_target(const Joints& target, bool follow_flag, double t) {
    // Where the previous line had got to when this frame came (logged: a setpoint is often
    // reached at that instant, between two ticks).
    if (canfd && follow) {
      follow_to(t);
      log_if_changed(t, "canfd");
    }
    if (!canfd) {
      halt_planned(true);
      canfd = true;
      last_frame_t = -kInf;
      n_intervals = 0;
    }
    follow = follow_flag;
    canfd_target = target;
    double interval = std::min(0.01, cfg.max_frame_interval_s);
    if (std::isfinite(last_frame_t)) {
      const double since = std::max(t - last_frame_t, 0.0);
      frame_intervals[n_intervals++ % frame_intervals.size()] = since;
      interval = std::clamp(std::min(since, nominal_frame_interval()), cfg.tick_s,
                            cfg.max_frame_interval_s);
    }
    canfd_from = q;
    canfd_t0 = t;
    canfd_interval = interval;
    last_frame_t = t;
  }

  void on_canfd(const json& j, const std::string& name, double t, std::uint64_t seq, int injected) {
    bool follow_flag = false;
    try {
      follow_flag = wirejson::get_bool(j, "follow", false);
    } catch (const wirejson::Fail&) {
      ++counters.bad_arguments;
      return;
    }
    std::optional<Joints> target;
    int code = injected != 0 ? injected : latched;
    if (name == "movej_canfd") {
      target = parse_joints(j, "joint");
      if (!target) return;
      if (code == 0 && !within(*target)) code = 0x1002;
    } else {
      const auto pose = parse_target_pose(j);
      if (!pose) return;
      const IkOutcome ik =
          cfg.arm->inverse(*pose * flange_T_tool().inverse(), canfd ? canfd_target : q);
      target = ik.q;
      if (code == 0) code = ik.error_code;
      if (!target) target = Joints::Zero();
    }
    if (code == 0) {
      arm_err = 0;
      sys_err = 0;
      canfd_command = name;
      set_canfd_target(*target, follow_flag, t);
      ++counters.pass_through;
    } else {
      arm_err = code;
    }
    log_command(t, seq, name, code == 0, code, *target);
    if (cfg.generation == 2) {
      if (name == "movej_canfd") {
        reply(json{
            {"state", "joint_state"}, {"joint", wire::joints_to_wire(q)}, {"arm_err", arm_err}});
      } else {
        reply(json{{"state", "pose_state"},
                   {"pose", tool_pose_wire()},
                   {"joint", wire::joints_to_wire(q)},
                   {"arm_err", arm_err}});
      }
    }
  }

  void on_tool(const json& j, const std::string& name) {
    const json* tn = wirejson::member(j, "tool_name");
    const bool name_ok = tn != nullptr && tn->is_string() &&
                         !tn->get_ref<const std::string&>().empty() &&
                         tn->get_ref<const std::string&>().size() <= 10;
    const std::string tname = name_ok ? tn->get<std::string>() : std::string();
    if (name == "set_manual_tool_frame") {
      const auto pose = name_ok ? parse_pose(j, "tool_pose") : std::nullopt;
      bool ok = pose.has_value();
      try {
        if (ok) (void)wirejson::get_int(j, "payload", 0, 5000, 0);
      } catch (const wirejson::Fail&) {
        ok = false;
      }
      ok = ok && (tools.count(tname) != 0 || tools.size() < 10);
      if (ok) tools[tname] = *pose;
      return ack(name, "manual_tool_frame", ok);
    }
    if (name == "set_change_tool_frame") {
      const bool ok = name_ok && tools.count(tname) != 0;
      if (ok) {
        tool = tname;
      } else {
        arm_err = 0x100F;
      }
      return ack(name, "change_tool_frame", ok);
    }
    if (name == "set_delete_tool_frame") {
      const bool ok = name_ok && tools.count(tname) != 0 && tname != tool;
      if (ok) tools.erase(tname);
      return ack(name, "delete_tool_frame", ok);
    }
    // get_current_tool_frame
    reply(json{{"state", "current_tool_frame"},
               {"tool_name", tool},
               {"pose", wire::pose_to_wire(flange_T_tool())},
               {"payload", 0},
               {"position", std::array<int, 3>{0, 0, 0}}});
  }

  // ---- the controller's self-description, state and realtime push (sim_info.hpp) ----
  siminfo::ArmSnapshot snapshot() const {
    siminfo::ArmSnapshot s;
    s.q = q;
    s.qd = qd;
    s.work_T_tool = tool_pose_wire();
    s.arm_err = arm_err;
    s.sys_err = sys_err;
    s.status = arm_status();
    return s;
  }

  // The realtime push's arm_current_status (udpConfig.md's values).
  std::string arm_status() const {
    if (canfd) {
      if ((canfd_target - q).cwiseAbs().maxCoeff() <= 1e-12 && qd.isZero()) return "idle";
      return canfd_command == "movep_canfd" ? "move_through_pose" : "move_through_joint";
    }
    if (queue.empty() || !queue.front().started) return "idle";
    const Move& m = queue.front();
    if (m.paused) return "pause";
    if (m.prof.stop || m.discard) return "slow_stop";
    return m.command == "movel" ? "move_L" : "move_J";
  }

  // get_arm_current_trajectory: the planned move running now (none / movej / movel) with the
  // current joints (none, movej; 0.001°) or tool pose (movel; µm, mrad).
  json current_trajectory() const {
    const bool planned = !queue.empty() && queue.front().started;
    const std::string type = planned ? queue.front().command : "none";
    json j{{"state", "arm_current_trajectory"}, {"type", type}};
    if (type == "movel") {
      j["data"] = tool_pose_wire();
    } else {
      j["data"] = wire::joints_to_wire(q);
    }
    return j;
  }

  // The queries and settings of sim_info.hpp and the state queries beside them; false when
  // `name` is none of them (or this generation does not answer it).
  bool on_controller_query(const json& j, const std::string& name) {
    if (name == "set_realtime_push") {
      if (cfg.generation != 3) return false;
      std::string why;
      const auto p = siminfo::parse_realtime_push(j, push, peer_ip, why);
      if (p) {
        push = *p;
      } else {
        ++counters.bad_arguments;
      }
      reply(json{{"command", name}, {"state", p.has_value()}});
      return true;
    }
    if (name == "set_install_pose") {
      bool ok = true;
      try {
        const auto w = wirejson::get_int_array<3>(j, "pose");  // whole degrees
        for (const auto v : w) ok = ok && std::abs(v) <= 360;
        for (int i = 0; ok && i < 3; ++i) cfg.info.install_pose_deg[i] = double(w[std::size_t(i)]);
      } catch (const wirejson::Fail&) {
        ok = false;
      }
      if (!ok) ++counters.bad_arguments;
      reply(json{{"command", name}, {"set_state", ok}});
      return true;
    }
    if (name == "get_arm_current_trajectory") {
      reply(current_trajectory());
      return true;
    }
    if (name == "get_arm_all_state") {
      reply(siminfo::all_state(cfg, snapshot()));
      return true;
    }
    if (auto r = siminfo::answer_query(name, cfg, push)) {
      reply(*r);
      return true;
    }
    return false;
  }

  void handle(std::string_view text, double t, std::uint64_t seq, int injected) {
    advance(t);
    ++counters.messages;
    last_command.clear();
    const json j = json::parse(text.begin(), text.end(), nullptr, false);
    const json* c = j.is_object() ? wirejson::member(j, "command") : nullptr;
    if (c == nullptr || !c->is_string()) {
      ++counters.malformed;
      return;
    }
    const std::string name = c->get<std::string>();
    last_command = name;
    const bool motion = name == "movej" || name == "movel";
    if (injected != 0) {  // the controller raises the error; motion stops
      arm_err = latched = injected;
      canfd_target = q;
      canfd = false;
      halt_planned(true);
      if (motion) return refuse_move(name, t, seq, injected, Joints::Zero());
    } else if (latched != 0 && motion) {
      return refuse_move(name, t, seq, latched, Joints::Zero());
    }
    if (name == "get_current_arm_state") {
      reply(json{{"state", "current_arm_state"},
                 {"arm_state", err_fields(json{{"joint", wire::joints_to_wire(q)},
                                               {"pose", tool_pose_wire()}})}});
    } else if (name == "get_joint_degree") {
      reply(json{{"state", "joint_degree"}, {"joint", wire::joints_to_wire(q)}});
    } else if (name == "movej") {
      on_movej(j, t, seq);
    } else if (name == "movel") {
      on_movel(j, t, seq);
    } else if (name == "movej_canfd" || name == "movep_canfd") {
      on_canfd(j, name, t, seq, injected);
    } else if (name == "set_arm_stop") {
      halt_planned(true);
      canfd = false;
      canfd_target = q;
      ack(name, "arm_stop", true);
    } else if (name == "set_arm_slow_stop" || name == "set_arm_pause") {
      const bool hold = name == "set_arm_pause";
      if (!canfd) brake(hold);  // pass-through: finish the step to the last setpoint, then hold
      ack(name, hold ? "arm_pause" : "arm_slow_stop", true);
    } else if (name == "set_arm_continue") {
      if (!queue.empty() && queue.front().paused) {
        Move& m = queue.front();
        double s = 0, v = 0;
        m.prof.eval(t_now, s, v);
        m.prof = Profile::run(t_now, s, v, m.v_s, m.a_s);
        m.paused = false;
      }
      ack(name, "arm_continue", true);
    } else if (name == "clear_system_err") {
      arm_err = sys_err = latched = 0;
      ack(name, "clear_state", true);
    } else if (name == "set_manual_tool_frame" || name == "set_change_tool_frame" ||
               name == "set_delete_tool_frame" || name == "get_current_tool_frame") {
      on_tool(j, name);
    } else if (!on_controller_query(j, name)) {
      ++counters.unknown;  // undocumented: a real controller's answer is unknown (FACTS §6.2)
    }
  }
};

SimCore::SimCore(SimConfig config) : impl_(std::make_unique<Impl>(std::move(config))) {}
SimCore::~SimCore() = default;

namespace {
std::vector<std::string> texts(std::vector<SimOutput> out) {
  std::vector<std::string> v;
  v.reserve(out.size());
  for (SimOutput& o : out) v.push_back(std::move(o.text));
  return v;
}
}  // namespace

std::vector<std::string> SimCore::handle(std::string_view message, double t, std::uint64_t seq,
                                         int injected_error) {
  return texts(handle_tagged(message, t, seq, injected_error));
}

std::vector<SimOutput> SimCore::handle_tagged(std::string_view message, double t, std::uint64_t seq,
                                              int injected_error, std::string* command,
                                              std::string_view peer_ip) {
  impl_->out.clear();
  impl_->peer_ip = std::string(peer_ip);
  impl_->handle(message, t, seq, injected_error);
  if (command != nullptr) *command = impl_->last_command;
  return std::move(impl_->out);
}

std::vector<std::string> SimCore::advance(double t) {
  impl_->out.clear();
  impl_->advance(t);
  return texts(std::move(impl_->out));
}

Joints SimCore::joints() const {
  return impl_->q;
}
Joints SimCore::joint_speeds() const {
  return impl_->qd;
}
const RealtimePush& SimCore::realtime_push() const {
  return impl_->push;
}
std::string SimCore::realtime_datagram() const {
  return siminfo::realtime_datagram(impl_->cfg, impl_->push, impl_->snapshot()).dump();
}
Pose3d SimCore::base_T_flange() const {
  return impl_->cfg.arm->forward(impl_->q);
}
int SimCore::arm_error() const {
  return impl_->arm_err;
}
bool SimCore::moving() const {
  return !impl_->queue.empty() ||
         (impl_->canfd && (impl_->canfd_target - impl_->q).cwiseAbs().maxCoeff() > 1e-12);
}
std::size_t SimCore::queued() const {
  return impl_->queue.size();
}
double SimCore::now() const {
  return impl_->t_now;
}
const SimCounters& SimCore::counters() const {
  return impl_->counters;
}
SimCounters& SimCore::counters() {
  return impl_->counters;
}
const std::vector<ExecRecord>& SimCore::executed() const {
  return impl_->exec;
}
const std::vector<CommandRecord>& SimCore::commands() const {
  return impl_->cmds;
}
const SimConfig& SimCore::config() const {
  return impl_->cfg;
}
void SimCore::flush_logs() {
  if (impl_->exec_csv.is_open()) impl_->exec_csv.flush();
  if (impl_->cmd_csv.is_open()) impl_->cmd_csv.flush();
}

}  // namespace scrubplan::robot
