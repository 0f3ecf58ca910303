// Temporary files for tests: a path unique to this process and the running test, a scratch
// directory removed with its contents when it goes out of scope, and whole-file read and write.
//   const std::string report = testing::TempPath("report.json");
//   testing::TempDir dir;  // dir.Path("ca.pem")
#pragma once

#include <stdlib.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

namespace rapidplan::testing {

// The running test's full name with '/' (parameterized tests) made safe for a file name.
inline std::string CurrentTestFileName() {
  const ::testing::TestInfo* test = ::testing::UnitTest::GetInstance()->current_test_info();
  std::string name = test ? std::string(test->test_suite_name()) + "." + test->name() : "no-test";
  for (char& c : name) {
    if (c == '/') c = '_';
  }
  return name;
}

// ::testing::TempDir()/rapidplan-PID-SUITE.TEST-name: tests run in parallel (ctest -j) and in
// one process do not share it.
inline std::string TempPath(const std::string& name) {
  return ::testing::TempDir() + "rapidplan-" + std::to_string(getpid()) + "-" +
         CurrentTestFileName() + "-" + name;
}

// The whole file as bytes; empty when it cannot be read.
inline std::string ReadFile(const std::string& path) {
  std::ifstream file(path, std::ios::binary);
  std::stringstream bytes;
  bytes << file.rdbuf();
  return bytes.str();
}

// Replaces the file with `bytes`; false when it cannot be written.
inline bool WriteFile(const std::string& path, const std::string& bytes) {
  std::ofstream file(path, std::ios::binary | std::ios::trunc);
  file << bytes;
  return static_cast<bool>(file);
}

// A fresh directory under ::testing::TempDir(), removed with everything in it on destruction.
class TempDir {
 public:
  TempDir() {
    std::string pattern = TempPath("XXXXXX");
    if (mkdtemp(pattern.data()) != nullptr) path_ = pattern;
  }
  ~TempDir() {
    std::error_code ignored;
    if (!path_.empty()) std::filesystem::remove_all(path_, ignored);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;

  // False when the directory could not be made (path() is then empty).
  bool ok() const { return !path_.empty(); }
  const std::string& path() const { return path_; }
  // `name` inside the directory.
  std::string Path(const std::string& name) const { return path_ + "/" + name; }

 private:
  std::string path_;
};

}  // namespace rapidplan::testing
