// Atomic file replacement: write to a temporary file in the destination's folder, fsync it,
// rename it over the destination, fsync the folder. A reader sees either the old file or the
// new one, never a half-written one; a failure at any step leaves the old file byte for byte
// and removes the temporary file.
#pragma once

#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <ostream>
#include <string>
#include <string_view>

namespace crossid {

/// Calls `write(out)` with a stream on a temporary file next to `path`, then atomically
/// replaces `path` with it. If `write` throws, or any I/O step fails, `path` is untouched,
/// the temporary file is removed and the exception (or a crossid::Error naming `path`)
/// propagates.
///
/// What is replaced: a symbolic link is followed to the file it names (the link stays a link);
/// an existing target must be a regular file the user may write (a FIFO, a device, a folder
/// or a read-only file is refused, naming it); its permission bits are kept. The temporary
/// file is `.NAME.tmp.PID.XXXXXX`: SIGINT, SIGTERM and SIGHUP during the write remove it
/// before the process ends, and a later write sweeps those a killed process left behind.
void WriteFileAtomically(const std::string& path, const std::function<void(std::ostream&)>& write);

/// Many files replaced as WriteFileAtomically replaces one (a folder of CSV files: `ulog --csv`,
/// `dataflash --csv`), with one sync for all instead of one each: every Write writes its temporary
/// file, Commit syncs their filesystem once (syncfs; each file's fsync where that fails), renames
/// each over its target and syncs each folder. A reader sees each target old or new, never half
/// written; temporary files not committed (an exception, the batch destroyed) are removed. At most
/// kBatch are pending (a Write beyond commits them first). A target that is a symbolic link is refused
/// (the folder's names come from the input: a planted link must not be followed).
class AtomicFileBatch {
 public:
  static constexpr std::size_t kBatch = 48;
  AtomicFileBatch();
  ~AtomicFileBatch();
  AtomicFileBatch(const AtomicFileBatch&) = delete;
  AtomicFileBatch& operator=(const AtomicFileBatch&) = delete;
  void Write(const std::string& path, std::string_view content);
  void Commit();

 private:
  struct Pending;
  std::unique_ptr<Pending> pending_;
};

/// Throws the crossid::Error WriteFileAtomically would throw for a target it may not replace
/// (not a regular file, read-only), before any work is done.
void RequireReplaceable(const std::string& path);

/// Convenience overload for content already in memory.
void WriteFileAtomically(const std::string& path, std::string_view content);

/// `folder/name` written as WriteFileAtomically writes it, for the files crossid writes into an output
/// folder (--report DIR, --plot DIR): a symbolic link at that name is refused, not followed (a link
/// planted in a shared folder must not redirect the write; issue 34). The atomic rename gives the
/// file a new inode, so a hard link to the old one keeps the old content (docs/architecture.md).
void WriteIntoFolderAtomically(const std::string& folder, const std::string& name, std::string_view content);
/// Throws crossid::Error naming `path` when it is a symbolic link (a file of an output folder).
void RefuseLinkInFolder(const std::string& path);

/// Reads a whole file; throws crossid::Error naming the file when it cannot, when it is not a
/// regular file (a FIFO, a device such as /dev/zero, a folder) or when it is larger than
/// `max_bytes` (the message says how large it is and what the limit is).
std::string ReadWholeFile(const std::string& path,
                          std::uint64_t max_bytes = std::numeric_limits<std::uint64_t>::max());

/// A regular file opened for reading in pieces (a reader that streams): checked as ReadWholeFile
/// checks it, errors naming the file.
class FileReader {
 public:
  explicit FileReader(const std::string& path);
  ~FileReader();
  FileReader(const FileReader&) = delete;
  FileReader& operator=(const FileReader&) = delete;
  /// Up to `n` bytes into `out`; 0 at the end of the file.
  std::size_t Read(char* out, std::size_t n);
  std::uint64_t size() const { return size_; }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
  int fd_ = -1;
  std::uint64_t size_ = 0;
};

/// The first `n` bytes of a regular file (fewer when it is shorter), checked as ReadWholeFile
/// checks it: a reader checks a magic number before it reads on.
std::string ReadFileHead(const std::string& path, std::size_t n);

/// The path a write to `path` replaces: `path` itself, or, for a symbolic link, the file it
/// finally names (relative links resolved against their own folder).
std::string ResolveWriteTarget(const std::string& path);

/// An exclusive advisory lock (flock) on `.NAME.lock` beside the file a write to `path`
/// replaces, held for the object's lifetime: read-merge-replace cycles of several processes on
/// one file serialise, so none loses another's update. The lock file is left in place (removing
/// it would let two processes lock two different files).
class FileLock {
 public:
  explicit FileLock(const std::string& path);
  ~FileLock();
  FileLock(const FileLock&) = delete;
  FileLock& operator=(const FileLock&) = delete;

 private:
  int fd_ = -1;
};

}  // namespace crossid
