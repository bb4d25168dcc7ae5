// SampleReader::read_all's fast path: the rest of a regular file, split at line ends into chunks
// parsed on several threads straight into the output (pread, fstat, madvise: POSIX). Every line it
// does not take as a plain data row, comment or blank line, and everything after it, is left to
// next(), so that rows, counts and errors are exactly those of reading row by row.
#include <fmt/format.h>

#include <algorithm>
#include <cerrno>
#include <cstdint>
#include <cstring>
#include <memory>
#include <span>
#include <thread>
#include <utility>

#include "reader_impl.hpp"
#include "row_parser.hpp"

#if __has_include(<unistd.h>) && __has_include(<sys/mman.h>) && __has_include(<sys/stat.h>)
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>
#define MAGCAL_BULK_READER_POSIX 1
#endif

namespace magcal::io {

#ifndef MAGCAL_BULK_READER_POSIX

// Without POSIX file calls read_all() reads row by row.
void SampleReader::Impl::read_bulk(const Sink&, unsigned) {}

#else

namespace {

// Asks for transparent huge pages over the untouched output: tens of megabytes faulted in
// 4 KiB pages cost more than parsing them (MADV_HUGEPAGE is only a hint; without it, or on
// other systems, nothing changes).
void advise_huge_pages(void* data, std::size_t bytes) {
#ifdef MADV_HUGEPAGE
  const std::size_t page = std::size_t{2} << 20;
  const auto first = (reinterpret_cast<std::uintptr_t>(data) + page - 1) & ~(page - 1);
  const auto last = (reinterpret_cast<std::uintptr_t>(data) + bytes) & ~(page - 1);
  if (last > first) ::madvise(reinterpret_cast<void*>(first), last - first, MADV_HUGEPAGE);
#else
  (void)data;
  (void)bytes;
#endif
}

// What one thread found in its chunk [from, to) of the file.
struct Chunk {
  std::size_t from = 0, to = 0;  // file offsets; `to` is just after a '\n' or the file's end
  std::size_t lines = 0;         // lines in the chunk (a last one without '\n' included)
  std::size_t first_line = 0;    // 1-based number of its first line
  std::size_t out = 0;           // index of its first row in this read's rows
  std::size_t rows = 0, blank = 0, comment = 0;
  // The first line the fast path does not take (a bad row, a line longer than the buffer, a
  // read error): it and everything after it are left to next(), which reports it exactly.
  bool stopped = false;
  std::size_t stop_offset = 0, stop_line = 0;
  std::unique_ptr<char[]> buffer;  // the thread's read buffer, for both passes
  std::size_t buffer_size = 0;
  std::vector<double> extra_values;  // the row being parsed: one per distinct extra column
};

// Where the chunk's rows go: each pointer at its first row (null: not wanted).
struct Targets {
  Eigen::Vector3d* mag = nullptr;
  Eigen::Vector3d* accel = nullptr;
  std::size_t* lines = nullptr;
  std::span<double* const> extra;  // one per extra column request
};

// Reads [from, to) of the file in buffer-sized pieces, calling on_line(line) for each line
// (without its '\n'); on_line returns false to stop. Returns false on a read error or a line
// longer than the buffer, with *offset at the line that could not be read.
template <typename OnLine>
bool for_each_line(int fd, std::size_t from, std::size_t to, std::span<char> buffer,
                   std::size_t* offset, OnLine&& on_line) {
  std::size_t pos = from;  // file offset of buffer[0]
  std::size_t filled = 0;
  *offset = from;
  while (pos + filled < to || filled > 0) {
    if (pos + filled < to && filled < buffer.size()) {
      const std::size_t want = std::min(buffer.size() - filled, to - pos - filled);
      const ssize_t got =
          ::pread(fd, buffer.data() + filled, want, static_cast<off_t>(pos + filled));
      if (got <= 0) return false;
      filled += static_cast<std::size_t>(got);
    }
    const bool at_end = pos + filled == to;
    std::size_t b = 0;
    for (;;) {
      const char* start = buffer.data() + b;
      const void* nl = std::memchr(start, '\n', filled - b);
      std::size_t len;
      if (nl) {
        len = static_cast<std::size_t>(static_cast<const char*>(nl) - start);
      } else if (at_end && b < filled) {
        len = filled - b;  // the file's last line, without '\n'
      } else {
        break;
      }
      *offset = pos + b;
      if (!on_line(std::string_view(start, len))) return true;
      b += nl ? len + 1 : len;
    }
    if (b == 0 && !at_end) return false;  // a line longer than the buffer
    std::memmove(buffer.data(), buffer.data() + b, filled - b);
    pos += b;
    filled -= b;
    *offset = pos;
    if (at_end && filled == 0) break;
  }
  *offset = to;
  return true;
}

// Runs task(0 .. t-1), task(0) on this thread.
template <typename Task>
void run_threads(std::size_t t, Task&& task) {
  std::vector<std::thread> workers;
  for (std::size_t k = 1; k < t; ++k) workers.emplace_back(task, k);
  task(std::size_t{0});
  for (auto& w : workers) w.join();
}

// Chunk boundaries for [start, size): just after the first '\n' at or past each even split.
std::vector<Chunk> split_at_lines(int fd, std::size_t start, std::size_t size, std::size_t t) {
  std::vector<Chunk> chunks(t);
  std::vector<char> probe(1 << 16);
  std::size_t from = start;
  for (std::size_t k = 0; k < t; ++k) {
    std::size_t to = size;
    if (k + 1 < t) {
      to = std::max(from, start + (size - start) * (k + 1) / t);
      for (;;) {
        const ssize_t got = ::pread(fd, probe.data(), probe.size(), static_cast<off_t>(to));
        if (got <= 0) {
          to = size;
          break;
        }
        if (const void* nl = std::memchr(probe.data(), '\n', static_cast<std::size_t>(got))) {
          to += static_cast<std::size_t>(static_cast<const char*>(nl) - probe.data()) + 1;
          break;
        }
        to += static_cast<std::size_t>(got);
      }
    }
    chunks[k].from = from;
    chunks[k].to = to;
    from = to;
  }
  return chunks;
}

// Pass 1: the lines of a chunk, so that every chunk knows where its rows and line numbers start.
void count_lines(int fd, Chunk& c) {
  const std::span<char> buffer(c.buffer.get(), c.buffer_size);
  std::size_t pos = c.from;
  char last = '\n';
  while (pos < c.to) {
    const ssize_t got =
        ::pread(fd, buffer.data(), std::min(buffer.size(), c.to - pos), static_cast<off_t>(pos));
    if (got <= 0) break;  // pass 2 stops here too, and next() reports the error
    const auto n = static_cast<std::size_t>(got);
    c.lines += static_cast<std::size_t>(std::count(buffer.begin(), buffer.begin() + n, '\n'));
    last = buffer[n - 1];
    pos += n;
  }
  if (last != '\n' && pos > c.from) ++c.lines;
}

// Moves rows [from, from + n) of v (counted from `start`) down to `to`.
template <typename V>
void move_down(V& v, std::size_t start, std::size_t from, std::size_t to, std::size_t n) {
  const auto b = v.begin() + static_cast<std::ptrdiff_t>(start);
  std::copy(b + static_cast<std::ptrdiff_t>(from), b + static_cast<std::ptrdiff_t>(from + n),
            b + static_cast<std::ptrdiff_t>(to));
}

}  // namespace

// The parts of the bulk read that use the reader's state.
struct SampleReader::Impl::Bulk {
  // Pass 2: parses chunk c into its targets (rows 0 .. c.lines of the chunk).
  template <char Sep, bool Extras>
  static void parse_chunk(const Impl& r, int fd, Chunk& c, const Targets& to) {
    std::size_t line = c.first_line, offset = 0;
    const std::span<char> buffer(c.buffer.get(), c.buffer_size);
    double* const values = c.extra_values.data();
    const bool ok = for_each_line(fd, c.from, c.to, buffer, &offset, [&](std::string_view l) {
      if (!l.empty() && l.back() == '\r') l.remove_suffix(1);
      std::size_t i = 0;
      while (i < l.size() && detail::is_space(l[i])) ++i;
      if (i == l.size()) {
        ++c.blank;
      } else if (l[i] == '#') {
        ++c.comment;
      } else {
        std::array<double, 6> vals{};
        detail::RowFailure why;
        // A bad row, or more lines than pass 1 counted (the file changed meanwhile): next() goes
        // on from here.
        if (!detail::parse_row<Sep, Extras>(r.plan, l, vals, values, why) || c.rows == c.lines) {
          c.stopped = true;
          c.stop_line = line;
          return false;
        }
        const std::size_t k = c.rows++;
        to.mag[k] = r.mag_of(vals);
        if (to.accel) to.accel[k] = r.accel_of(vals);
        if (to.lines) to.lines[k] = line;
        for (std::size_t j = 0; j < to.extra.size(); ++j) to.extra[j][k] = r.extra_of(j, values);
      }
      ++line;
      return true;
    });
    if (c.stopped || !ok) {
      c.stopped = true;
      c.stop_offset = offset;
      c.stop_line = line;
    }
  }

  // The outputs of one bulk read: where its rows start in each vector.
  class Output {
   public:
    Output(const Sink& out, bool has_accel) : out_(out), with_accel_(out.accel && has_accel) {
      mag_base_ = out.mag->size();
      accel_base_ = with_accel_ ? out.accel->size() : 0;
      lines_base_ = out.lines ? out.lines->size() : 0;
      if (out.extra)
        for (const auto& v : *out.extra) extra_base_.push_back(v.size());
    }

    // Room for `total` rows. Eigen's vectors are not initialised: untouched pages stay unmapped
    // until a thread writes its rows, so the page faults are spread over the threads.
    void resize(std::size_t total) {
      out_.mag->resize(mag_base_ + total);
      if (with_accel_) out_.accel->resize(accel_base_ + total);
      if (out_.lines) out_.lines->resize(lines_base_ + total);
      for (std::size_t j = 0; j < extra_base_.size(); ++j)
        (*out_.extra)[j].resize(extra_base_[j] + total);
      advise_huge_pages(out_.mag->data() + mag_base_, total * sizeof(Eigen::Vector3d));
      if (with_accel_)
        advise_huge_pages(out_.accel->data() + accel_base_, total * sizeof(Eigen::Vector3d));
    }

    // The targets of the rows from `first` on; `extra` receives the extra columns' pointers.
    Targets at(std::size_t first, std::vector<double*>& extra) const {
      Targets t;
      t.mag = out_.mag->data() + mag_base_ + first;
      t.accel = with_accel_ ? out_.accel->data() + accel_base_ + first : nullptr;
      t.lines = out_.lines ? out_.lines->data() + lines_base_ + first : nullptr;
      for (std::size_t j = 0; j < extra_base_.size(); ++j)
        extra[j] = (*out_.extra)[j].data() + extra_base_[j] + first;
      t.extra = std::span<double* const>(extra.data(), extra_base_.size());
      return t;
    }

    void move_rows(std::size_t from, std::size_t to, std::size_t n) {
      move_down(*out_.mag, mag_base_, from, to, n);
      if (with_accel_) move_down(*out_.accel, accel_base_, from, to, n);
      if (out_.lines) move_down(*out_.lines, lines_base_, from, to, n);
      for (std::size_t j = 0; j < extra_base_.size(); ++j)
        move_down((*out_.extra)[j], extra_base_[j], from, to, n);
    }

    // Keeps the first `rows` rows of this read.
    void truncate(std::size_t rows) {
      out_.mag->resize(mag_base_ + rows);
      if (with_accel_) out_.accel->resize(accel_base_ + rows);
      if (out_.lines) out_.lines->resize(lines_base_ + rows);
      for (std::size_t j = 0; j < extra_base_.size(); ++j)
        (*out_.extra)[j].resize(extra_base_[j] + rows);
    }

    std::size_t extra_count() const { return extra_base_.size(); }

   private:
    const Sink& out_;
    bool with_accel_;
    std::size_t mag_base_ = 0, accel_base_ = 0, lines_base_ = 0;
    std::vector<std::size_t> extra_base_;
  };
};

// Splits what is left of a regular file into chunks at line ends, parses them on `threads`
// threads straight into the output, and moves the sequential reader to the end of what they
// took. Does nothing for a pipe, a small rest or a file that cannot be examined.
void SampleReader::Impl::read_bulk(const Sink& out, unsigned threads) {
  struct stat st {};
  const int fd = ::fileno(fp);
  if (fd < 0 || ::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) return;
  const off_t here = ::ftello(fp);
  if (here < 0 || static_cast<std::size_t>(here) < end - begin) return;
  const std::size_t start = static_cast<std::size_t>(here) - (end - begin);
  const auto size = static_cast<std::size_t>(st.st_size);
  // Below one buffer (1 MiB unless a test sets it smaller), next() is as fast.
  if (size < start + buf.size()) return;
  const unsigned hw = std::max(1u, std::thread::hardware_concurrency());
  const auto t = static_cast<std::size_t>(std::clamp(threads ? threads : hw, 1u, 16u));

  std::vector<Chunk> chunks = split_at_lines(fd, start, size, t);
  Bulk::Output output(out, info.has_accel);
  // Buffers that stay in a core's cache: pread copies into them, the parser reads them there.
  // Allocated here, not in the threads, so that an allocation failure is an exception here.
  std::vector<std::vector<double*> > extra_targets(t);
  for (std::size_t k = 0; k < t; ++k) {
    Chunk& c = chunks[k];
    c.buffer_size = std::min(buf.size(), std::size_t{256} << 10);
    c.buffer = std::make_unique_for_overwrite<char[]>(c.buffer_size);
    c.extra_values.assign(plan.extra_values, 0.0);
    extra_targets[k].assign(output.extra_count(), nullptr);
  }
  run_threads(t, [&](std::size_t k) { count_lines(fd, chunks[k]); });
  std::size_t total = 0;
  for (auto& c : chunks) {
    c.first_line = line_no + 1 + total;
    c.out = total;
    total += c.lines;
  }
  output.resize(total);
  run_threads(t, [&](std::size_t k) {
    const Targets to = output.at(chunks[k].out, extra_targets[k]);
    detail::with_row_parser(info.separator, plan.has_extras(), [&]<char Sep, bool Extras>() {
      Bulk::parse_chunk<Sep, Extras>(*this, fd, chunks[k], to);
    });
  });
  // Close the gaps (lines that were not rows) in order, up to the first chunk that stopped.
  std::size_t rows = 0, resume = size, resume_line = line_no + total + 1;
  for (const auto& c : chunks) {
    if (c.out != rows) output.move_rows(c.out, rows, c.rows);
    rows += c.rows;
    info.blank_lines += c.blank;
    info.comment_lines += c.comment;
    if (c.stopped) {
      resume = c.stop_offset;
      resume_line = c.stop_line;
      break;
    }
  }
  output.truncate(rows);
  // The sequential reader goes on from there: the stopped line, or anything written to the
  // file since fstat.
  if (::fseeko(fp, static_cast<off_t>(resume), SEEK_SET) != 0)
    fail(InputErrorKind::kReadFailed, resume_line, 0,
         fmt::format("cannot read the file: {}", std::strerror(errno)));
  begin = end = 0;
  eof = false;
  line_no = resume_line - 1;
}

#endif  // MAGCAL_BULK_READER_POSIX

}  // namespace magcal::io
