// The fuzz targets' input as a file: a memfd opened through /proc/self/fd, so that the readers
// under test open a path as they do in use, and nothing touches the disk.
#pragma once

#include <sys/mman.h>
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

namespace magcal::fuzz {

/// The path of the process's one input file ("/proc/self/fd/N").
inline const std::string& input_path() {
  static const std::string path = [] {
    const int fd = ::memfd_create("magcal-fuzz", 0);
    if (fd < 0) {
      std::perror("memfd_create");
      std::abort();
    }
    return "/proc/self/fd/" + std::to_string(fd);
  }();
  return path;
}

/// Replaces the input file's content with the `size` bytes at `data`.
inline void set_input(const std::uint8_t* data, std::size_t size) {
  static const int fd = std::stoi(input_path().substr(14));
  if (::ftruncate(fd, 0) != 0) std::abort();
  std::size_t done = 0;
  while (done < size) {
    const ssize_t n = ::pwrite(fd, data + done, size - done, static_cast<off_t>(done));
    if (n <= 0) std::abort();
    done += static_cast<std::size_t>(n);
  }
}

}  // namespace magcal::fuzz
