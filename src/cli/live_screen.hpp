// magcal live: the terminal interface, drawn with ncurses (no escape codes of its own): the
// coverage map of both hemispheres, the live calibration, residual, predicted heading error and
// verdict, samples per second, the hint of what to turn next, and the keys.
#pragma once

#include <cstdio>
#include <string>

#include "live_session.hpp"

struct screen;  // ncurses' SCREEN

namespace magcal::cli {

/// What the screen shows besides the session's own figures.
struct ScreenState {
  std::string port;        ///< PORT as given
  std::string connection;  ///< "connected", "unplugged: waiting for it to return", ...
  std::string message;     ///< the last action's result ("saved to cal.json", ...)
  std::string output;      ///< -o
};

class LiveScreen {
 public:
  /// Starts ncurses on the terminal (keys without echo, no line buffering, non-blocking).
  LiveScreen();
  /// Ends ncurses, leaving the terminal as it was.
  ~LiveScreen();
  LiveScreen(const LiveScreen&) = delete;
  LiveScreen& operator=(const LiveScreen&) = delete;

  /// A key pressed since the last call, or -1.
  int key();
  void draw(const LiveSession& session, const ScreenState& state, double now_s);

 private:
  std::FILE* out_ = nullptr;
  ::screen* screen_ = nullptr;  // ncurses' SCREEN
};

}  // namespace magcal::cli
