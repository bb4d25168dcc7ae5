// Files for the tests: a fresh temporary folder per test (TempDir, and the TempDirTest fixture),
// reading a whole file and writing one byte for byte.
#pragma once

#include <gtest/gtest.h>
#include <stdlib.h>

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

namespace magcal::test {

namespace fs = std::filesystem;

/// The whole file, byte for byte ("" when it cannot be opened).
inline std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

/// Writes `text` byte for byte to `p` (replacing it) and returns `p`.
inline fs::path write_file(const fs::path& p, std::string_view text) {
  std::ofstream out(p, std::ios::binary);
  out.write(text.data(), static_cast<std::streamsize>(text.size()));
  out.close();
  EXPECT_TRUE(out) << "cannot write " << p;
  return p;
}

/// A fresh, empty folder under the system's temporary folder (magcal_LABEL_XXXXXX, unique even
/// between concurrent test processes), removed with everything in it when the object goes.
class TempDir {
 public:
  explicit TempDir(std::string_view label = "test") {
    std::string name = "magcal_";
    for (const char c : label) name += std::isalnum(static_cast<unsigned char>(c)) != 0 ? c : '_';
    std::string templ = (fs::temp_directory_path() / (name + "_XXXXXX")).string();
    if (::mkdtemp(templ.data()) == nullptr)
      throw std::runtime_error("cannot create a temporary folder " + templ);
    dir_ = templ;
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;

  const fs::path& dir() const { return dir_; }
  /// The path of `name` in the folder (the file need not exist).
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  /// Writes `text` to `name` in the folder; returns its path.
  fs::path write(const std::string& name, std::string_view text) const {
    return write_file(dir_ / name, text);
  }
  /// The names in the folder, sorted (to check what a run left behind).
  std::vector<std::string> entries() const {
    std::vector<std::string> names;
    for (const auto& e : fs::directory_iterator(dir_))
      names.push_back(e.path().filename().string());
    std::sort(names.begin(), names.end());
    return names;
  }

 private:
  fs::path dir_;
};

/// A fixture whose every test runs with its own fresh TempDir, named after the test; dir_ is its
/// path.
class TempDirTest : public ::testing::Test {
 protected:
  void SetUp() override {
    tmp_.emplace(::testing::UnitTest::GetInstance()->current_test_info()->name());
    dir_ = tmp_->dir();
  }
  void TearDown() override { tmp_.reset(); }

  std::string path(const std::string& name) const { return tmp_->path(name); }
  fs::path write(const std::string& name, std::string_view text) const {
    return tmp_->write(name, text);
  }
  std::vector<std::string> entries() const { return tmp_->entries(); }

  fs::path dir_;

 private:
  std::optional<TempDir> tmp_;
};

}  // namespace magcal::test
