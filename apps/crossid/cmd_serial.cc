// crossid record / crossid replay: the INS packet stream to and from a crossid log over a serial port.
#include <fmt/format.h>
#include <signal.h>
#include <time.h>

#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <iostream>

#include "cli.h"
#include "common/error.h"
#include "common/numbers.h"
#include "log/log_reader.h"
#include "serial/ins_packet.h"
#include "serial/port.h"

namespace crossid::cli {
namespace {

std::atomic<bool> g_stop{false};
constexpr double kMaxWallSeconds = 1e7;  // 116 days: --duration beyond it is a typing error
void OnSignal(int) { g_stop = true; }

const char* kColumns[] = {"x",  "y",    "z",        "vn",      "ve",  "vd",  "phi",      "theta",    "psi",
                          "p",  "q",    "r",        "acx",     "acy", "acz", "ua",       "ue",       "uth",
                          "ur", "mode", "baro_alt", "gps_alt", "lat", "lon", "airspeed", "sonar_alt"};

double RcNorm(std::uint16_t us) { return us == 0 ? NAN : (static_cast<double>(us) - 1500.0) / 500.0; }

int RunRecord(const po::variables_map& vm) {
  if (!vm.count("port")) throw UsageError("give the serial device with --port DEV");
  if (!vm.count("output")) throw UsageError("give the output log with -o LOG");
  const std::string out = vm["output"].as<std::string>();
  const double duration = RangeOption(vm, "duration", 1e-3, kMaxWallSeconds, 0);
  SerialPort port(vm["port"].as<std::string>(), vm["baud"].as<int>());
  std::FILE* f = std::fopen(out.c_str(), "w");
  if (!f) throw Error(out, std::string("cannot create the log: ") + std::strerror(errno));
  // Every write is checked: on a full disk the recording stops, names the file and the error,
  // and the statistics count what the log really holds.
  int write_error = 0;
  std::size_t written = 0;
  auto put = [&](const std::string& text) {
    if (write_error) return false;
    if (std::fputs(text.c_str(), f) < 0 || std::fflush(f) != 0) {
      write_error = errno ? errno : EIO;
      return false;
    }
    return true;
  };
  // A recording is written as it goes (flushed every packet), so a crash keeps what was logged.
  std::string head = "# crossid-log 1\n# rate_hz: 50\n# note: recorded by crossid record from " +
                     port.device() + "\n# columns: t";
  for (const char* c : kColumns) head += std::string(" ") + c;
  if (!put(head + "\n")) {
    std::fclose(f);
    throw Error(out, fmt::format("cannot write the log: {}", std::strerror(write_error)));
  }
  struct sigaction sa {};
  sa.sa_handler = OnSignal;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  g_stop = false;
  std::size_t gaps = 0;
  std::int64_t last_ms = -1, first_ms = -1;
  double last_t = -1;
  std::string line;
  InsStreamDecoder dec([&](const InsState& s) {
    if (first_ms < 0) first_ms = s.time_ms;
    const double t = (static_cast<double>(s.time_ms) - static_cast<double>(first_ms)) / 1000.0;
    if (!(t > last_t)) return;  // a repeated or out-of-order time stamp: t must increase
    if (last_ms >= 0 && static_cast<std::int64_t>(s.time_ms) - last_ms > 30) ++gaps;
    last_ms = s.time_ms;
    last_t = t;
    const double v[] = {s.x,
                        s.y,
                        s.z,
                        s.vn,
                        s.ve,
                        s.vd,
                        s.phi,
                        s.theta,
                        s.psi,
                        s.p,
                        s.q,
                        s.r,
                        s.acx,
                        s.acy,
                        s.acz,
                        RcNorm(s.rc[0]),
                        RcNorm(s.rc[1]),
                        RcNorm(s.rc[2]),
                        RcNorm(s.rc[3]),
                        s.rc[4] > 1500 ? 1.0 : 0.0,
                        s.baro_alt,
                        s.gps_alt,
                        s.lat_deg,
                        s.lon_deg,
                        (s.flags & 1) ? s.airspeed : NAN,
                        (s.flags & 2) ? s.sonar : NAN};
    line.clear();
    AppendDouble(line, t);
    for (std::size_t i = 0; i < sizeof v / sizeof v[0]; ++i) {
      line += ' ';
      const bool wide = i == 22 || i == 23;  // lat, lon travel as doubles, the rest as floats
      if (std::isnan(v[i]))
        line += "nan";
      else if (wide)
        AppendDouble(line, v[i]);
      else
        line += fmt::format("{}", static_cast<float>(v[i]));
    }
    line += '\n';
    if (put(line)) ++written;
  });
  std::uint8_t buf[4096];
  timespec t0{};
  clock_gettime(CLOCK_MONOTONIC, &t0);
  bool gone = false;
  while (!g_stop && !write_error) {
    const long n = port.Read(buf, sizeof buf, 100);
    if (n < 0) {
      gone = true;
      break;
    }
    if (n > 0) dec.Feed(buf, static_cast<std::size_t>(n));
    timespec now{};
    clock_gettime(CLOCK_MONOTONIC, &now);
    if (duration > 0 && (now.tv_sec - t0.tv_sec) + 1e-9 * (now.tv_nsec - t0.tv_nsec) >= duration) break;
  }
  if (std::fclose(f) != 0 && !write_error) write_error = errno ? errno : EIO;
  const InsDecoderStats& st = dec.stats();
  std::cerr << fmt::format(
      "crossid record: {} packets, {} CRC failures, {} foreign, {} resyncs, {} bytes dropped, "
      "{} gaps; {} rows written to the log{}\n",
      st.packets, st.crc_failures, st.foreign, st.resyncs, st.bytes_dropped, gaps, written,
      gone ? "; the port went away: the log holds everything until then" : "");
  if (write_error) {
    throw Error(
        out,
        fmt::format("write failed after {} packets: {} (the log holds those {} and possibly a cut-off line)",
                    written, std::strerror(write_error), written));
  }
  return 0;
}

int RunReplay(const po::variables_map& vm) {
  if (!vm.count("log")) throw UsageError("give the LOG to replay");
  if (!vm.count("port")) throw UsageError("give the serial device with --port DEV");
  const LogReadResult in = LoadLog("replay", vm["log"].as<std::vector<std::string>>()[0], false);
  const Dataset& d = in.data;
  const double rate = vm.count("rate") ? vm["rate"].as<double>() : d.NominalRate();
  if (!vm.count("rate") && !(rate >= 0.1 && rate <= 10000)) {
    throw Error(
        vm["log"].as<std::vector<std::string>>()[0],
        fmt::format("its rate ({:g} Hz) is not 0.1 .. 10000 Hz: give the replay rate with --rate HZ", rate));
  }
  RequireWithin("rate", rate, 0.1, 10000, " Hz");
  const double duration = RangeOption(vm, "duration", 1e-3, kMaxWallSeconds, 0);
  SerialPort port(vm["port"].as<std::string>(), vm["baud"].as<int>());
  auto get = [&](const char* c, std::size_t k) -> double { return d.Has(c) ? d.Get(c)[k] : NAN; };
  auto f0 = [](double v) { return std::isfinite(v) ? static_cast<float>(v) : 0.0f; };
  auto us = [](double u) -> std::uint16_t {
    return std::isfinite(u) ? static_cast<std::uint16_t>(std::lround(1500 + 500 * std::clamp(u, -1.0, 1.0)))
                            : 0;
  };
  struct sigaction sa {};
  sa.sa_handler = OnSignal;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  g_stop = false;
  timespec next{};
  clock_gettime(CLOCK_MONOTONIC, &next);
  const timespec start = next;
  const long period_ns = static_cast<long>(1e9 / rate);
  std::size_t sent = 0;
  auto elapsed = [&start] {
    timespec now{};
    clock_gettime(CLOCK_MONOTONIC, &now);
    return static_cast<double>(now.tv_sec - start.tv_sec) +
           1e-9 * static_cast<double>(now.tv_nsec - start.tv_nsec);
  };
  for (std::size_t k = 0; k < d.size() && !g_stop; ++k) {
    if (duration > 0 && elapsed() >= duration) break;  // wall-clock seconds, whatever the rate
    InsState s;
    s.time_ms = static_cast<std::uint32_t>(std::lround((d.t()[k] - d.t()[0]) * 1000.0));
    s.lat_deg = std::isfinite(get("lat", k)) ? get("lat", k) : 0;
    s.lon_deg = std::isfinite(get("lon", k)) ? get("lon", k) : 0;
    s.gps_alt = f0(get("gps_alt", k));
    s.vn = f0(get("vn", k));
    s.ve = f0(get("ve", k));
    s.vd = f0(get("vd", k));
    s.x = f0(get("x", k));
    s.y = f0(get("y", k));
    s.z = f0(get("z", k));
    s.baro_alt = f0(get("baro_alt", k));
    s.acx = f0(get("acx", k));
    s.acy = f0(get("acy", k));
    s.acz = f0(get("acz", k));
    s.phi = f0(get("phi", k));
    s.theta = f0(get("theta", k));
    s.psi = f0(get("psi", k));
    s.p = f0(get("p", k));
    s.q = f0(get("q", k));
    s.r = f0(get("r", k));
    s.rc = {us(get("ua", k)),
            us(get("ue", k)),
            us(get("uth", k)),
            us(get("ur", k)),
            static_cast<std::uint16_t>(get("mode", k) > 0.5 ? 2000 : 1000),
            0,
            0,
            0};
    if (std::isfinite(get("airspeed", k))) {
      s.airspeed = f0(get("airspeed", k));
      s.flags |= 1;
    }
    if (std::isfinite(get("sonar_alt", k))) {
      s.sonar = f0(get("sonar_alt", k));
      s.flags |= 2;
    }
    s.flags |= 4;
    const auto b = EncodeInsPacket(s);
    if (!port.Write(b.data(), b.size())) break;
    ++sent;
    // Absolute deadlines: the stream keeps its rate whatever each write took.
    next.tv_nsec += period_ns;
    while (next.tv_nsec >= 1000000000L) {
      next.tv_nsec -= 1000000000L;
      ++next.tv_sec;
    }
    timespec wake = next;
    if (duration > 0) {  // never sleep past the end of --duration
      const double end_ns = 1e9 * duration;
      const double next_ns = 1e9 * static_cast<double>(next.tv_sec - start.tv_sec) +
                             static_cast<double>(next.tv_nsec - start.tv_nsec);
      if (next_ns > end_ns) {
        const auto total = static_cast<long long>(start.tv_nsec) + static_cast<long long>(end_ns);
        wake.tv_sec = start.tv_sec + static_cast<time_t>(total / 1000000000LL);
        wake.tv_nsec = static_cast<long>(total % 1000000000LL);
      }
    }
    clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &wake, nullptr);
  }
  std::cerr << fmt::format("crossid replay: {} packets sent at {:g} Hz\n", sent, rate);
  return 0;
}

po::options_description PortOptions() {
  po::options_description d("options");
  d.add_options()("port", po::value<std::string>(), "serial device, e.g. /dev/ttyUSB0")(
      "baud", po::value<int>()->default_value(115200), "baud rate (9600 .. 921600)")(
      "duration", po::value<double>(), "stop after S seconds of wall-clock time");
  return d;
}

}  // namespace

Command RecordCommand() {
  Command c;
  c.name = "record";
  c.summary = "read the INS packet stream from a serial port into a crossid log (SIGINT ends it cleanly)";
  c.usage = "crossid record --port DEV -o LOG [--baud B] [--duration S]";
  c.description =
      "The packet is docs/ins-packet.md. The log is written and flushed packet by packet; at the end one\n"
      "line of statistics goes to stderr: packets, CRC failures, foreign packets, resyncs, gaps.";
  c.options = [] {
    po::options_description d = PortOptions();
    d.add_options()("output,o", po::value<std::string>(), "output log");
    return d;
  };
  c.run = RunRecord;
  return c;
}

Command ReplayCommand() {
  Command c;
  c.name = "replay";
  c.summary = "send a log as an INS packet stream (an INS emulator for bench and HIL tests)";
  c.usage = "crossid replay LOG --port DEV [--rate HZ] [--baud B] [--duration S]";
  c.options = [] {
    po::options_description d = PortOptions();
    d.add_options()("rate", po::value<double>(), "packets per second (default: the log's rate)");
    return d;
  };
  c.run = RunReplay;
  c.positional = "log";
  c.max_positional = 1;
  return c;
}

}  // namespace crossid::cli
