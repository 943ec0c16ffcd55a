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
}  // namespace

int main(int argc, char** argv) {
  using namespace scrubplan::robot;
  CLI::App app{"rm65-sim: a loopback simulator of the RM-65 controller (JSON over TCP)"};
  std::string listen = "127.0.0.1:8080";
  std::string state_form = "both";
  std::string variant = "B";
  std::string error_code = "0x1001";
  std::vector<double> home_deg, install_deg;
  double stall_ms = 0, ack_delay_ms = 0, hold_ms = 0, duration = 0, tick_ms = 2;
  SimConfig cfg;
  app.add_option("--listen", listen, "HOST:PORT to listen on (port 0: ephemeral)")
      ->capture_default_str();
  app.add_option("--generation", cfg.generation,
                 "controller generation: 2 answers each pass-through frame, 3 does not")
      ->check(CLI::IsMember({2, 3}))
      ->capture_default_str();
  app.add_option("--log", cfg.exec_log_path,
                 "CSV of the executed motion: t (s), mode, q1..q6 (rad), flange x y z (m), "
                 "roll pitch yaw (rad)");
  app.add_option("--command-log", cfg.command_log_path,
                 "CSV of the received motion commands (seq, accepted, error code, target rad)");
  app.add_option("--state-form", state_form,
                 "error fields of current_arm_state: err ([..]), codes (arm_err/sys_err), both")
      ->check(CLI::IsMember({"err", "codes", "both"}))
      ->capture_default_str();
  app.add_option("--variant", variant, "arm: B (d6 144 mm) or 6F (172.5 mm)")
      ->check(CLI::IsMember({"B", "6F"}))
      ->capture_default_str();
  app.add_option("--home", home_deg, "initial joints: q1,..,q6 in degrees")
      ->expected(6)
      ->delimiter(',')
      ->check(number_in(-kMaxHomeDeg, kMaxHomeDeg));
  app.add_option("--tick-ms", tick_ms, "motion integration step (ms)")
      ->check(number_in(0.1, 50.0))
      ->capture_default_str();
  app.add_option("--max-clients", cfg.max_clients,
                 "connections served at once; one more is closed at once")
      ->check(count_in(1, 64))
      ->capture_default_str();
  const CLI::Validator message_no = count_in(0, kMaxCount);
  const CLI::Validator ms = number_in(0, kMaxMs);
  app.add_option("--drop-after", cfg.faults.drop_after,
                 "fault: close the link after handling message N")
      ->check(message_no);
  app.add_option("--stall-after", cfg.faults.stall_after,
                 "fault: stop reading and answering after message N")
      ->check(message_no);
  app.add_option("--stall-ms", stall_ms, "fault: stall length (0: until the link closes)")
      ->check(ms);
  app.add_option("--ack-delay-ms", ack_delay_ms, "fault: send every reply this late")->check(ms);
  app.add_option("--malformed-reply-at", cfg.faults.malformed_reply_at,
                 "fault: cut the reply to message K in half")
      ->check(message_no);
  app.add_option("--error-at", cfg.faults.error_at, "fault: message K raises --error-code")
      ->check(message_no);
  app.add_option("--error-code", error_code,
                 "the code raised by --error-at (decimal or 0x.., 1..0xFFFF)")
      ->capture_default_str();
  app.add_option("--split-replies", cfg.faults.split_replies,
                 "fault: write replies in chunks of this many bytes, 1 ms apart")
      ->check(message_no);
  app.add_option("--hold-after-frame", cfg.faults.hold_after_frame,
                 "fault: after the K-th pass-through frame the server's thread sleeps --hold-ms "
                 "(a vCPU not run); the controller goes on")
      ->check(message_no);
  app.add_option("--hold-ms", hold_ms, "fault: the hold's length (ms)")->check(ms);
  bool no_push = false;
  std::string push_ip = cfg.realtime_push.ip;
  std::vector<double> work_frame;
  app.add_flag("--no-push", no_push,
               "start with the UDP realtime push off (a client may enable it: set_realtime_push)");
  app.add_option("--push-port", cfg.realtime_push.port, "UDP realtime push: target port")
      ->check(count_in(1, 65535))
      ->capture_default_str();
  app.add_option("--push-ip", push_ip,
                 "UDP realtime push: target address (a loopback address, or a client's own)")
      ->capture_default_str();
  app.add_option("--push-cycle", cfg.realtime_push.cycle,
                 "UDP realtime push: period in units of 5 ms (1..100)")
      ->check(count_in(1, 100))
      ->capture_default_str();
  app.add_option("--drop-on-command", cfg.faults.drop_on_command,
                 "fault: close the link after the first message with this command (e.g. movej)");
  app.add_option("--ignore-command", cfg.faults.ignore_command,
                 "fault: never answer this command (a controller that does not know it)");
  app.add_option("--push-stop-after", cfg.faults.push_stop_after,
                 "fault: no realtime-push datagram after the N-th")
      ->check(message_no);
  app.add_option("--push-truncate-at", cfg.faults.push_truncate_at,
                 "fault: realtime-push datagram K is sent cut in half")
      ->check(message_no);
  app.add_option("--work-frame", work_frame,
                 "the current work frame as x,y,z (m),roll,pitch,yaw (rad) in the base frame: "
                 "every pose on the wire is in it (named work1; default: the base, named Base)")
      ->expected(6)
      ->delimiter(',')
      ->check(number_in(-10, 10));
  app.add_option("--install-pose", install_deg, "installation angles x,y,z (whole degrees)")
      ->expected(3)
      ->delimiter(',')
      ->check(number_in(-360, 360));
  app.add_option("--product-version", cfg.info.product_version,
                 "the model named by get_arm_software_info (default RM65-BI / RM65-6FI)");
  app.add_option("--duration", duration, "exit after this many seconds (0: until a signal)")
      ->check(number_in(0, kMaxDuration));
  app.footer(
      "Exit codes: 0 stopped (a signal or --duration), 1 cannot listen on --listen, 2 a bad "
      "option (one line on stderr).");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return app.exit(e);  // --help
    std::cerr << "rm65-sim: " << e.what() << "\n";
    return 2;
  }

  const auto ep = parse_endpoint(listen);
  if (!ep) {
    std::cerr << "rm65-sim: --listen: expected HOST:PORT, got '" << listen << "'\n";
    return 2;
  }
  {
    errno = 0;
    char* end = nullptr;
    const long code = std::strtol(error_code.c_str(), &end, 0);
    if (error_code.empty() || *end != '\0' || errno != 0 || code < 1 || code > 0xFFFF) {
      std::cerr << "rm65-sim: --error-code: expected 1..0xFFFF (decimal or 0x..), got '"
                << error_code << "'\n";
      return 2;
    }
    cfg.faults.error_code = static_cast<int>(code);
  }
  cfg.state_form = state_form == "err"     ? StateForm::err_array
                   : state_form == "codes" ? StateForm::codes
                                           : StateForm::both;
  cfg.arm = rm65_arm(variant == "B" ? Rm65Variant::b : Rm65Variant::six_f);
  cfg.tick_s = tick_ms / 1000.0;
  cfg.faults.stall_seconds = stall_ms / 1000.0;
  cfg.faults.hold_seconds = hold_ms / 1000.0;
  cfg.faults.ack_delay_seconds = ack_delay_ms / 1000.0;
  cfg.keep_logs_in_memory = false;
  cfg.realtime_push.enable = !no_push;
  {
    in_addr a{};
    if (::inet_pton(AF_INET, push_ip.c_str(), &a) != 1) {
      std::cerr << "rm65-sim: --push-ip: expected an IPv4 address, got '" << push_ip << "'\n";
      return 2;
    }
    cfg.realtime_push.ip = push_ip;
  }
  if (work_frame.size() == 6) {
    scrubplan::XyzRpy<double> v;
    for (int i = 0; i < 6; ++i) v[i] = work_frame[static_cast<std::size_t>(i)];
    cfg.info.base_T_work = scrubplan::pose_from_xyz_rpy<double>(v);
    cfg.info.work_frame = "work1";
  }
  if (install_deg.size() == 3) {
    for (int i = 0; i < 3; ++i) {
      if (install_deg[std::size_t(i)] != std::floor(install_deg[std::size_t(i)])) {
        std::cerr << "rm65-sim: --install-pose: whole degrees expected\n";
        return 2;
      }
      cfg.info.install_pose_deg[i] = install_deg[std::size_t(i)];
    }
  }
  if (home_deg.size() == 6) {
    for (int i = 0; i < 6; ++i) {
      cfg.initial_q[i] = home_deg[static_cast<std::size_t>(i)] * wire::kPi / 180.0;
    }
  }
  try {
    SimServer server(cfg);
    const scrubplan::robot::Status st = server.start(ep->host, ep->port);
    if (!st.ok()) {
      std::cerr << "rm65-sim: " << st.describe() << "\n";
      return 1;
    }
    std::printf("rm65-sim listening on %s:%u (generation %d, %s)\n", ep->host.c_str(),
                static_cast<unsigned>(server.port()), cfg.generation, cfg.arm->name().c_str());
    std::fflush(stdout);
    std::signal(SIGINT, on_signal);
    std::signal(SIGTERM, on_signal);
    const auto t0 = std::chrono::steady_clock::now();
    while (!g_stop.load()) {
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
      if (duration > 0 &&
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() >=
              duration) {
        break;
      }
    }
    server.stop();
    const SimCounters c = server.counters();
    std::printf(
        "rm65-sim: %llu messages, %llu framing errors, %llu malformed, %llu bad arguments, %llu "
        "unknown, %llu connections (%llu refused), %llu pushes, %llu pass-through frames (%llu "
        "read >= 1 ms after they arrived), %llu realtime-push datagrams\n",
        static_cast<unsigned long long>(c.messages),
        static_cast<unsigned long long>(c.framing_errors),
        static_cast<unsigned long long>(c.malformed),
        static_cast<unsigned long long>(c.bad_arguments),
        static_cast<unsigned long long>(c.unknown), static_cast<unsigned long long>(c.connections),
        static_cast<unsigned long long>(c.refused), static_cast<unsigned long long>(c.pushes),
        static_cast<unsigned long long>(c.pass_through),
        static_cast<unsigned long long>(c.late_reads),
        static_cast<unsigned long long>(c.udp_pushes));
  } catch (const std::exception& e) {
    std::cerr << "rm65-sim: " << e.what() << "\n";
    return 2;
  }
  return 0;
}
