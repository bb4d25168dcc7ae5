// magcal live PORT: read a device's serial output, watch the coverage fill in, save the
// calibration, and write it back to the device (docs/live.md).
#include <libserialport.h>
#include <poll.h>
#include <unistd.h>

#include <fmt/format.h>

#include <chrono>
#include <csignal>
#include <cstdio>
#include <memory>
#include <optional>
#include <string>

#include "commands.hpp"
#include "fit_flags.hpp"
#include "input_hints.hpp"
#include "live_device.hpp"
#include "live_port.hpp"
#include "live_screen.hpp"
#include "live_session.hpp"
#include "magcal/io/atomic_file.hpp"
#include "magcal/io/calibration_json.hpp"
#include "output_paths.hpp"
#include "shared_options.hpp"

namespace magcal::cli {
namespace {

struct LiveArgs {
  std::string port;
  int baud = 115200;
  std::string replay;
  std::optional<double> rate_hz;
  bool list = false;
  std::string columns, axes, units;
  FitFlags fit;
  std::optional<double> dip;
  bool accept_poor = false;
  std::string output = "magcal-live.json";
  std::string autosave = "magcal-live.autosave.json";
  bool no_tui = false;
  bool quiet = false;
};

volatile std::sig_atomic_t g_stop = 0;
extern "C" void on_stop_signal(int signo) {
  g_stop = signo;
}

// SIGINT, SIGTERM, SIGHUP end the session through the normal path (the final fit written); the
// previous handlers come back when it goes.
class StopSignals {
 public:
  StopSignals() {
    struct sigaction sa {};
    sa.sa_handler = on_stop_signal;
    sigemptyset(&sa.sa_mask);
    for (int i = 0; i < 3; ++i) sigaction(kSignals[i], &sa, &old_[i]);
  }
  ~StopSignals() {
    for (int i = 0; i < 3; ++i) sigaction(kSignals[i], &old_[i], nullptr);
  }

 private:
  static constexpr int kSignals[3] = {SIGINT, SIGTERM, SIGHUP};
  struct sigaction old_[3]{};
};

double now_s() {
  using clock = std::chrono::steady_clock;
  static const auto t0 = clock::now();
  return std::chrono::duration<double>(clock::now() - t0).count();
}

int list_ports() {
  sp_port** ports = nullptr;
  if (sp_list_ports(&ports) != SP_OK) {
    fmt::print(stderr, "magcal live: error: cannot list the serial ports\n");
    return kExitInternal;
  }
  int n = 0;
  for (sp_port** p = ports; *p != nullptr; ++p, ++n) {
    const char* desc = sp_get_port_description(*p);
    int vid = 0, pid = 0;
    const bool usb = sp_get_port_transport(*p) == SP_TRANSPORT_USB &&
                     sp_get_port_usb_vid_pid(*p, &vid, &pid) == SP_OK;
    fmt::print("{}\t{}{}\n", sp_get_port_name(*p), desc != nullptr ? desc : "",
               usb ? fmt::format(" (USB {:04x}:{:04x})", vid, pid) : "");
  }
  sp_free_port_list(ports);
  if (n == 0) fmt::print(stderr, "magcal live: no serial ports found\n");
  return kExitOk;
}

// The result of the final fit of every sample, written to -o.
struct Finish {
  int code = kExitOk;
  std::string message;  ///< for the screen and standard error
  std::string json;     ///< the calibration, when accepted
};

Finish finish(const LiveSession& session, const LiveArgs& a) {
  Finish f;
  const std::string name = a.replay.empty() ? a.port : a.replay;
  if (session.samples().empty()) {
    f.code = kExitInput;
    f.message = fmt::format("no samples received from {}: nothing to save", name);
    return f;
  }
  const pipeline::Outcome out = session.final_fit();
  const std::string autosaved =
      session.last_good() ? fmt::format("; the last good calibration ({} samples) is in {}",
                                        session.last_good_samples(), a.autosave)
                          : "";
  if (!out.accepted()) {
    f.code = kExitRefused;
    f.message = fmt::format("refused ({}) on {} samples: {}{}",
                            pipeline::to_string(out.refusal.kind), session.samples().size(),
                            refusal_message(out.refusal, Command::kFit, out.run.method), autosaved);
    return f;
  }
  const io::CalibrationRecord rec = session.record(out);
  f.json = io::to_json_string(rec);
  const bool poor = out.verdict.rating == pipeline::Verdict::Rating::kPoor;
  if (poor && !a.accept_poor) {
    f.code = kExitPoor;
    f.message = fmt::format(
        "verdict poor on {} samples: {}; {} not written (pass --accept-poor to write it anyway)",
        session.samples().size(),
        reason_message(out.verdict, out.verdict.worst(), Command::kFit, out.run.method), a.output);
    return f;
  }
  try {
    io::write_file_atomically(a.output, f.json);
  } catch (const std::runtime_error& e) {
    f.code = kExitOutput;
    f.message = fmt::format("{}{}", e.what(), autosaved);
    return f;
  }
  f.code = poor ? kExitPoor : kExitOk;
  f.message = fmt::format("calibration of {} samples ({}) written to {}", session.samples().size(),
                          pipeline::to_string(out.verdict.rating), a.output);
  return f;
}

// w: the final fit of every sample written to the board as MotionCal's packet; the board's
// Cal1:/Cal2: echo is checked as it arrives (LiveSession::echo).
std::string write_to_device(LineSource& source, LiveSession& session, const LiveArgs& a,
                            double now) {
  if (!source.writable())
    return a.port == "-" || !a.replay.empty()
               ? "nothing to write to: the input is not a serial device"
               : fmt::format("not written to the device: {} is not connected", a.port);
  if (session.samples().empty()) return "not written to the device: no samples yet";
  const auto ut = ut_per_unit(session.units());
  if (!ut)
    return fmt::format(
        "not written to the device: the samples' units are {}; the board needs uT: pass --units "
        "(nT, uT, mT, T, gauss, mG) for CSV or bare lines",
        session.units().empty() ? "unknown" : session.units());
  const pipeline::Outcome out = session.final_fit();
  if (!out.accepted())
    return fmt::format("not written to the device: the fit is refused ({}): {}",
                       pipeline::to_string(out.refusal.kind), out.refusal.message);
  if (out.verdict.rating == pipeline::Verdict::Rating::kPoor && !a.accept_poor)
    return "not written to the device: the verdict is poor (pass --accept-poor to write it anyway)";
  const DeviceWrite d = device_write(out.calibration(), *ut);
  std::string error;
  if (!source.write(
          std::string_view(reinterpret_cast<const char*>(d.packet.data()), d.packet.size()),
          &error))
    return fmt::format("not written to the device: {}", error);
  session.expect_echo(d.cal1, d.cal2, now);
  return fmt::format(
      "calibration of {} samples written to the device ({} bytes, MotionCal's packet)",
      session.samples().size(), d.packet.size());
}

std::unique_ptr<LineSource> make_source(const LiveArgs& a, std::string* error) {
  if (!a.replay.empty()) {
    try {
      return std::make_unique<ReplaySource>(a.replay, a.rate_hz);
    } catch (const std::runtime_error& e) {
      *error = e.what();
      return nullptr;
    }
  }
  if (a.port == "-") return std::make_unique<StdinSource>();
  auto port = std::make_unique<SerialPort>(a.port, *baud_constant(a.baud));
  if (!port->open(error)) return nullptr;
  return port;
}

// The loop: poll the source (and the keys), feed the session, fit in the background, draw.
int run_loop(LiveArgs& a, LineSource& source, LiveSession& session, LiveScreen* screen) {
  ScreenState st;
  st.port = a.replay.empty() ? a.port : a.replay;
  st.connection = "connected";
  st.output = a.output;
  const auto notice = [&](const std::string& m) {
    st.message = m;
    if (!screen && !a.quiet) fmt::print(stderr, "magcal live: {}\n", m);
  };
  bool gone = false, ended = false;
  double last_try = 0, last_draw = -1, last_progress = now_s(), last_autosave = -1e9;
  double last_hint_check = 0, last_hint = 0;
  bool hinting = false;
  int resets = 0;
  std::string buf;
  for (;;) {
    if (g_stop) break;
    pollfd fds[2];
    nfds_t n = 0;
    if (source.fd() >= 0) fds[n++] = {source.fd(), POLLIN, 0};
    if (screen) fds[n++] = {STDIN_FILENO, POLLIN, 0};
    ::poll(fds, n, 10);
    const double t = now_s();
    if (!gone && !ended) {
      buf.clear();
      const LineSource::Read r = source.read(&buf, t);
      if (!buf.empty()) session.feed(buf, t);
      if (r == LineSource::Read::kGone) {
        gone = true;
        session.disconnected();
        st.connection = "UNPLUGGED";
        notice(fmt::format("{} went away (unplugged?): {} samples kept; waiting for it to return",
                           a.port, session.samples().size()));
      } else if (r == LineSource::Read::kEnd) {
        ended = true;
        st.connection = "input ended";
        if (!screen) break;
        notice("the input ended: s saves, q quits");
      }
    } else if (gone && t - last_try >= 0.2) {
      last_try = t;
      std::string error;
      if (source.open(&error)) {
        gone = false;
        st.connection = "connected";
        notice(fmt::format("{} is back: reading again ({} samples so far)", a.port,
                           session.samples().size()));
      }
    }
    if (session.tick(t) && session.last_good() && t - last_autosave >= 1.0) {
      last_autosave = t;
      try {
        io::write_file_atomically(a.autosave, io::to_json_string(*session.last_good()));
      } catch (const std::runtime_error& e) {
        notice(fmt::format("autosave failed: {}", e.what()));
      }
    }
    if (screen) {
      const int k = screen->key();
      if (k == 'q' || k == 'Q') break;
      if (k == 's' || k == 'S') {
        const Finish f = finish(session, a);
        st.message = f.message;
      } else if (k == 'w' || k == 'W') {
        st.message = write_to_device(source, session, a, t);
      } else if (k == 'r' || k == 'R') {
        session.reset();
        st.message = fmt::format("reset ({}): every sample forgotten", ++resets);
      }
      if (t - last_draw >= 0.1 || k >= 0) {
        last_draw = t;
        screen->draw(session, st, t);
      }
    } else if (t - last_progress >= 1.0) {
      last_progress = t;
      const auto& out = session.latest();
      if (!a.quiet)
        fmt::print(
            stderr, "magcal live: {} samples, {:.0f}/s, coverage {:.0f} %, {}\n",
            session.samples().size(), session.rate(), session.coverage().percent(),
            !out ? "no fit yet"
            : out->accepted()
                ? fmt::format("verdict {}, residual {:.3f} %",
                              pipeline::to_string(out->verdict.rating), out->residuals.rms_percent)
                : fmt::format("refused ({})", pipeline::to_string(out->refusal.kind)));
    }
    if (!screen && t - last_hint_check >= 0.05) {
      // The garbage hint as soon as it holds, then every 5 s while it does.
      last_hint_check = t;
      const std::string g = session.garbage_hint(t);
      if (!g.empty() && (!hinting || t - last_hint >= 5.0)) {
        fmt::print(stderr, "magcal live: hint: {}\n", g);
        last_hint = t;
      }
      hinting = !g.empty();
    }
  }
  return kExitOk;
}

int run_live(LiveArgs a) {
  if (a.list) return list_ports();
  const auto usage = [](const std::string& m) {
    fmt::print(stderr, "magcal live: error: {}\n", m);
    return kExitUsage;
  };
  if (a.port.empty() && a.replay.empty())
    return usage(
        "give PORT (a serial device such as /dev/ttyACM0, or - for standard input), "
        "--replay FILE, or --list");
  if (!baud_constant(a.baud))
    return usage(
        fmt::format("--baud {}: not a rate the serial driver sets (use 9600, 19200, "
                    "38400, 57600, 115200, 230400, 460800, 500000, 921600, 1000000 or "
                    "2000000)",
                    a.baud));
  if (const int rc = check_output_paths("live", {{"PORT", a.port}, {"--replay", a.replay}},
                                        {{"-o", a.output}, {"--autosave", a.autosave}});
      rc >= 0)
    return rc;
  LiveOptions o;
  o.calibrate.fit = a.fit.options();
  o.calibrate.dip_deg = a.dip.value_or(60.0);
  o.input_name = a.replay.empty() ? (a.port == "-" ? "<stdin>" : a.port) : a.replay;
  o.units = a.units;
  o.port_hint = a.port == "-" || !a.replay.empty() ? "" : fmt::format("now --baud {}", a.baud);
  try {
    pipeline::validate(o.calibrate.fit);
    check_column_list("--columns", a.columns);
    o.stream.columns = a.columns;
    if (!a.axes.empty()) o.stream.axes = parse_axes("--axes", a.axes);
  } catch (const pipeline::OptionsError& e) {
    return usage(flag_message(e));
  } catch (const std::invalid_argument& e) {
    return usage(e.what());
  }
  std::string error;
  std::unique_ptr<LineSource> source = make_source(a, &error);
  if (!source) {
    fmt::print(stderr, "magcal live: error: {}\n", error);
    return kExitInput;
  }
  LiveSession session(o);
  const bool tui = !a.no_tui && a.port != "-" && ::isatty(STDIN_FILENO) && ::isatty(STDOUT_FILENO);
  g_stop = 0;
  StopSignals signals;
  {
    std::unique_ptr<LiveScreen> screen;
    if (tui) screen = std::make_unique<LiveScreen>();
    run_loop(a, *source, session, screen.get());
  }
  const Finish f = finish(session, a);
  if (g_stop) fmt::print(stderr, "magcal live: stopped by signal {}\n", static_cast<int>(g_stop));
  if (!f.json.empty() && !tui) fmt::print("{}\n", f.json);
  fmt::print(stderr, "magcal live: {}\n", f.message);
  if (f.code != kExitOk && session.last_good() && f.message.find(a.autosave) == std::string::npos)
    fmt::print(stderr, "magcal live: the last good calibration ({} samples) is in {}\n",
               session.last_good_samples(), a.autosave);
  return f.code;
}

}  // namespace

void add_live_command(CLI::App& app, int* exit_code) {
  auto args = std::make_shared<LiveArgs>();
  CLI::App* cmd = app.add_subcommand(
      "live",
      "Calibrate a device live: read its serial port, show the coverage filling in, save the\n"
      "calibration, write it back to the device (docs/live.md).\n\n"
      "Lines: MotionCal's Raw: (9 integers, 0.1 uT per magnetometer count), Adafruit's Uni:\n"
      "(uT), CSV with a header, or lines of 3, 6 or 9 numbers, among anything else printed.\n"
      "Keys: s save (-o, atomically), w write to the device, r reset, q quit. Without a\n"
      "terminal: a progress line each second on standard error, and the calibration JSON at\n"
      "the end (end of input, or SIGINT / SIGTERM). Exit codes as for fit: 0 ok, 2 usage,\n"
      "3 input (the port cannot be opened, no samples), 4 refused, 5 output, 6 poor.");
  cmd->add_option("port", args->port,
                  "Serial device (/dev/ttyACM0, /dev/serial/by-id/...), or - for standard input");
  cmd->add_option("--baud", args->baud, "Baud rate")->capture_default_str();
  cmd->add_option("--replay", args->replay, "Play a recording instead of reading a port");
  cmd->add_option("--rate", args->rate_hz,
                  "--replay: sample lines per second (default: at the recording's own times,\n"
                  "from a time column in seconds such as time_s, else 100)")
      ->check(CLI::Range(0.1, 1e6));
  cmd->add_flag("--list", args->list, "List the serial ports with their USB descriptions");
  cmd->add_option("--columns", args->columns,
                  "Magnetometer columns of CSV or bare lines: three header names or 1-based\n"
                  "indices");
  cmd->add_option("--axes", args->axes, "Remap sensor axes, as for fit (e.g. x,-y,-z)");
  add_units_option(cmd, &args->units,
                   "Units of CSV and bare samples (Raw: and Uni: lines are in uT); needed to\n"
                   "write to the device");
  add_fitting_options(cmd, &args->fit);
  add_robust_option(cmd, &args->fit.robust);
  add_dip_option(cmd, &args->dip, "Inclination (deg) for the predicted heading error; default 60");
  cmd->add_flag("--accept-poor", args->accept_poor, "Write -o even when the verdict is poor");
  cmd->add_option("-o,--output", args->output, "Where s and the end of the session save")
      ->capture_default_str();
  cmd->add_option("--autosave", args->autosave,
                  "The last good calibration, rewritten during the session (nothing is lost\n"
                  "on Ctrl-C, a closed terminal or a crash)")
      ->capture_default_str();
  cmd->add_flag("--no-tui", args->no_tui, "Progress lines instead of the terminal interface");
  add_quiet_flag(cmd, &args->quiet);
  cmd->callback([args, exit_code]() { *exit_code = run_live(*args); });
}

}  // namespace magcal::cli
