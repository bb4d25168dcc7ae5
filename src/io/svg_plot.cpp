#include "magcal/io/svg_plot.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <iterator>
#include <limits>

namespace magcal::io::svg {

std::string escape(std::string_view text) {
  std::string out;
  out.reserve(text.size());
  for (const char c : text) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      case '\'':
        out += "&#39;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

std::string format_number(double value, int significant) {
  if (!std::isfinite(value)) return std::isnan(value) ? "-" : (value > 0 ? "inf" : "-inf");
  if (value == 0) return "0";
  const double a = std::fabs(value);
  if (a >= 1e-4 && a < 1e7) {
    const int digits_before = static_cast<int>(std::floor(std::log10(a))) + 1;
    const int decimals = std::max(0, significant - digits_before);
    std::string s = fmt::format("{:.{}f}", value, decimals);
    if (s.find('.') != std::string::npos) {
      while (s.back() == '0') s.pop_back();
      if (s.back() == '.') s.pop_back();
    }
    return s == "-0" ? "0" : s;
  }
  return fmt::format("{:.{}g}", value, significant);
}

std::vector<double> nice_ticks(double lo, double hi, int target) {
  std::vector<double> ticks;
  if (!std::isfinite(lo) || !std::isfinite(hi) || !(hi > lo) || target < 1) return ticks;
  const double raw = (hi - lo) / target;
  const double power = std::pow(10.0, std::floor(std::log10(raw)));
  double step = power;
  for (const double m : {1.0, 2.0, 5.0, 10.0}) {
    step = m * power;
    if (step >= raw) break;
  }
  const double first = std::ceil(lo / step - 1e-9) * step;
  for (int k = 0; k < 1000; ++k) {
    double t = first + k * step;
    if (t > hi + 1e-9 * step) break;
    if (std::fabs(t) < 1e-12 * step) t = 0;  // no "-1.2e-17" at zero
    ticks.push_back(t);
  }
  return ticks;
}

Range range_of(std::span<const double> values, double pad) {
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (const double v : values)
    if (std::isfinite(v)) lo = std::min(lo, v), hi = std::max(hi, v);
  if (!(hi >= lo)) return {0, 1};
  if (hi == lo) {
    const double w = lo == 0 ? 1.0 : std::fabs(lo) / 10;
    return {lo - w, hi + w};
  }
  const double w = (hi - lo) * pad;
  return {lo - w, hi + w};
}

std::vector<std::size_t> stride_indices(std::size_t n, std::size_t cap) {
  std::vector<std::size_t> idx;
  if (n <= cap) {
    idx.resize(n);
    for (std::size_t i = 0; i < n; ++i) idx[i] = i;
    return idx;
  }
  idx.reserve(cap);
  // floor(k n / cap) without overflow for any realistic n (k < cap, n < 2^53).
  for (std::size_t k = 0; k < cap; ++k)
    idx.push_back(static_cast<std::size_t>(static_cast<long double>(k) * n / cap));
  return idx;
}

std::vector<MinMaxBin> min_max_bins(std::span<const double> x, std::span<const double> y,
                                    std::size_t bins) {
  std::vector<MinMaxBin> out;
  const std::size_t n = std::min(x.size(), y.size());
  if (n == 0 || bins == 0) return out;
  double x0 = std::numeric_limits<double>::infinity(), x1 = -x0;
  for (std::size_t i = 0; i < n; ++i)
    if (std::isfinite(x[i])) x0 = std::min(x0, x[i]), x1 = std::max(x1, x[i]);
  if (!(x1 >= x0)) return out;
  const double width = x1 > x0 ? (x1 - x0) / static_cast<double>(bins) : 1.0;
  std::vector<MinMaxBin> all(bins);
  for (std::size_t i = 0; i < n; ++i) {
    if (!std::isfinite(x[i]) || !std::isfinite(y[i])) continue;
    auto b = static_cast<std::size_t>((x[i] - x0) / width);
    if (b >= bins) b = bins - 1;
    MinMaxBin& m = all[b];
    if (m.count == 0) {
      m.y_min = m.y_max = y[i];
    } else {
      m.y_min = std::min(m.y_min, y[i]);
      m.y_max = std::max(m.y_max, y[i]);
    }
    ++m.count;
  }
  for (std::size_t b = 0; b < bins; ++b) {
    if (all[b].count == 0) continue;
    all[b].x = x1 > x0 ? x0 + (static_cast<double>(b) + 0.5) * width : x0;
    out.push_back(all[b]);
  }
  return out;
}

Plot::Plot(PlotOptions options, Range x, Range y) : o_(std::move(options)), x_(x), y_(y) {
  if (!(x_.span() > 0)) x_ = {x_.lo - 1, x_.lo + 1};
  if (!(y_.span() > 0)) y_ = {y_.lo - 1, y_.lo + 1};
  if (o_.equal_axes) {
    const double w = o_.width_px - o_.left_px - o_.right_px;
    const double h = o_.height_px - o_.top_px - o_.bottom_px;
    const double per_px = std::max(x_.span() / w, y_.span() / h);
    const double cx = 0.5 * (x_.lo + x_.hi), cy = 0.5 * (y_.lo + y_.hi);
    x_ = {cx - 0.5 * per_px * w, cx + 0.5 * per_px * w};
    y_ = {cy - 0.5 * per_px * h, cy + 0.5 * per_px * h};
  }
}

double Plot::px(double x) const {
  const double w = o_.width_px - o_.left_px - o_.right_px;
  return o_.left_px + (x - x_.lo) / x_.span() * w;
}

double Plot::py(double y) const {
  const double h = o_.height_px - o_.top_px - o_.bottom_px;
  return o_.top_px + (y_.hi - y) / y_.span() * h;
}

namespace {
// One decimal of a pixel is finer than any screen or printer needs and keeps the file small.
std::string num(double v) {
  if (!std::isfinite(v)) v = 0;
  v = std::clamp(v, -1e6, 1e6);
  std::string s = fmt::format("{:.1f}", v);
  if (s.size() > 2 && s.compare(s.size() - 2, 2, ".0") == 0) s.resize(s.size() - 2);
  return s == "-0" ? "0" : s;
}
}  // namespace

void Plot::scatter(std::span<const Eigen::Vector2d> points, std::string_view colour,
                   double radius_px, std::string_view label) {
  body_ += fmt::format("<g class=\"pts\" fill=\"{}\">", escape(colour));
  const std::string r = num(radius_px);
  for (const auto& p : points) {
    if (!p.allFinite()) continue;
    body_ +=
        "<circle cx=\"" + num(px(p.x())) + "\" cy=\"" + num(py(p.y())) + "\" r=\"" + r + "\"/>";
  }
  body_ += "</g>\n";
  if (!label.empty()) legend(colour, label);
}

void Plot::polyline(std::span<const Eigen::Vector2d> points, std::string_view colour,
                    double width_px, bool dashed, std::string_view label) {
  std::string pts;
  for (const auto& p : points) {
    if (!p.allFinite()) continue;
    if (!pts.empty()) pts += ' ';
    fmt::format_to(std::back_inserter(pts), "{},{}", num(px(p.x())), num(py(p.y())));
  }
  body_ += fmt::format(
      "<polyline class=\"line\" fill=\"none\" stroke=\"{}\" stroke-width=\"{}\"{} "
      "points=\"{}\"/>\n",
      escape(colour), num(width_px), dashed ? " stroke-dasharray=\"5 4\"" : "", pts);
  if (!label.empty()) legend(colour, label);
}

void Plot::envelope(std::span<const MinMaxBin> bins, std::string_view colour, double width_px,
                    std::string_view label) {
  std::string d;
  for (const auto& b : bins) {
    const double x = px(b.x), y0 = py(b.y_min), y1 = py(b.y_max);
    // A bin whose extremes fall within a pixel still gets a visible dot-length segment.
    const double lo = std::max(y0, y1), hi = std::min(y0, y1);
    d += fmt::format("M{} {}V{}", num(x), num(lo), num(std::min(hi, lo - 0.8)));
  }
  body_ += fmt::format(
      "<path class=\"series\" fill=\"none\" stroke=\"{}\" stroke-width=\"{}\" d=\"{}\"/>\n",
      escape(colour), num(width_px), d);
  if (!label.empty()) legend(colour, label);
}

void Plot::rect(double x0, double y0, double x1, double y1, std::string_view fill,
                std::string_view css_class, std::string_view tooltip, std::string_view stroke) {
  const double a = px(std::min(x0, x1)), b = px(std::max(x0, x1));
  const double c = py(std::max(y0, y1)), d = py(std::min(y0, y1));
  body_ += fmt::format("<rect{} x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"{}\"{}",
                       css_class.empty() ? "" : fmt::format(" class=\"{}\"", escape(css_class)),
                       num(a), num(c), num(b - a), num(d - c), escape(fill),
                       stroke.empty() ? "" : fmt::format(" stroke=\"{}\"", escape(stroke)));
  if (tooltip.empty())
    body_ += "/>";
  else
    body_ += fmt::format("><title>{}</title></rect>", escape(tooltip));
  body_ += '\n';
}

void Plot::text(double x, double y, std::string_view text, std::string_view anchor,
                std::string_view css_class) {
  body_ += fmt::format("<text x=\"{}\" y=\"{}\" text-anchor=\"{}\"{}>{}</text>\n", num(px(x)),
                       num(py(y)), escape(anchor),
                       css_class.empty() ? "" : fmt::format(" class=\"{}\"", escape(css_class)),
                       escape(text));
}

void Plot::legend(std::string_view colour, std::string_view label) {
  const double x = o_.width_px - o_.right_px - 8;
  const double y = o_.top_px + 12 + 14.0 * legend_entries_++;
  legend_ += fmt::format(
      "<rect x=\"{}\" y=\"{}\" width=\"8\" height=\"8\" fill=\"{}\"/>"
      "<text class=\"legend\" x=\"{}\" y=\"{}\" text-anchor=\"end\">{}</text>\n",
      num(x), num(y - 7), escape(colour), num(x - 4), num(y), escape(label));
}

std::string Plot::str() const {
  const double w = o_.width_px, h = o_.height_px;
  const double l = o_.left_px, t = o_.top_px;
  const double iw = w - o_.left_px - o_.right_px, ih = h - o_.top_px - o_.bottom_px;
  std::string s = fmt::format(
      "<svg class=\"plot\" data-plot=\"{}\" xmlns=\"http://www.w3.org/2000/svg\" "
      "viewBox=\"0 0 {} {}\" width=\"{}\" height=\"{}\" role=\"img\" aria-label=\"{}\">\n",
      escape(o_.id), num(w), num(h), num(w), num(h), escape(o_.title));
  s += fmt::format("<title>{}</title>\n", escape(o_.title));
  s += fmt::format("<rect class=\"area\" x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\"/>\n", num(l),
                   num(t), num(iw), num(ih));
  // Grid lines and tick labels.
  std::string grid, labels;
  if (o_.x_ticks) {
    const auto ticks = o_.x_tick_values.empty()
                           ? nice_ticks(x_.lo, x_.hi, std::max(2, static_cast<int>(iw / 70)))
                           : o_.x_tick_values;
    for (const double v : ticks) {
      const std::string x = num(px(v));
      grid += fmt::format("M{} {}V{}", x, num(t), num(t + ih));
      labels += fmt::format("<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">{}</text>", x,
                            num(t + ih + 14), format_number(v, 4));
    }
  }
  if (o_.y_ticks) {
    const auto ticks = o_.y_tick_values.empty()
                           ? nice_ticks(y_.lo, y_.hi, std::max(2, static_cast<int>(ih / 50)))
                           : o_.y_tick_values;
    for (const double v : ticks) {
      const std::string y = num(py(v));
      grid += fmt::format("M{} {}H{}", num(l), y, num(l + iw));
      labels += fmt::format("<text x=\"{}\" y=\"{}\" text-anchor=\"end\">{}</text>", num(l - 4),
                            num(py(v) + 3.5), format_number(v, 4));
    }
  }
  if (!grid.empty()) s += fmt::format("<path class=\"grid\" d=\"{}\"/>\n", grid);
  s += fmt::format("<g class=\"ticks\">{}</g>\n", labels);
  // Data inside a nested viewport with the same coordinates: it clips without an id.
  s += fmt::format(
      "<svg class=\"data\" x=\"{0}\" y=\"{1}\" width=\"{2}\" height=\"{3}\" "
      "viewBox=\"{0} {1} {2} {3}\">\n",
      num(l), num(t), num(iw), num(ih));
  s += body_;
  s += "</svg>\n";
  s += fmt::format("<rect class=\"frame\" x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\"/>\n", num(l),
                   num(t), num(iw), num(ih));
  s += fmt::format("<text class=\"title\" x=\"{}\" y=\"{}\" text-anchor=\"middle\">{}</text>\n",
                   num(l + iw / 2), num(t - 10), escape(o_.title));
  if (!o_.x_label.empty())
    s += fmt::format("<text class=\"label\" x=\"{}\" y=\"{}\" text-anchor=\"middle\">{}</text>\n",
                     num(l + iw / 2), num(h - 8), escape(o_.x_label));
  if (!o_.y_label.empty())
    s += fmt::format(
        "<text class=\"label\" x=\"{0}\" y=\"{1}\" text-anchor=\"middle\" "
        "transform=\"rotate(-90 {0} {1})\">{2}</text>\n",
        num(14), num(t + ih / 2), escape(o_.y_label));
  s += legend_;
  s += "</svg>\n";
  return s;
}

}  // namespace magcal::io::svg
