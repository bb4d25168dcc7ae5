// Atomic file replacement: mkstemp next to the target, write, fflush + fsync, rename.
#include "magcal/io/atomic_file.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <vector>

namespace magcal::io {
namespace {

std::string write_error(const std::string& path, int error) {
  std::string_view hint;
  switch (error) {
    case ENOSPC:
#ifdef EDQUOT
    case EDQUOT:
#endif
      hint = "free some disk space or write elsewhere";
      break;
    case EISDIR:
      hint = "it is a folder: name a file instead";
      break;
    case EROFS:
      hint = "the file system is read-only: write elsewhere";
      break;
    default:
      hint = "check that the folder exists and is writable";
      break;
  }
  return fmt::format("cannot write '{}': {}; {}", path, std::strerror(error), hint);
}

/// The process's umask, read without changing it (Linux /proc); 022 where that is unavailable.
mode_t current_umask() {
  std::ifstream status("/proc/self/status");
  std::string line;
  while (std::getline(status, line)) {
    if (line.rfind("Umask:", 0) == 0) {
      try {
        return static_cast<mode_t>(std::stoul(line.substr(6), nullptr, 8));
      } catch (const std::exception&) {
        break;
      }
    }
  }
  return 022;
}

/// fsync of the folder holding `path`, so that the rename itself is durable. Best effort.
void sync_parent_folder(const std::string& path) {
  std::filesystem::path parent = std::filesystem::path(path).parent_path();
  if (parent.empty()) parent = ".";
  const int fd = ::open(parent.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) return;
  (void)::fsync(fd);
  ::close(fd);
}

}  // namespace

AtomicFileWriter::AtomicFileWriter(const std::string& path) : path_(path) {
  std::vector<char> name(path.begin(), path.end());
  const std::string_view suffix = ".tmp-XXXXXX";
  name.insert(name.end(), suffix.begin(), suffix.end());
  name.push_back('\0');
  const int fd = ::mkstemp(name.data());
  if (fd < 0) throw std::runtime_error(write_error(path_, errno));
  temp_path_ = name.data();

  // mkstemp makes the file 0600; give it the mode the target has, or would get from open().
  struct stat st {};
  const mode_t mode = (::stat(path_.c_str(), &st) == 0 && S_ISREG(st.st_mode))
                          ? static_cast<mode_t>(st.st_mode & 07777)
                          : static_cast<mode_t>(0666 & ~current_umask());
  (void)::fchmod(fd, mode);  // on failure the file stays 0600, which is safe

  fp_ = ::fdopen(fd, "wb");
  if (fp_ == nullptr) {
    const int error = errno;
    ::close(fd);
    ::unlink(temp_path_.c_str());
    temp_path_.clear();
    throw std::runtime_error(write_error(path_, error));
  }
}

AtomicFileWriter::~AtomicFileWriter() {
  discard();
}

void AtomicFileWriter::discard() noexcept {
  if (fp_ != nullptr) {
    std::fclose(fp_);
    fp_ = nullptr;
  }
  if (!temp_path_.empty()) {
    ::unlink(temp_path_.c_str());
    temp_path_.clear();
  }
}

void AtomicFileWriter::fail(int error) {
  discard();
  throw std::runtime_error(write_error(path_, error));
}

void AtomicFileWriter::commit() {
  if (fp_ == nullptr)
    throw std::logic_error(
        fmt::format("AtomicFileWriter::commit: '{}' is already committed or failed", path_));
  if (std::fflush(fp_) != 0) fail(errno);
  // A failed fwrite/fprintf earlier leaves the error flag set; its errno is gone by now.
  if (std::ferror(fp_)) fail(EIO);
  if (::fsync(::fileno(fp_)) != 0 && errno != EINVAL && errno != ENOTSUP) fail(errno);
  std::FILE* const fp = fp_;
  fp_ = nullptr;
  if (std::fclose(fp) != 0) fail(errno);
  if (std::rename(temp_path_.c_str(), path_.c_str()) != 0) fail(errno);
  temp_path_.clear();
  sync_parent_folder(path_);
}

void write_file_atomically(const std::string& path, std::string_view contents) {
  AtomicFileWriter writer(path);
  if (!contents.empty() &&
      std::fwrite(contents.data(), 1, contents.size(), writer.stream()) != contents.size())
    throw std::runtime_error(write_error(path, errno));  // ~AtomicFileWriter removes the temporary
  writer.commit();
}

}  // namespace magcal::io
