// Tests of magcal::io::write_file_atomically and AtomicFileWriter.
#include "magcal/io/atomic_file.hpp"

#include <gtest/gtest.h>
#include <sys/stat.h>

#include <cstdio>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include "../support/files.hpp"

namespace {

namespace fs = std::filesystem;
using magcal::io::AtomicFileWriter;
using magcal::io::write_file_atomically;
using magcal::test::slurp;

/// A fresh, empty folder for each test (entries() lists it), removed afterwards.
class AtomicFile : public magcal::test::TempDirTest {
 protected:
  // path(NAME) under another name: the tests' own variables are called path.
  std::string file(const std::string& name) const { return path(name); }
  bool has_temporaries() const {
    for (const auto& n : entries())
      if (n.find(".tmp-") != std::string::npos) return true;
    return false;
  }
};

TEST_F(AtomicFile, WritesAndReadsBack) {
  const std::string path = file("cal.json");
  write_file_atomically(path, "{\"a\": 1}\n");
  EXPECT_EQ(slurp(path), "{\"a\": 1}\n");
  // Binary contents, embedded NUL, and replacing an existing file.
  const std::string binary("x\0y\r\n\xff", 6);
  write_file_atomically(path, binary);
  EXPECT_EQ(slurp(path), binary);
  write_file_atomically(path, "");
  EXPECT_TRUE(fs::exists(path));
  EXPECT_EQ(fs::file_size(path), 0u);
  EXPECT_EQ(entries(), std::vector<std::string>{"cal.json"});
}

TEST_F(AtomicFile, NewFileFollowsTheUmaskAndReplacementKeepsTheMode) {
  const mode_t mask = ::umask(022);
  ::umask(mask);
  const std::string path = file("new.txt");
  write_file_atomically(path, "1");
  struct stat st {};
  ASSERT_EQ(::stat(path.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0666 & ~mask);  // not mkstemp's 0600

  ASSERT_EQ(::chmod(path.c_str(), 0600), 0);
  write_file_atomically(path, "2");
  ASSERT_EQ(::stat(path.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0600u);
  EXPECT_EQ(slurp(path), "2");
}

TEST_F(AtomicFile, MissingFolderThrowsWithPathAndReason) {
  const std::string path = file("no_such_folder/cal.json");
  try {
    write_file_atomically(path, "data");
    FAIL() << "no exception";
  } catch (const std::runtime_error& e) {
    EXPECT_EQ(std::string(e.what()), "cannot write '" + path +
                                         "': No such file or directory; check that the folder "
                                         "exists and is writable");
  }
  EXPECT_TRUE(entries().empty());
  EXPECT_THROW(AtomicFileWriter{path}, std::runtime_error);
  EXPECT_TRUE(entries().empty());
}

TEST_F(AtomicFile, FailedRenameRemovesTheTemporary) {
  // The target is a folder: the temporary is written, the rename fails.
  const std::string path = file("out");
  fs::create_directory(path);
  try {
    write_file_atomically(path, "data");
    FAIL() << "no exception";
  } catch (const std::runtime_error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("cannot write '" + path + "': "), std::string::npos) << m;
  }
  EXPECT_FALSE(has_temporaries());
  EXPECT_TRUE(fs::is_directory(path));
  EXPECT_EQ(entries(), std::vector<std::string>{"out"});
}

TEST_F(AtomicFile, WriterWithoutCommitLeavesTheOldFile) {
  const std::string path = file("samples.csv");
  write_file_atomically(path, "old contents\n");
  {
    AtomicFileWriter w(path);
    ASSERT_NE(w.stream(), nullptr);
    EXPECT_EQ(w.path(), path);
    EXPECT_EQ(w.temporary_path().rfind(path + ".tmp-", 0), 0u) << w.temporary_path();
    for (int i = 0; i < 100000; ++i) std::fprintf(w.stream(), "%d,1.5,2.5,3.5\n", i);
    EXPECT_TRUE(has_temporaries());
    EXPECT_EQ(slurp(path), "old contents\n");
  }
  EXPECT_EQ(slurp(path), "old contents\n");
  EXPECT_FALSE(has_temporaries());
  EXPECT_EQ(entries(), std::vector<std::string>{"samples.csv"});

  // An exception thrown while writing has the same effect.
  try {
    AtomicFileWriter w(path);
    std::fputs("partial", w.stream());
    throw std::runtime_error("row 7 is bad");
  } catch (const std::runtime_error&) {
  }
  EXPECT_EQ(slurp(path), "old contents\n");
  EXPECT_FALSE(has_temporaries());

  // No old file: nothing is created.
  { AtomicFileWriter w(file("never.csv")); }
  EXPECT_FALSE(fs::exists(file("never.csv")));
  EXPECT_FALSE(has_temporaries());
}

TEST_F(AtomicFile, CommitReplacesTheOldContents) {
  const std::string path = file("samples.csv");
  write_file_atomically(path, "old contents\n");
  std::string expected;
  {
    AtomicFileWriter w(path);
    for (int i = 0; i < 100000; ++i) {
      std::fprintf(w.stream(), "%d,1.5,2.5,3.5\n", i);
      expected += std::to_string(i) + ",1.5,2.5,3.5\n";
    }
    w.commit();
    EXPECT_EQ(w.stream(), nullptr);
    EXPECT_EQ(w.temporary_path(), "");
    EXPECT_THROW(w.commit(), std::logic_error);
  }
  EXPECT_EQ(slurp(path), expected);
  EXPECT_EQ(entries(), std::vector<std::string>{"samples.csv"});
}

TEST_F(AtomicFile, WritesARelativePathInTheCurrentFolder) {
  const fs::path cwd = fs::current_path();
  fs::current_path(dir_);
  write_file_atomically("plain.txt", "here");
  fs::current_path(cwd);
  EXPECT_EQ(slurp(file("plain.txt")), "here");
  EXPECT_FALSE(has_temporaries());
}

}  // namespace
