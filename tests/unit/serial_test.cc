#include <gtest/gtest.h>
#include <poll.h>
#include <pty.h>
#include <sys/wait.h>
#include <termios.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <random>
#include <thread>

#include "common/error.h"
#include "log/log_reader.h"
#include "serial/ins_log.h"
#include "serial/ins_packet.h"
#include "serial/port.h"
#include "serial/servo.h"

namespace crossid {
namespace {

InsState Sample(std::uint32_t k) {
  InsState s;
  s.time_ms = 20 * k;
  s.lat_deg = 1.2966 + 1e-7 * k;
  s.lon_deg = 103.7764;
  s.gps_alt = 12.5f;
  s.vn = 0.1f * static_cast<float>(k % 7);
  s.z = -2.3f;
  s.phi = -0.0381f;
  s.p = 0.01f * static_cast<float>(k % 13);
  s.acz = -0.1f;
  s.rc = {1533, 1533, 1590, 1493, 1000, 0, 0, 0};
  s.flags = 4;
  return s;
}

std::vector<std::uint8_t> Stream(int n) {
  std::vector<std::uint8_t> b;
  for (int k = 0; k < n; ++k) {
    const auto p = EncodeInsPacket(Sample(static_cast<std::uint32_t>(k)));
    b.insert(b.end(), p.begin(), p.end());
  }
  return b;
}

TEST(InsPacket, CrcOfTheCheckString) {
  const char* s = "123456789";
  EXPECT_EQ(Crc16Ccitt(reinterpret_cast<const std::uint8_t*>(s), 9), 0x29B1);  // CRC-16/CCITT-FALSE
}

TEST(InsPacket, RoundTripsAndDecodesInAnyChunking) {
  const auto p = EncodeInsPacket(Sample(5));
  ASSERT_EQ(p.size(), kInsPacketSize);
  InsState back;
  ASSERT_TRUE(DecodeInsPacket(p.data(), p.size(), &back));
  EXPECT_EQ(back, Sample(5));
  const auto b = Stream(200);
  std::mt19937 rng(1);
  std::vector<InsState> got;
  InsStreamDecoder dec([&](const InsState& s) { got.push_back(s); });
  for (std::size_t i = 0; i < b.size();) {
    const std::size_t n = std::min<std::size_t>(1 + rng() % 300, b.size() - i);
    dec.Feed(b.data() + i, n);
    i += n;
  }
  ASSERT_EQ(got.size(), 200u);
  for (std::uint32_t k = 0; k < 200; ++k) EXPECT_EQ(got[k], Sample(k));
  EXPECT_EQ(dec.stats().crc_failures, 0u);
  EXPECT_LE(dec.buffered(), 2 * kInsPacketSize);
}

// Every corruption class: none emits a packet whose CRC fails, and the stream recovers.
TEST(InsPacket, SurvivesEveryCorruptionClass) {
  std::mt19937_64 rng(2026);
  for (int kind = 0; kind < 6; ++kind) {
    auto b = Stream(300);
    switch (kind) {
      case 0:  // bit flips
        for (int i = 0; i < 200; ++i) b[rng() % b.size()] ^= static_cast<std::uint8_t>(1u << (rng() % 8));
        break;
      case 1:  // dropped bytes
        for (int i = 0; i < 100; ++i) b.erase(b.begin() + static_cast<long>(rng() % b.size()));
        break;
      case 2:  // duplicated bytes
        for (int i = 0; i < 100; ++i) {
          const std::size_t at = rng() % b.size();
          b.insert(b.begin() + static_cast<long>(at), b[at]);
        }
        break;
      case 3:  // truncated packets
        for (int i = 0; i < 50; ++i) {
          const std::size_t at = (rng() % 300) * kInsPacketSize;
          if (at + 60 < b.size())
            b.erase(b.begin() + static_cast<long>(at + 20), b.begin() + static_cast<long>(at + 60));
        }
        break;
      case 4:  // a length field that lies
        for (std::size_t at = 0; at + 3 < b.size(); at += kInsPacketSize * 3)
          b[at + 2] = static_cast<std::uint8_t>(rng());
        break;
      case 5:  // noise between packets, including false syncs
        for (int i = 0; i < 100; ++i) {
          const std::size_t at = (rng() % 300) * kInsPacketSize;
          std::vector<std::uint8_t> junk = {0xA5, 0x5A, 113, 0x01};
          for (int j = 0; j < 30; ++j) junk.push_back(static_cast<std::uint8_t>(rng()));
          if (at <= b.size()) b.insert(b.begin() + static_cast<long>(at), junk.begin(), junk.end());
        }
        break;
    }
    std::size_t good = 0;
    InsStreamDecoder dec([&](const InsState& s) {
      // Whatever comes out is a real packet of the stream: its fields match the sample at its time.
      ASSERT_EQ(s.time_ms % 20, 0u) << kind;
      ASSERT_EQ(s, Sample(s.time_ms / 20)) << kind;
      ++good;
    });
    dec.Feed(b.data(), b.size());
    EXPECT_GT(good, 150u) << "kind " << kind;
    EXPECT_LE(dec.buffered(), 2 * kInsPacketSize);
  }
}

TEST(Servo, PulsesAndBothProtocolsDecodeToWhatWasCommanded) {
  ServoMap m;
  m.channels = {{"ua", 0}, {"ue", 1}, {"uth", 2}, {"ur", 3}};
  EXPECT_DOUBLE_EQ(PulseUs(m, -1), 1000);
  EXPECT_DOUBLE_EQ(PulseUs(m, 0), 1500);
  EXPECT_DOUBLE_EQ(PulseUs(m, 0.5), 1750);
  EXPECT_DOUBLE_EQ(PulseUs(m, 3), 2000);  // clamped to the vehicle's limit
  ServoMap wide = m;
  wide.min_us = 100;
  wide.max_us = 3000;
  EXPECT_DOUBLE_EQ(PulseUs(wide, -1), 250);  // and to the board's 250-2750 us
  EXPECT_EQ(PololuAbsolute(1, 2, 1500),
            (std::vector<std::uint8_t>{0x80, 0x01, 0x04, 0x02, 23, 56}));  // 3000 = 23*128+56
  const std::map<std::string, double> in = {{"ua", 0.066}, {"ue", -0.2}, {"uth", 0.18}, {"ur", -0.013}};
  const auto pol = DecodeServoStream(ServoCommands(m, ServoProtocol::kPololu, in));
  ASSERT_EQ(pol.size(), 4u);
  EXPECT_NEAR(pol[0].second, 1533.0, 0.5);  // ua -> output 0
  const auto ssc = DecodeServoStream(ServoCommands(m, ServoProtocol::kMiniSsc, in));
  ASSERT_EQ(ssc.size(), 4u);
  for (std::size_t i = 0; i < 4; ++i) EXPECT_NEAR(ssc[i].second, pol[i].second, 500.0 / 127.0);
}

// record's rows and replay's packets are one mapping: a packet written as a log row, read by the
// log reader and sent again is the same packet; sticks go through the vehicle's pulse range.
TEST(InsLog, RowsReadBackAndReplayAsTheSamePacket) {
  ServoMap pulses;  // a receiver with an off-centre range, as servo.pulse_us may say
  pulses.min_us = 1100;
  pulses.center_us = 1520;
  pulses.max_us = 1940;
  EXPECT_EQ(NormalisedPulse(pulses, 1940), 1.0);
  EXPECT_EQ(NormalisedPulse(pulses, 1100), -1.0);
  EXPECT_EQ(NormalisedPulse(pulses, 1520), 0.0);
  EXPECT_NEAR(NormalisedPulse(pulses, 1730), 0.5, 1e-15);
  EXPECT_NEAR(NormalisedPulse(pulses, 1310), -0.5, 1e-15);
  EXPECT_TRUE(std::isnan(NormalisedPulse(pulses, 0)));
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<float> U(-3, 3);
  std::uniform_int_distribution<int> P(1100, 1940);
  std::string text = InsLogHeader("test");
  std::vector<InsState> sent;
  for (int k = 0; k < 20; ++k) {
    InsState s;
    s.time_ms = static_cast<std::uint32_t>(20 * k);
    s.lat_deg = 42.123456789012 + k * 1e-9;
    s.lon_deg = -71.98765432101;
    s.gps_alt = U(rng), s.vn = U(rng), s.ve = U(rng), s.vd = U(rng), s.x = U(rng), s.y = U(rng), s.z = U(rng);
    s.baro_alt = U(rng), s.acx = U(rng), s.acy = U(rng), s.acz = U(rng), s.phi = U(rng), s.theta = U(rng);
    s.psi = U(rng), s.p = U(rng), s.q = U(rng), s.r = U(rng);
    for (int c = 0; c < 4; ++c) s.rc[static_cast<std::size_t>(c)] = static_cast<std::uint16_t>(P(rng));
    s.rc[4] = k % 2 ? 1940 : 1100;
    s.flags = static_cast<std::uint8_t>(4 | (k % 3 == 0 ? 1 : 0) | (k % 2 ? 2 : 0));
    s.airspeed = s.flags & 1 ? U(rng) : 0.0f;
    s.sonar = s.flags & 2 ? U(rng) : 0.0f;
    AppendInsLogRow(s, 0.02 * k, pulses, &text);
    sent.push_back(s);
  }
  const LogReadResult log = ParseLog(text, "recorded.log");
  ASSERT_EQ(log.data.size(), sent.size());
  EXPECT_EQ(log.data.metadata().Find("note") ? *log.data.metadata().Find("note") : "", "test");
  for (const std::string& c : InsLogColumns()) EXPECT_TRUE(log.data.Has(c)) << c;
  for (std::size_t k = 0; k < sent.size(); ++k) {
    const InsState back = InsStateOfSample(log.data, k, pulses);
    EXPECT_EQ(back, sent[k]) << k;  // every field, the sticks through the pulse range and back
  }
}

TEST(SerialPort, ClearErrorsForMissingDevicesAndBadRates) {
  try {
    SerialPort p("/dev/crossid-no-such-tty", 115200);
    FAIL();
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(), "/dev/crossid-no-such-tty: no such serial device (is it plugged in?)");
  }
  EXPECT_THROW(BaudConstant(12345), Error);
  // A pseudo-terminal pair: bytes cross, and a second opener finds it busy.
  int master = -1, slave = -1;
  char name[256];
  ASSERT_EQ(openpty(&master, &slave, name, nullptr, nullptr), 0);
  {
    SerialPort port(name, 921600);
    EXPECT_THROW(SerialPort(name, 115200), Error);
    const auto pkt = EncodeInsPacket(Sample(1));
    ASSERT_EQ(::write(master, pkt.data(), pkt.size()), static_cast<long>(pkt.size()));
    std::uint8_t buf[512];
    long got = 0;
    for (int i = 0; i < 20 && got < static_cast<long>(pkt.size()); ++i) {
      const long n = port.Read(buf + got, sizeof buf - static_cast<std::size_t>(got), 100);
      if (n > 0) got += n;
    }
    EXPECT_EQ(got, static_cast<long>(pkt.size()));
  }
  ::close(slave);
  ::close(master);
}

}  // namespace
}  // namespace crossid
