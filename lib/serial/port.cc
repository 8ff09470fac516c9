#include "serial/port.h"

#include <fcntl.h>
#include <fmt/format.h>
#include <poll.h>
#include <sys/file.h>
#include <sys/ioctl.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "common/error.h"

namespace crossid {

unsigned BaudConstant(int baud) {
  switch (baud) {
    case 9600:
      return B9600;
    case 19200:
      return B19200;
    case 38400:
      return B38400;
    case 57600:
      return B57600;
    case 115200:
      return B115200;
    case 230400:
      return B230400;
    case 460800:
      return B460800;
    case 500000:
      return B500000;
    case 921600:
      return B921600;
    default:
      throw Error(fmt::format(
          "baud rate {} is not one of 9600 19200 38400 57600 115200 230400 460800 500000 921600", baud));
  }
}

SerialPort::SerialPort(const std::string& device, int baud) : device_(device) {
  const unsigned speed = BaudConstant(baud);
  fd_ = ::open(device.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
  if (fd_ < 0) {
    const int e = errno;
    if (e == ENOENT) throw Error(device, "no such serial device (is it plugged in?)");
    if (e == EBUSY) throw Error(device, "the serial device is busy (another program holds it)");
    throw Error(device, std::string("cannot open the serial device: ") + std::strerror(e));
  }
  if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
    ::close(fd_);
    throw Error(device, "the serial device is busy (another program holds it)");
  }
  termios t{};
  if (::tcgetattr(fd_, &t) != 0) {
    ::close(fd_);
    throw Error(device, "not a serial device (tcgetattr failed)");
  }
  ::cfmakeraw(&t);
  t.c_cflag |= CLOCAL | CREAD;
  t.c_cflag &= ~static_cast<tcflag_t>(CSTOPB | CRTSCTS);
  t.c_cc[VMIN] = 0;
  t.c_cc[VTIME] = 0;
  ::cfsetispeed(&t, speed);
  ::cfsetospeed(&t, speed);
  if (::tcsetattr(fd_, TCSANOW, &t) != 0) {
    ::close(fd_);
    throw Error(device, std::string("cannot set raw mode: ") + std::strerror(errno));
  }
}

SerialPort::~SerialPort() {
  if (fd_ < 0) return;
  // What is still queued gets a second to go; then it is dropped, so that close() does not wait for a
  // line nobody drains (a tty's close waits for its output, 30 s by default).
  for (int i = 0; i < 50; ++i) {
    int queued = 0;
    if (::ioctl(fd_, TIOCOUTQ, &queued) != 0 || queued == 0) break;
    ::usleep(20'000);
  }
  ::tcflush(fd_, TCOFLUSH);
  ::close(fd_);
}

long SerialPort::Read(std::uint8_t* buf, std::size_t n, int timeout_ms) {
  pollfd p{fd_, POLLIN, 0};
  const int r = ::poll(&p, 1, timeout_ms);
  if (r < 0) return errno == EINTR ? 0 : -1;
  if (r == 0) return 0;
  if (p.revents & (POLLERR | POLLNVAL)) return -1;
  const ssize_t k = ::read(fd_, buf, n);
  if (k > 0) return k;
  if (k < 0 && (errno == EAGAIN || errno == EINTR)) return 0;
  if (p.revents & POLLHUP) return -1;
  return k == 0 ? -1 : -1;  // end of file or EIO: the port has gone
}

bool SerialPort::Write(const std::uint8_t* d, std::size_t n, const std::function<bool()>& keep_going) {
  while (n > 0) {
    const ssize_t k = ::write(fd_, d, n);
    if (k < 0) {
      if (errno == EAGAIN || errno == EINTR) {
        if (keep_going && !keep_going()) return false;
        pollfd p{fd_, POLLOUT, 0};
        ::poll(&p, 1, 20);
        continue;
      }
      return false;
    }
    d += k;
    n -= static_cast<std::size_t>(k);
  }
  return true;
}

}  // namespace crossid
