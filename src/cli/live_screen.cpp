#include "live_screen.hpp"

#include <curses.h>
#include <fmt/format.h>
#include <unistd.h>

#include <cstdio>
#include <string_view>

#include "coverage_report.hpp"

namespace magcal::cli {

namespace {

enum Pair : short { kGood = 1, kAcceptable, kPoor, kHint };

void put(int y, int x, std::string_view text, int attr = 0) {
  if (y >= LINES) return;
  if (attr) attron(attr);
  mvaddnstr(y, x, text.data(), std::max(0, std::min(static_cast<int>(text.size()), COLS - x)));
  if (attr) attroff(attr);
}

// Splits a long text into lines of at most `width` characters at spaces.
std::vector<std::string> wrap(std::string_view text, int width) {
  std::vector<std::string> out;
  const auto w = static_cast<std::size_t>(std::max(width, 20));
  while (text.size() > w) {
    std::size_t cut = text.rfind(' ', w);
    if (cut == std::string_view::npos || cut == 0) cut = w;
    out.emplace_back(text.substr(0, cut));
    text.remove_prefix(std::min(text.size(), cut + 1));
  }
  if (!text.empty()) out.emplace_back(text);
  return out;
}

}  // namespace

LiveScreen::LiveScreen() {
  // Straight to the terminal's descriptor: the program's stdout is a checked stream
  // (std_streams.hpp) that ncurses need not go through.
  out_ = ::fdopen(::dup(STDOUT_FILENO), "w");
  screen_ = newterm(nullptr, out_ != nullptr ? out_ : stdout, stdin);
  set_term(screen_);
  cbreak();
  noecho();
  nodelay(stdscr, TRUE);
  keypad(stdscr, TRUE);
  curs_set(0);
  if (has_colors()) {
    start_color();
    use_default_colors();
    init_pair(kGood, COLOR_GREEN, -1);
    init_pair(kAcceptable, COLOR_YELLOW, -1);
    init_pair(kPoor, COLOR_RED, -1);
    init_pair(kHint, COLOR_CYAN, -1);
  }
}

LiveScreen::~LiveScreen() {
  endwin();
}

int LiveScreen::key() {
  const int c = getch();
  return c == ERR ? -1 : c;
}

void LiveScreen::draw(const LiveSession& s, const ScreenState& st, double now_s) {
  erase();
  const auto& out = s.latest();
  put(0, 0,
      fmt::format("magcal live  {}  {}  {}{}", st.port, st.connection, io::to_string(s.format()),
                  s.units().empty() ? std::string() : fmt::format(" ({})", s.units())),
      A_BOLD);
  put(1, 0, fmt::format("{} samples  {:.0f} samples/s", s.samples().size(), s.rate()));

  // The map: the +Z hemisphere is the first three bands, the -Z hemisphere the last three.
  const std::string map = coverage_map_text(s.coverage(), "  ");
  int y = 3;
  put(y++, 0, fmt::format("coverage {:.0f} % of 100 cells (# reached)", s.coverage().percent()));
  int band = 0;
  std::size_t pos = 0;
  while (pos < map.size()) {
    const std::size_t nl = map.find('\n', pos);
    if (band == 0) put(y++, 0, " +Z hemisphere");
    if (band == 3) put(y++, 0, " -Z hemisphere");
    put(y++, 0, std::string_view(map).substr(pos, nl - pos));
    pos = nl + 1;
    ++band;
  }

  const int x = 46;
  int r = 3;
  if (!out) {
    put(r++, x, "calibration: waiting for the first fit");
  } else if (!out->accepted()) {
    put(r++, x, fmt::format("fit refused ({})", pipeline::to_string(out->refusal.kind)), A_BOLD);
    for (const auto& l : wrap(out->refusal.message, COLS - x - 1)) put(r++, x, l);
  } else {
    const auto& c = out->calibration();
    const std::string u = s.units().empty() ? std::string() : fmt::format(" {}", s.units());
    put(r++, x,
        fmt::format("calibration ({}, {})", pipeline::to_string(out->run.method),
                    core::to_string(c.model)));
    put(r++, x,
        fmt::format("b  [{:10.5g} {:10.5g} {:10.5g} ]{}", c.hard_iron.x(), c.hard_iron.y(),
                    c.hard_iron.z(), u));
    for (int i = 0; i < 3; ++i)
      put(r++, x,
          fmt::format("{}  [{:10.5f} {:10.5f} {:10.5f} ]", i == 0 ? "W" : " ", c.soft_iron(i, 0),
                      c.soft_iron(i, 1), c.soft_iron(i, 2)));
    put(r++, x, fmt::format("F  {:.5g}{}", c.field_strength, u));
    put(r++, x, fmt::format("residual {:.3f} % of F", out->residuals.rms_percent));
    if (out->heading_sigma_deg)
      put(r++, x,
          fmt::format("heading error {:.2f} deg RMS (predicted, dip {:.0f} deg)",
                      *out->heading_sigma_deg, out->dip_deg));
    const auto rating = out->verdict.rating;
    const int colour =
        has_colors() ? COLOR_PAIR(rating == pipeline::Verdict::Rating::kGood         ? kGood
                                  : rating == pipeline::Verdict::Rating::kAcceptable ? kAcceptable
                                                                                     : kPoor)
                     : 0;
    put(r++, x, fmt::format("verdict {}", pipeline::to_string(rating)), A_BOLD | colour);
    for (const auto& reason : out->verdict.reasons)
      for (const auto& l : wrap(fmt::format("- {}", reason), COLS - x - 1)) {
        if (r > y + 4) break;
        put(r++, x, l);
      }
  }
  y = std::max(y, r) + 1;
  const std::string garbage = s.garbage_hint(now_s);
  const int hint_attr = A_BOLD | (has_colors() ? COLOR_PAIR(kHint) : 0);
  for (const auto& l :
       wrap(fmt::format("next: {}", garbage.empty() ? s.turn_hint() : garbage), COLS - 1))
    put(y++, 0, l, hint_attr);
  if (const auto& e = s.echo()) {
    if (e->confirmed())
      put(y++, 0, "device: calibration confirmed by its Cal1:/Cal2: echo", A_BOLD);
    else if (now_s - e->sent_at_s > 5)
      put(y++, 0,
          fmt::format("device: no matching Cal1:/Cal2: echo within 5 s ({}, {}): does the sketch "
                      "read calibrations (Adafruit's calibration example does)?",
                      e->cal1_ok ? "Cal1 ok" : "Cal1 missing or different",
                      e->cal2_ok ? "Cal2 ok" : "Cal2 missing or different"));
    else
      put(y++, 0,
          fmt::format("device: waiting for its Cal1:/Cal2: echo ({}, {})",
                      e->cal1_ok ? "Cal1 ok" : "Cal1 pending",
                      e->cal2_ok ? "Cal2 ok" : "Cal2 pending"));
  }
  if (!st.message.empty())
    for (const auto& l : wrap(st.message, COLS - 1)) put(y++, 0, l);
  put(LINES - 1, 0,
      fmt::format("s save ({})   w write to the device   r reset   q quit", st.output), A_REVERSE);
  refresh();
}

}  // namespace magcal::cli
