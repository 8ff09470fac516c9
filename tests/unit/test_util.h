// Small helpers shared by the unit tests.
#pragma once

#include <unistd.h>

#include <cstdlib>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

namespace crossid::test {

/// The folder of third-party logs and reference tools beside the repository (`../shared`), or
/// `$CROSSID_SHARED_DIR` when that is set. Every test that reads it skips when a file is absent;
/// scripts/test.sh runs them once more with the variable pointing at a missing folder, so that a
/// clone without `../shared` (every user's) is what CI runs too.
inline std::string SharedDir() {
  const char* env = std::getenv("CROSSID_SHARED_DIR");
  if (env && *env) return env;
#ifdef CROSSID_SOURCE_DIR
  return std::string(CROSSID_SOURCE_DIR) + "/../shared";
#else
  return "../shared";
#endif
}

/// A fresh folder under $TMPDIR, removed with everything in it at destruction.
class TempDir {
 public:
  TempDir() {
    const char* base = std::getenv("TMPDIR");
    std::string tmpl = std::string(base && *base ? base : "/tmp") + "/crossid-test-XXXXXX";
    path_ = ::mkdtemp(tmpl.data());
  }
  ~TempDir() { std::system(("rm -rf '" + path_ + "'").c_str()); }
  const std::string& path() const { return path_; }
  std::string File(const std::string& name) const { return path_ + "/" + name; }

 private:
  std::string path_;
};

inline void WriteText(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
}

inline std::string ReadText(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

/// A reference-value fixture (tests/fixtures/*.txt, written by a scripts/make-*-fixtures.py with
/// SciPy): lines "NAME COUNT v1 v2 ...", '#' lines ignored; empty when the file is missing.
inline std::map<std::string, std::vector<double>> LoadFixture(const std::string& path) {
  std::map<std::string, std::vector<double>> m;
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream ss(line);
    std::string name;
    std::size_t n = 0;
    ss >> name >> n;
    std::vector<double> v(n);
    for (auto& x : v) ss >> x;
    m[name] = v;
  }
  return m;
}

}  // namespace crossid::test
