#include "common/atomic_file.h"

#include <dirent.h>
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <stdexcept>

#include "common/error.h"
#include "test_util.h"

namespace crossid {
namespace {

int CountEntries(const std::string& dir) {
  int n = 0;
  DIR* d = ::opendir(dir.c_str());
  while (dirent* e = ::readdir(d)) {
    if (std::string(e->d_name) != "." && std::string(e->d_name) != "..") ++n;
  }
  ::closedir(d);
  return n;
}

// Many files with one sync: every one replaced, more than a batch's worth committed in chunks, no
// temporary file left; a failing Write leaves the uncommitted ones unwritten and no temporary file.
TEST(AtomicFileBatch, ReplacesEveryFileAndLeavesNoTemporaryOne) {
  test::TempDir dir;
  const std::size_t n = 2 * AtomicFileBatch::kBatch + 5;
  WriteFileAtomically(dir.File("f7.csv"), "old");
  {
    AtomicFileBatch batch;
    for (std::size_t i = 0; i < n; ++i) batch.Write(dir.File(fmt::format("f{}.csv", i)), std::to_string(i));
    batch.Commit();
  }
  for (std::size_t i = 0; i < n; ++i)
    EXPECT_EQ(test::ReadText(dir.File(fmt::format("f{}.csv", i))), std::to_string(i));
  std::size_t entries = 0, temps = 0;
  DIR* d = ::opendir(dir.path().c_str());
  while (const dirent* e = ::readdir(d)) {
    const std::string name = e->d_name;
    if (name == "." || name == "..") continue;
    ++entries;
    if (name.find(".tmp.") != std::string::npos) ++temps;
  }
  ::closedir(d);
  EXPECT_EQ(entries, n);
  EXPECT_EQ(temps, 0u);
  ::mkdir(dir.File("sub").c_str(), 0755);
  {
    AtomicFileBatch batch;
    batch.Write(dir.File("g.csv"), "g");
    EXPECT_THROW(batch.Write(dir.File("sub"), "a folder is not replaced"), Error);
  }  // destroyed uncommitted: g.csv not written, its temporary file removed
  EXPECT_FALSE(test::ReadText(dir.File("g.csv")).size());
  d = ::opendir(dir.path().c_str());
  temps = 0;
  while (const dirent* e = ::readdir(d))
    if (std::string(e->d_name).find(".tmp.") != std::string::npos) ++temps;
  ::closedir(d);
  EXPECT_EQ(temps, 0u);
}

TEST(AtomicFile, ReplacesContent) {
  test::TempDir dir;
  const std::string p = dir.File("a.txt");
  WriteFileAtomically(p, std::string_view("first"));
  WriteFileAtomically(p, std::string_view("second"));
  EXPECT_EQ(test::ReadText(p), "second");
  EXPECT_EQ(CountEntries(dir.path()), 1);
}

TEST(AtomicFile, FailedWriteLeavesTheOldFileByteForByte) {
  test::TempDir dir;
  const std::string p = dir.File("vehicle.yaml");
  const std::string old = "format: crossid-params/1\nvehicle: {mass: 1.37}\n";
  test::WriteText(p, old);
  ::chmod(p.c_str(), 0640);
  EXPECT_THROW(WriteFileAtomically(p,
                                   [](std::ostream& out) {
                                     out << "half a file";
                                     throw std::runtime_error("disk on fire");
                                   }),
               std::runtime_error);
  EXPECT_EQ(test::ReadText(p), old);
  EXPECT_EQ(CountEntries(dir.path()), 1);  // no temporary file left behind
  // Permission bits survive a successful replacement.
  WriteFileAtomically(p, std::string_view("new"));
  struct stat st {};
  ::stat(p.c_str(), &st);
  EXPECT_EQ(st.st_mode & 0777, 0640u);
}

TEST(AtomicFile, MissingFolderIsAnErrorNamingTheFile) {
  test::TempDir dir;
  const std::string p = dir.File("nope/x.yaml");
  try {
    WriteFileAtomically(p, std::string_view("x"));
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(e.file(), p);
    EXPECT_NE(std::string(e.what()).find("cannot create a temporary file"), std::string::npos);
  }
}

TEST(AtomicFile, WriteToAFullDeviceFails) {
  // /dev/full cannot be the target of a rename, but a failing stream is: the writer reports it.
  test::TempDir dir;
  const std::string p = dir.File("x");
  EXPECT_THROW(WriteFileAtomically(p, [](std::ostream& out) { out.setstate(std::ios::badbit); }), Error);
  EXPECT_EQ(CountEntries(dir.path()), 0);
}

}  // namespace
}  // namespace crossid
