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
#include "common/ticker.h"
#include "log/log_reader.h"
#include "serial/ins_log.h"
#include "serial/ins_packet.h"
#include "serial/port.h"
#include "vehicle/vehicle_file.h"

namespace crossid::cli {
namespace {

std::atomic<bool> g_stop{false};
constexpr double kMaxWallSeconds = 1e7;  // 116 days: --duration beyond it is a typing error
void OnSignal(int) { g_stop = true; }

// The receiver's pulse range: the vehicle file's servo.pulse_us with -p, else 1000/1500/2000 us.
ServoMap PulseRange(const po::variables_map& vm) {
  ServoMap m;
  if (!vm.count("params")) return m;
  const VehicleFile vf = VehicleFile::Load(vm["params"].as<std::string>());
  if (!vf.params.servo) throw Error(vf.path, "servo is missing: the pulse range comes from servo.pulse_us");
  m.min_us = vf.params.servo->pulse_min_us;
  m.center_us = vf.params.servo->pulse_center_us;
  m.max_us = vf.params.servo->pulse_max_us;
  return m;
}

int RunRecord(const po::variables_map& vm) {
  if (!vm.count("port")) throw UsageError("give the serial device with --port DEV");
  if (!vm.count("output")) throw UsageError("give the output log with -o LOG");
  const std::string out = vm["output"].as<std::string>();
  const double duration = RangeOption(vm, "duration", 1e-3, kMaxWallSeconds, 0);
  const ServoMap pulses = PulseRange(vm);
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
  if (!put(InsLogHeader("recorded by crossid record from " + port.device()))) {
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
    line.clear();
    AppendInsLogRow(s, t, pulses, &line);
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
  const ServoMap pulses = PulseRange(vm);
  SerialPort port(vm["port"].as<std::string>(), vm["baud"].as<int>());
  struct sigaction sa {};
  sa.sa_handler = OnSignal;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  g_stop = false;
  DeadlineTicker ticker(rate);  // absolute deadlines: the stream keeps its rate whatever a write took
  std::size_t sent = 0;
  for (std::size_t k = 0; k < d.size() && !g_stop; ++k) {
    if (duration > 0 && ticker.Now() >= duration) break;  // wall-clock seconds, whatever the rate
    const auto b = EncodeInsPacket(InsStateOfSample(d, k, pulses));
    // A port that does not drain holds the stream no longer than --duration (or a signal).
    if (!port.Write(b.data(), b.size(),
                    [&] { return !g_stop && !(duration > 0 && ticker.Now() >= duration); }))
      break;
    ++sent;
    ticker.SleepUntilNext(duration);  // never past the end of --duration
  }
  std::cerr << fmt::format("crossid replay: {} packets sent at {:g} Hz\n", sent, rate);
  return 0;
}

po::options_description PortOptions() {
  po::options_description d("options");
  d.add_options()("port", po::value<std::string>(), "serial device, e.g. /dev/ttyUSB0")(
      "baud", po::value<int>()->default_value(115200), "baud rate (9600 .. 921600)")(
      "duration", po::value<double>(), "stop after S seconds of wall-clock time")(
      "params,p", po::value<std::string>(), "vehicle file whose servo.pulse_us maps the receiver's pulses");
  return d;
}

}  // namespace

Command RecordCommand() {
  Command c;
  c.name = "record";
  c.summary = "read the INS packet stream from a serial port into a crossid log (SIGINT ends it cleanly)";
  c.usage = "crossid record --port DEV -o LOG [--baud B] [--duration S] [-p VEHICLE]";
  c.examples = {"crossid record --port /dev/ttyUSB0 -o flight.log --duration 120"};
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
  c.usage = "crossid replay LOG --port DEV [--rate HZ] [--baud B] [--duration S] [-p VEHICLE]";
  c.examples = {"crossid replay flight.log --port /dev/ttyUSB1 -p quad.yaml"};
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
