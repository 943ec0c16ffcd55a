// rm65-sim — a loopback simulator of the RealMan RM-65 controller (JSON over TCP).
//
//   rm65-sim [--listen 127.0.0.1:8080] [--generation 2|3] [--log exec.csv]
//            [--command-log commands.csv] [--state-form err|codes|both] [--variant B|6F]
//            [--max-clients 8] [--drop-after N] [--stall-after N [--stall-ms MS]]
//            [--ack-delay-ms MS] [--malformed-reply-at K] [--error-at K [--error-code 0x1001]]
//            [--split-replies BYTES] [--hold-after-frame K --hold-ms MS] [--duration S]
// Prints "rm65-sim listening on HOST:PORT ..." once bound (port 0 = ephemeral), runs until
// SIGINT/SIGTERM (or --duration), then prints its counters. Model and faults: docs/PROTOCOL.md.
// Exit codes: 0 stopped (signal or --duration), 1 cannot listen, 2 a bad option (one line on
// stderr).
#include <arpa/inet.h>

#include <CLI/CLI.hpp>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <string>
#include <thread>

#include "scrubplan/robot/simulator.hpp"

namespace {
std::atomic<bool> g_stop{false};
void on_signal(int) {
  g_stop = true;
}

constexpr double kMaxMs = 3.6e6;       // an hour: the longest stall, ack delay or hold
constexpr double kMaxDuration = 1e6;   // s (11.6 days)
constexpr double kMaxHomeDeg = 360.0;  // |q| of --home (the joint limits are checked after)

std::string short_number(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%g", v);
  return b;
}

// A finite number in [lo, hi] (CLI::Range lets nan through and prints its bounds in full).
CLI::Validator number_in(double lo, double hi) {
  const std::string range = "[" + short_number(lo) + ", " + short_number(hi) + "]";
  return CLI::Validator(
      [lo, hi, range](std::string& text) -> std::string {
        errno = 0;
        char* end = nullptr;
        const double v = std::strtod(text.c_str(), &end);
        const bool parsed = !text.empty() && end != nullptr && *end == '\0' && errno == 0;
        if (parsed && std::isfinite(v) && v >= lo && v <= hi) return {};
        return "expected a number in " + range + ", got '" + text + "'";
      },
      "NUMBER in " + range);
}

// A whole number in [lo, hi].
CLI::Validator count_in(unsigned long long lo, unsigned long long hi) {
  const std::string range = "[" + std::to_string(lo) + ", " + std::to_string(hi) + "]";
  return CLI::Validator(
      [lo, hi, range](std::string& text) -> std::string {
        errno = 0;
        char* end = nullptr;
        const unsigned long long v = std::strtoull(text.c_str(), &end, 10);
        const bool parsed = !text.empty() && text[0] >= '0' && text[0] <= '9' && end != nullptr &&
                            *end == '\0' && errno == 0;
        if (parsed && v >= lo && v <= hi) return {};
        return "expected a whole number in " + range + ", got '" + text + "'";
      },
      "INT in " + range);
}

constexpr unsigned long long kMaxCount = 1000000000000ULL;  // 10^12 messages or bytes
// The command line: SimConfig's fields bound directly, the others converted by configure().
struct Cli {
  std::string listen = "127.0.0.1:8080", state_form = "both", variant = "B";
  std::string error_code = "0x1001", push_ip = scrubplan::robot::RealtimePushConfig{}.ip;
  std::vector<double> home_deg, install_deg, work_frame;
  double stall_ms = 0, ack_delay_ms = 0, hold_ms = 0, duration = 0, tick_ms = 2;
  bool no_push = false;
  scrubplan::robot::SimConfig cfg;
};

void add_options(CLI::App& app, Cli& c) {
  using namespace scrubplan::robot;
  app.add_option("--listen", c.listen, "HOST:PORT to c.listen on (port 0: ephemeral)")
      ->capture_default_str();
  app.add_option("--generation", c.cfg.generation,
                 "controller generation: 2 answers each pass-through frame, 3 does not")
      ->check(CLI::IsMember({2, 3}))
      ->capture_default_str();
  app.add_option("--log", c.cfg.exec_log_path,
                 "CSV of the executed motion: t (s), mode, q1..q6 (rad), flange x y z (m), "
                 "roll pitch yaw (rad)");
  app.add_option("--command-log", c.cfg.command_log_path,
                 "CSV of the received motion commands (seq, accepted, error code, target rad)");
  app.add_option("--state-form", c.state_form,
                 "error fields of current_arm_state: err ([..]), codes (arm_err/sys_err), both")
      ->check(CLI::IsMember({"err", "codes", "both"}))
      ->capture_default_str();
  app.add_option("--variant", c.variant, "arm: B (d6 144 mm) or 6F (172.5 mm)")
      ->check(CLI::IsMember({"B", "6F"}))
      ->capture_default_str();
  app.add_option("--home", c.home_deg, "initial joints: q1,..,q6 in degrees")
      ->expected(6)
      ->delimiter(',')
      ->check(number_in(-kMaxHomeDeg, kMaxHomeDeg));
  app.add_option("--tick-ms", c.tick_ms, "motion integration step (ms)")
      ->check(number_in(0.1, 50.0))
      ->capture_default_str();
  app.add_option("--max-clients", c.cfg.max_clients,
                 "connections served at once; one more is closed at once")
      ->check(count_in(1, 64))
      ->capture_default_str();
  const CLI::Validator message_no = count_in(0, kMaxCount);
  const CLI::Validator ms = number_in(0, kMaxMs);
  app.add_option("--drop-after", c.cfg.faults.drop_after,
                 "fault: close the link after handling message N")
      ->check(message_no);
  app.add_option("--stall-after", c.cfg.faults.stall_after,
                 "fault: stop reading and answering after message N")
      ->check(message_no);
  app.add_option("--stall-ms", c.stall_ms, "fault: stall length (0: until the link closes)")
      ->check(ms);
  app.add_option("--ack-delay-ms", c.ack_delay_ms, "fault: send every reply this late")->check(ms);
  app.add_option("--malformed-reply-at", c.cfg.faults.malformed_reply_at,
                 "fault: cut the reply to message K in half")
      ->check(message_no);
  app.add_option("--error-at", c.cfg.faults.error_at, "fault: message K raises --error-code")
      ->check(message_no);
  app.add_option("--error-code", c.error_code,
                 "the code raised by --error-at (decimal or 0x.., 1..0xFFFF)")
      ->capture_default_str();
  app.add_option("--split-replies", c.cfg.faults.split_replies,
                 "fault: write replies in chunks of this many bytes, 1 ms apart")
      ->check(message_no);
  app.add_option("--hold-after-frame", c.cfg.faults.hold_after_frame,
                 "fault: after the K-th pass-through frame the server's thread sleeps --hold-ms "
                 "(a vCPU not run); the controller goes on")
      ->check(message_no);
  app.add_option("--hold-ms", c.hold_ms, "fault: the hold's length (ms)")->check(ms);
  app.add_flag("--no-push", c.no_push,
               "start with the UDP realtime push off (a client may enable it: set_realtime_push)");
  app.add_option("--push-port", c.cfg.realtime_push.port, "UDP realtime push: target port")
      ->check(count_in(1, 65535))
      ->capture_default_str();
  app.add_option("--push-ip", c.push_ip,
                 "UDP realtime push: target address (a loopback address, or a client's own)")
      ->capture_default_str();
  app.add_option("--push-cycle", c.cfg.realtime_push.cycle,
                 "UDP realtime push: period in units of 5 ms (1..100)")
      ->check(count_in(1, 100))
      ->capture_default_str();
  app.add_option("--drop-on-command", c.cfg.faults.drop_on_command,
                 "fault: close the link after the first message with this command (e.g. movej)");
  app.add_option("--ignore-command", c.cfg.faults.ignore_command,
                 "fault: never answer this command (a controller that does not know it)");
  app.add_option("--push-stop-after", c.cfg.faults.push_stop_after,
                 "fault: no realtime-push datagram after the N-th")
      ->check(message_no);
  app.add_option("--push-truncate-at", c.cfg.faults.push_truncate_at,
                 "fault: realtime-push datagram K is sent cut in half")
      ->check(message_no);
  app.add_option("--work-frame", c.work_frame,
                 "the current work frame as x,y,z (m),roll,pitch,yaw (rad) in the base frame: "
                 "every pose on the wire is in it (named work1; default: the base, named Base)")
      ->expected(6)
      ->delimiter(',')
      ->check(number_in(-10, 10));
  app.add_option("--install-pose", c.install_deg, "installation angles x,y,z (whole degrees)")
      ->expected(3)
      ->delimiter(',')
      ->check(number_in(-360, 360));
  app.add_option("--product-version", c.cfg.info.product_version,
                 "the model named by get_arm_software_info (default RM65-BI / RM65-6FI)");
  app.add_option("--duration", c.duration, "exit after this many seconds (0: until a signal)")
      ->check(number_in(0, kMaxDuration));
  app.footer(
      "Exit codes: 0 stopped (a signal or --duration), 1 cannot listen on --listen, 2 a bad "
      "option (one line on stderr).");
}

// The options that need more than a range check, into c.cfg; false after one line on stderr.
bool configure(Cli& c) {
  using namespace scrubplan::robot;
  {
    errno = 0;
    char* end = nullptr;
    const long code = std::strtol(c.error_code.c_str(), &end, 0);
    if (c.error_code.empty() || *end != '\0' || errno != 0 || code < 1 || code > 0xFFFF) {
      std::cerr << "rm65-sim: --error-code: expected 1..0xFFFF (decimal or 0x..), got '"
                << c.error_code << "'\n";
      return false;
    }
    c.cfg.faults.error_code = static_cast<int>(code);
  }
  c.cfg.state_form = c.state_form == "err"     ? StateForm::err_array
                     : c.state_form == "codes" ? StateForm::codes
                                               : StateForm::both;
  c.cfg.arm = rm65_arm(c.variant == "B" ? Rm65Variant::b : Rm65Variant::six_f);
  c.cfg.tick_s = c.tick_ms / 1000.0;
  c.cfg.faults.stall_seconds = c.stall_ms / 1000.0;
  c.cfg.faults.hold_seconds = c.hold_ms / 1000.0;
  c.cfg.faults.ack_delay_seconds = c.ack_delay_ms / 1000.0;
  c.cfg.keep_logs_in_memory = false;
  c.cfg.realtime_push.enable = !c.no_push;
  {
    in_addr a{};
    if (::inet_pton(AF_INET, c.push_ip.c_str(), &a) != 1) {
      std::cerr << "rm65-sim: --push-ip: expected an IPv4 address, got '" << c.push_ip << "'\n";
      return false;
    }
    c.cfg.realtime_push.ip = c.push_ip;
  }
  if (c.work_frame.size() == 6) {
    scrubplan::XyzRpy<double> v;
    for (int i = 0; i < 6; ++i) v[i] = c.work_frame[static_cast<std::size_t>(i)];
    c.cfg.info.base_T_work = scrubplan::pose_from_xyz_rpy<double>(v);
    c.cfg.info.work_frame = "work1";
  }
  if (c.install_deg.size() == 3) {
    for (int i = 0; i < 3; ++i) {
      if (c.install_deg[std::size_t(i)] != std::floor(c.install_deg[std::size_t(i)])) {
        std::cerr << "rm65-sim: --install-pose: whole degrees expected\n";
        return false;
      }
      c.cfg.info.install_pose_deg[i] = c.install_deg[std::size_t(i)];
    }
  }
  if (c.home_deg.size() == 6) {
    for (int i = 0; i < 6; ++i) {
      c.cfg.initial_q[i] = c.home_deg[static_cast<std::size_t>(i)] * wire::kPi / 180.0;
    }
  }
  return true;
}

void print_counters(const scrubplan::robot::SimCounters& c) {
  const auto n = [](std::uint64_t v) { return static_cast<unsigned long long>(v); };
  std::printf(
      "rm65-sim: %llu messages, %llu framing errors, %llu malformed, %llu bad arguments, %llu "
      "unknown, %llu connections (%llu refused), %llu pushes, %llu pass-through frames (%llu "
      "read >= 1 ms after they arrived), %llu realtime-push datagrams\n",
      n(c.messages), n(c.framing_errors), n(c.malformed), n(c.bad_arguments), n(c.unknown),
      n(c.connections), n(c.refused), n(c.pushes), n(c.pass_through), n(c.late_reads),
      n(c.udp_pushes));
}

// Serves until a signal or --duration: exit code 0, or 1 when it cannot listen.
int serve(const Cli& c, const scrubplan::robot::Endpoint& ep) {
  using namespace scrubplan::robot;
  SimServer server(c.cfg);
  const Status st = server.start(ep.host, ep.port);
  if (!st.ok()) {
    std::cerr << "rm65-sim: " << st.describe() << "\n";
    return 1;
  }
  std::printf("rm65-sim listening on %s:%u (generation %d, %s)\n", ep.host.c_str(),
              static_cast<unsigned>(server.port()), c.cfg.generation, c.cfg.arm->name().c_str());
  std::fflush(stdout);
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  const auto t0 = std::chrono::steady_clock::now();
  while (!g_stop.load()) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    const double t = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (c.duration > 0 && t >= c.duration) break;
  }
  server.stop();
  print_counters(server.counters());
  return 0;
}
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"rm65-sim: a loopback simulator of the RM-65 controller (JSON over TCP)"};
  Cli c;
  add_options(app, c);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return app.exit(e);  // --help
    std::cerr << "rm65-sim: " << e.what() << "\n";
    return 2;
  }
  const auto ep = scrubplan::robot::parse_endpoint(c.listen);
  if (!ep) {
    std::cerr << "rm65-sim: --listen: expected HOST:PORT, got '" << c.listen << "'\n";
    return 2;
  }
  if (!configure(c)) return 2;
  try {
    return serve(c, *ep);
  } catch (const std::exception& e) {
    std::cerr << "rm65-sim: " << e.what() << "\n";
    return 2;
  }
}
