// A POSIX serial port: raw mode (termios), the usual baud rates up to 921600, poll-based reads
// with timeouts, exclusive use. I/O at the edge: the codecs are pure.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>

namespace crossid {

class SerialPort {
 public:
  /// Opens `device` at `baud` in raw 8N1 mode. Throws crossid::Error naming the device: missing,
  /// busy (another program holds it), not a terminal, an unsupported rate.
  SerialPort(const std::string& device, int baud);
  ~SerialPort();
  SerialPort(const SerialPort&) = delete;
  SerialPort& operator=(const SerialPort&) = delete;

  /// Reads what arrives within `timeout_ms`: the count (0 on a timeout), or -1 when the port has
  /// gone (USB unplugged, the other end closed): the caller ends cleanly.
  long Read(std::uint8_t* buf, std::size_t n, int timeout_ms);
  /// Writes everything; false when the port has gone, or when `keep_going` (asked while the port
  /// does not drain) says to stop: a port nobody reads never holds a caller past its deadline.
  bool Write(const std::uint8_t* data, std::size_t n, const std::function<bool()>& keep_going = {});
  const std::string& device() const { return device_; }

 private:
  std::string device_;
  int fd_ = -1;
};

/// The speed constant for a baud rate; throws crossid::Error for one termios does not offer.
unsigned BaudConstant(int baud);

}  // namespace crossid
