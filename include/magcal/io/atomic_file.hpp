// magcal/io/atomic_file.hpp - write an output file so that readers see the old or the new
// contents, never a half-written file.
//
// Both forms write a temporary file next to the target (path + ".tmp-XXXXXX", made by mkstemp),
// flush and fsync it, then rename it over the target (and fsync the folder, best effort). On any
// failure the temporary is removed and the previous file at `path` is left untouched.
//
// The new file gets the permission bits of the file it replaces, or 0666 less the umask when there
// is none. If `path` is a symbolic link, the link itself is replaced (rename semantics). POSIX
// only.
#pragma once

#include <cstdio>
#include <string>
#include <string_view>

namespace magcal::io {

/// Writes `contents` to `path` atomically. Throws std::runtime_error naming the path and the
/// system's reason, e.g. "cannot write 'out/cal.json': No such file or directory; check that the
/// folder exists and is writable".
void write_file_atomically(const std::string& path, std::string_view contents);

/// Streaming form for large outputs: write through stream(), then commit(). Destroying the writer
/// without commit() (an exception, an early return) removes the temporary and leaves `path` as it
/// was.
class AtomicFileWriter {
 public:
  /// Creates the temporary. Throws std::runtime_error (as write_file_atomically) if it cannot.
  explicit AtomicFileWriter(const std::string& path);
  /// Removes the temporary unless commit() succeeded. Never throws.
  ~AtomicFileWriter();

  AtomicFileWriter(const AtomicFileWriter&) = delete;
  AtomicFileWriter& operator=(const AtomicFileWriter&) = delete;
  AtomicFileWriter(AtomicFileWriter&&) = delete;
  AtomicFileWriter& operator=(AtomicFileWriter&&) = delete;

  /// The temporary file, open for binary writing. Do not fclose it. nullptr after commit().
  std::FILE* stream() noexcept { return fp_; }

  /// Flushes, fsyncs, closes and renames the temporary over the target. Throws std::runtime_error
  /// (after removing the temporary) if any step fails, including an earlier failed write to
  /// stream(); `path` is then untouched. Call at most once.
  void commit();

  /// The target path.
  const std::string& path() const noexcept { return path_; }
  /// The temporary's path ("" after commit()).
  const std::string& temporary_path() const noexcept { return temp_path_; }

 private:
  [[noreturn]] void fail(int error);
  void discard() noexcept;

  std::string path_;
  std::string temp_path_;
  std::FILE* fp_ = nullptr;
};

}  // namespace magcal::io
