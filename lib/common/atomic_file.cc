#include "common/atomic_file.h"

#include <dirent.h>
#include <fcntl.h>
#include <pthread.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cerrno>
#include <climits>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <memory>
#include <optional>
#include <vector>

#include "common/error.h"
#include "common/memory.h"

namespace crossid {
namespace {

std::string DirectoryOf(const std::string& path) {
  const auto slash = path.find_last_of('/');
  if (slash == std::string::npos) return ".";
  if (slash == 0) return "/";
  return path.substr(0, slash);
}

std::string BaseOf(const std::string& path) {
  const auto slash = path.find_last_of('/');
  return slash == std::string::npos ? path : path.substr(slash + 1);
}

std::string Errno(int err) { return std::strerror(err); }

const char* KindOf(mode_t m) {
  if (S_ISDIR(m)) return "a folder";
  if (S_ISFIFO(m)) return "a FIFO";
  if (S_ISCHR(m)) return "a character device";
  if (S_ISBLK(m)) return "a block device";
  if (S_ISSOCK(m)) return "a socket";
  return "not a regular file";
}

// Temporary files being written, removed by the signal handler before the process ends. A fixed
// table of fixed buffers: the handler may only touch what is async-signal-safe.
constexpr std::size_t kSlots = 64;  // AtomicFileBatch keeps up to kBatch of them
enum SlotState : int { kFree = 0, kFilling = 1, kActive = 2 };
struct TempSlot {
  std::atomic<int> state{kFree};
  char path[PATH_MAX + 1] = {};
};
std::array<TempSlot, kSlots> g_temps;
std::atomic<bool> g_handlers_installed{false};
constexpr int kCleanupSignals[] = {SIGINT, SIGTERM, SIGHUP};

void CleanupAndReraise(int sig) {
  for (auto& s : g_temps) {
    if (s.state.load() == kActive) ::unlink(s.path);
  }
  ::signal(sig, SIG_DFL);
  ::raise(sig);
}

// Installs the clean-up handler for the signals nobody else handles (a command with its own
// handler, such as record, keeps it: its writes finish normally).
void InstallCleanupHandlers() {
  if (g_handlers_installed.exchange(true)) return;
  for (int sig : kCleanupSignals) {
    struct sigaction old {};
    if (::sigaction(sig, nullptr, &old) != 0) continue;
    if (!(old.sa_flags & SA_SIGINFO) && old.sa_handler == SIG_DFL) {
      struct sigaction sa {};
      sa.sa_handler = CleanupAndReraise;
      sigemptyset(&sa.sa_mask);
      ::sigaction(sig, &sa, nullptr);
    }
  }
}

// A temporary file the signal handler removes while the object lives.
class TempRegistration {
 public:
  explicit TempRegistration(const std::string& path) {
    if (path.size() > PATH_MAX) return;
    for (auto& s : g_temps) {
      int expected = kFree;
      if (!s.state.compare_exchange_strong(expected, kFilling)) continue;
      std::memcpy(s.path, path.c_str(), path.size() + 1);
      s.state = kActive;
      slot_ = &s;
      return;
    }
  }
  ~TempRegistration() {
    if (slot_) slot_->state = kFree;
  }
  TempRegistration(const TempRegistration&) = delete;
  TempRegistration& operator=(const TempRegistration&) = delete;

 private:
  TempSlot* slot_ = nullptr;
};

// Removes `.BASE.tmp.PID.XXXXXX` files in `dir` whose process is gone, and the older
// `.BASE.tmp.XXXXXX` files (no PID; earlier versions) older than an hour.
void SweepStaleTemps(const std::string& dir, const std::string& base) {
  DIR* d = ::opendir(dir.c_str());
  if (!d) return;
  const std::string prefix = "." + base + ".tmp.";
  while (const dirent* e = ::readdir(d)) {
    const std::string name = e->d_name;
    if (name.size() <= prefix.size() || name.compare(0, prefix.size(), prefix) != 0) continue;
    const std::string rest = name.substr(prefix.size());
    const std::string full = dir + "/" + name;
    const auto dot = rest.find('.');
    bool stale = false;
    if (dot != std::string::npos && dot > 0 && rest.size() - dot - 1 == 6 &&
        rest.find_first_not_of("0123456789") == dot) {
      const long pid = std::strtol(rest.substr(0, dot).c_str(), nullptr, 10);
      stale = pid > 0 && pid != ::getpid() && ::kill(static_cast<pid_t>(pid), 0) != 0 && errno == ESRCH;
    } else if (dot == std::string::npos && rest.size() == 6) {
      struct stat st {};
      stale =
          ::lstat(full.c_str(), &st) == 0 && S_ISREG(st.st_mode) && std::time(nullptr) - st.st_mtime > 3600;
    }
    if (stale) ::unlink(full.c_str());
  }
  ::closedir(d);
}

// A streambuf that writes straight to a file descriptor and remembers the first error.
class FdStreamBuf : public std::streambuf {
 public:
  explicit FdStreamBuf(int fd) : fd_(fd), buffer_(1 << 16) {
    setp(buffer_.data(), buffer_.data() + buffer_.size());
  }
  ~FdStreamBuf() override = default;
  bool Flush() { return sync() == 0; }
  int error() const { return error_; }

 protected:
  int_type overflow(int_type ch) override {
    if (!Drain()) return traits_type::eof();
    if (!traits_type::eq_int_type(ch, traits_type::eof())) {
      *pptr() = traits_type::to_char_type(ch);
      pbump(1);
    }
    return traits_type::not_eof(ch);
  }
  int sync() override { return Drain() ? 0 : -1; }

 private:
  bool Drain() {
    const char* p = pbase();
    std::size_t n = static_cast<std::size_t>(pptr() - pbase());
    while (n > 0) {
      const ssize_t w = ::write(fd_, p, n);
      if (w < 0) {
        if (errno == EINTR) continue;
        error_ = errno;
        return false;
      }
      p += w;
      n -= static_cast<std::size_t>(w);
    }
    setp(buffer_.data(), buffer_.data() + buffer_.size());
    return true;
  }
  int fd_;
  std::vector<char> buffer_;
  int error_ = 0;
};

// Opens `path` for reading and checks it is a regular file; returns the descriptor and its size.
int OpenRegular(const std::string& path, std::uint64_t* size) {
  // O_NONBLOCK: opening a FIFO without a writer must not hang before the check below.
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);
  if (fd < 0) throw Error(path, "cannot open: " + Errno(errno));
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    const int err = errno;
    ::close(fd);
    throw Error(path, "cannot read: " + Errno(err));
  }
  if (!S_ISREG(st.st_mode)) {
    ::close(fd);
    throw Error(path, std::string("is ") + KindOf(st.st_mode) + ", not a regular file");
  }
  const int flags = ::fcntl(fd, F_GETFL);
  if (flags >= 0) ::fcntl(fd, F_SETFL, flags & ~O_NONBLOCK);
  *size = static_cast<std::uint64_t>(st.st_size);
  return fd;
}

// Reads up to `limit` bytes (stops at end of file).
std::string ReadUpTo(int fd, const std::string& path, std::uint64_t hint, std::uint64_t limit) {
  // Straight into the string, sized for the expected bytes and one more (the end is then seen
  // without growing), doubled when the file turns out longer: no bounce buffer to zero and fault
  // in (a 1 MiB one cost a small file's read most of its time).
  std::string out;
  const auto first = static_cast<std::size_t>(std::min(hint + (hint < limit ? 1 : 0), limit));
  // A big file's buffer in huge pages: one fault per 2 MiB instead of per 4 KiB as it is filled.
  out.reserve(first);
  AdviseHugePages(out.data(), out.capacity());
  out.resize(first);
  std::size_t len = 0;
  while (len < limit) {
    if (len == out.size()) {
      out.resize(static_cast<std::size_t>(
          std::min<std::uint64_t>(limit, std::max<std::uint64_t>(2 * out.size(), 4096))));
    }
    const ssize_t r = ::read(fd, out.data() + len, out.size() - len);
    if (r < 0) {
      if (errno == EINTR) continue;
      const int err = errno;
      ::close(fd);
      throw Error(path, "read failed: " + Errno(err));
    }
    if (r == 0) break;
    len += static_cast<std::size_t>(r);
  }
  out.resize(len);
  return out;
}

}  // namespace

std::string ResolveWriteTarget(const std::string& path) {
  std::string p = path;
  for (int hops = 0; hops < 40; ++hops) {
    struct stat st {};
    if (::lstat(p.c_str(), &st) != 0 || !S_ISLNK(st.st_mode)) return p;
    std::vector<char> buf(static_cast<std::size_t>(PATH_MAX) + 1);
    const ssize_t n = ::readlink(p.c_str(), buf.data(), buf.size() - 1);
    if (n < 0) throw Error(path, "cannot read the symbolic link: " + Errno(errno));
    std::string link(buf.data(), static_cast<std::size_t>(n));
    p = link.starts_with("/") ? link : DirectoryOf(p) + "/" + link;
  }
  throw Error(path, "too many levels of symbolic links");
}

namespace {

// The permission bits the replacement gets: the old file's, or what a new file would get.
mode_t CheckReplaceableTarget(const std::string& path, const std::string& target) {
  struct stat old {};
  if (::stat(target.c_str(), &old) != 0) {
    const mode_t mask = ::umask(0);
    ::umask(mask);
    return 0666 & ~mask;
  }
  if (!S_ISREG(old.st_mode)) {
    throw Error(path,
                std::string("is ") + KindOf(old.st_mode) + ": refusing to replace it with a regular file");
  }
  // Root may write anything; a file nobody may write is still not to be replaced.
  const bool writable = ::geteuid() == 0 ? (old.st_mode & 0222) != 0 : ::access(target.c_str(), W_OK) == 0;
  if (!writable) {
    char octal[8];
    std::snprintf(octal, sizeof octal, "%04o", static_cast<unsigned>(old.st_mode & 07777));
    throw Error(path,
                std::string("is read-only (mode ") + octal + "): refusing to replace it; chmod u+w it first");
  }
  return old.st_mode & 07777;
}

}  // namespace

void RequireReplaceable(const std::string& path) { CheckReplaceableTarget(path, ResolveWriteTarget(path)); }

namespace {

// A written temporary file not yet renamed over its target.
struct PreparedTemp {
  std::string path, target, dir, tmp;
  std::unique_ptr<TempRegistration> registered;
};

// Writes `write`'s output to a temporary file beside `path`'s target, with the target's permission
// bits; fsyncs it when `sync`. Throws (the temporary file removed) as WriteFileAtomically does.
PreparedTemp PrepareTemp(const std::string& path, const std::function<void(std::ostream&)>& write,
                         bool sync) {
  PreparedTemp p;
  p.path = path;
  p.target = ResolveWriteTarget(path);
  p.dir = DirectoryOf(p.target);
  const std::string base = BaseOf(p.target);
  const mode_t mode = CheckReplaceableTarget(path, p.target);
  SweepStaleTemps(p.dir, base);
  InstallCleanupHandlers();
  std::string tmpl = p.dir + "/." + base + ".tmp." + std::to_string(::getpid()) + ".XXXXXX";
  std::vector<char> name(tmpl.begin(), tmpl.end());
  name.push_back('\0');
  // The clean-up signals held off from the temporary file's creation to its registration: one
  // landing in between would leave the file behind (it is delivered once the handler knows it).
  struct HeldSignals {
    sigset_t before;
    HeldSignals() {
      sigset_t cleanup;
      sigemptyset(&cleanup);
      for (int sig : kCleanupSignals) sigaddset(&cleanup, sig);
      ::pthread_sigmask(SIG_BLOCK, &cleanup, &before);
    }
    ~HeldSignals() { ::pthread_sigmask(SIG_SETMASK, &before, nullptr); }
  };
  std::optional<HeldSignals> held(std::in_place);
  const int fd = ::mkstemp(name.data());
  if (fd < 0) throw Error(path, "cannot create a temporary file in " + p.dir + ": " + Errno(errno));
  p.tmp = name.data();
  p.registered = std::make_unique<TempRegistration>(p.tmp);
  held.reset();
  auto fail = [&](const std::string& what, int err) {
    ::close(fd);
    ::unlink(p.tmp.c_str());
    throw Error(path, what + (err ? ": " + Errno(err) : std::string()));
  };
  {
    FdStreamBuf buf(fd);
    std::ostream out(&buf);
    try {
      write(out);
    } catch (...) {
      ::close(fd);
      ::unlink(p.tmp.c_str());
      throw;
    }
    out.flush();
    if (!buf.Flush() || !out) fail("write failed", buf.error());
  }
  if (::fchmod(fd, mode) != 0) fail("cannot set permissions", errno);
  if (sync && ::fsync(fd) != 0) fail("fsync failed", errno);
  if (::close(fd) != 0) {
    const int err = errno;
    ::unlink(p.tmp.c_str());
    throw Error(path, "close failed: " + Errno(err));
  }
  return p;
}

// Renames a prepared file over its target (the temporary file removed when it cannot).
void InstallTemp(const PreparedTemp& p) {
  if (::rename(p.tmp.c_str(), p.target.c_str()) != 0) {
    const int err = errno;
    ::unlink(p.tmp.c_str());
    throw Error(p.path, "cannot replace the file: " + Errno(err));
  }
}

void SyncFolder(const std::string& dir) {
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd >= 0) {
    ::fsync(dfd);  // best effort: the rename is durable once the folder is synced
    ::close(dfd);
  }
}

}  // namespace

void WriteFileAtomically(const std::string& path, const std::function<void(std::ostream&)>& write) {
  const PreparedTemp p = PrepareTemp(path, write, /*sync=*/true);
  InstallTemp(p);
  SyncFolder(p.dir);
}

struct AtomicFileBatch::Pending {
  std::vector<PreparedTemp> files;
};

AtomicFileBatch::AtomicFileBatch() : pending_(std::make_unique<Pending>()) {}

AtomicFileBatch::~AtomicFileBatch() {
  for (const PreparedTemp& p : pending_->files) ::unlink(p.tmp.c_str());
}

void RefuseLinkInFolder(const std::string& path) {
  struct stat st {};
  if (::lstat(path.c_str(), &st) == 0 && S_ISLNK(st.st_mode))
    throw Error(path,
                "is a symbolic link in the output folder: refused (it would write where the link points)");
}

void WriteIntoFolderAtomically(const std::string& folder, const std::string& name, std::string_view content) {
  const std::string path = folder.empty() ? name : folder + "/" + name;
  RefuseLinkInFolder(path);
  WriteFileAtomically(path, content);
}

void AtomicFileBatch::Write(const std::string& path, std::string_view content) {
  // The batch writes a folder of files named by the input (topics, message types): a symbolic link
  // planted among them would be followed to any file the user may write (issue 34). Refused here,
  // where WriteFileAtomically follows a link the user made to their own vehicle file.
  RefuseLinkInFolder(path);
  if (pending_->files.size() >= kBatch) Commit();
  pending_->files.push_back(PrepareTemp(
      path,
      [&](std::ostream& out) { out.write(content.data(), static_cast<std::streamsize>(content.size())); },
      /*sync=*/false));
}

void AtomicFileBatch::Commit() {
  std::vector<PreparedTemp>& files = pending_->files;
  if (files.empty()) return;
  // The temporary files' data durable at once (one syncfs of their filesystem; each file's own
  // fsync where that fails), then each renamed over its target and each folder synced.
  const int dfd = ::open(files.front().dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  const bool synced = dfd >= 0 && ::syncfs(dfd) == 0;
  if (dfd >= 0) ::close(dfd);
  for (std::size_t i = 0; i < files.size(); ++i) {
    if (!synced) {
      const int fd = ::open(files[i].tmp.c_str(), O_RDONLY | O_CLOEXEC);
      const bool ok = fd >= 0 && ::fsync(fd) == 0;
      const int err = errno;
      if (fd >= 0) ::close(fd);
      if (!ok) {
        for (std::size_t j = i; j < files.size(); ++j) ::unlink(files[j].tmp.c_str());
        const std::string path = files[i].path;
        files.clear();
        throw Error(path, "fsync failed: " + Errno(err));
      }
    }
  }
  std::vector<std::string> dirs;
  for (std::size_t i = 0; i < files.size(); ++i) {
    try {
      InstallTemp(files[i]);
    } catch (...) {
      for (std::size_t j = i + 1; j < files.size(); ++j) ::unlink(files[j].tmp.c_str());
      files.clear();
      throw;
    }
    if (std::find(dirs.begin(), dirs.end(), files[i].dir) == dirs.end()) dirs.push_back(files[i].dir);
  }
  files.clear();
  for (const std::string& d : dirs) SyncFolder(d);
}

void WriteFileAtomically(const std::string& path, std::string_view content) {
  WriteFileAtomically(path, [&](std::ostream& out) {
    out.write(content.data(), static_cast<std::streamsize>(content.size()));
  });
}

std::string ReadWholeFile(const std::string& path, std::uint64_t max_bytes) {
  std::uint64_t size = 0;
  const int fd = OpenRegular(path, &size);
  if (size > max_bytes) {
    ::close(fd);
    throw Error(path, "is " + std::to_string(size) + " bytes, more than the " + std::to_string(max_bytes) +
                          " this kind of file may have");
  }
  const std::uint64_t limit =
      max_bytes == std::numeric_limits<std::uint64_t>::max() ? max_bytes : max_bytes + 1;
  std::string out;
  try {
    out = ReadUpTo(fd, path, size, limit);
  } catch (const std::bad_alloc&) {
    ::close(fd);
    ThrowOutOfMemory(path);
  }
  ::close(fd);
  if (out.size() > max_bytes) {
    throw Error(path, "grew past " + std::to_string(max_bytes) + " bytes while it was read");
  }
  return out;
}

FileReader::FileReader(const std::string& path) : path_(path) { fd_ = OpenRegular(path, &size_); }

FileReader::~FileReader() {
  if (fd_ >= 0) ::close(fd_);
}

std::size_t FileReader::Read(char* out, std::size_t n) {
  for (;;) {
    const ssize_t r = ::read(fd_, out, n);
    if (r >= 0) return static_cast<std::size_t>(r);
    if (errno != EINTR) throw Error(path_, "read failed: " + Errno(errno));
  }
}

std::string ReadFileHead(const std::string& path, std::size_t n) {
  std::uint64_t size = 0;
  const int fd = OpenRegular(path, &size);
  std::string out = ReadUpTo(fd, path, n, n);
  ::close(fd);
  return out;
}

FileLock::FileLock(const std::string& path) {
  const std::string target = ResolveWriteTarget(path);
  CheckReplaceableTarget(path, target);  // no lock file beside what will not be written
  const std::string lock = DirectoryOf(target) + "/." + BaseOf(target) + ".lock";
  fd_ = ::open(lock.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0666);
  if (fd_ < 0) throw Error(path, "cannot create the lock file " + lock + ": " + Errno(errno));
  while (::flock(fd_, LOCK_EX) != 0) {
    if (errno == EINTR) continue;
    const int err = errno;
    ::close(fd_);
    fd_ = -1;
    throw Error(path, "cannot lock " + lock + ": " + Errno(err));
  }
}

FileLock::~FileLock() {
  if (fd_ >= 0) ::close(fd_);  // closing releases the flock
}

}  // namespace crossid
