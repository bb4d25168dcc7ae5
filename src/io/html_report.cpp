#include "magcal/io/html_report.hpp"

#include <fmt/format.h>

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "magcal/io/atomic_file.hpp"
#include "magcal/io/svg_plot.hpp"

namespace magcal::io {

std::vector<Eigen::Vector2d> ProjectedEllipse::outline(int points) const {
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(m);
  const Eigen::Vector2d l = es.eigenvalues();
  const Eigen::Matrix2d& v = es.eigenvectors();
  std::vector<Eigen::Vector2d> out;
  out.reserve(static_cast<std::size_t>(std::max(points, 0)));
  for (int i = 0; i < points; ++i) {
    const double t = 2.0 * M_PI * i / points;
    // M = V diag(l) V^T, so y = c + V (cos t / sqrt(l0), sin t / sqrt(l1)) has (y-c)^T M (y-c) = 1.
    out.push_back(
        centre + v * Eigen::Vector2d(std::cos(t) / std::sqrt(l(0)), std::sin(t) / std::sqrt(l(1))));
  }
  return out;
}

ProjectedEllipse ellipsoid_outline(const core::Calibration<double>& c, int u, int v) {
  if (u < 0 || u > 2 || v < 0 || v > 2 || u == v)
    throw std::invalid_argument("ellipsoid_outline: u and v must be distinct axes 0, 1 or 2");
  const int k = 3 - u - v;
  const double f2 = c.field_strength * c.field_strength;
  const Eigen::Matrix3d a = c.soft_iron.transpose() * c.soft_iron / f2;
  ProjectedEllipse e;
  e.centre = {c.hard_iron(u), c.hard_iron(v)};
  const int p[2] = {u, v};
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 2; ++j) e.m(i, j) = a(p[i], p[j]) - a(p[i], k) * a(k, p[j]) / a(k, k);
  return e;
}

namespace {

using svg::format_number;

constexpr const char* kRawColour = "#3b6fb6";
constexpr const char* kCalColour = "#2e8b57";
constexpr const char* kFitColour = "#d62728";
constexpr const char* kRejectedColour = "#ff8c00";
constexpr const char* kRefColour = "#9467bd";

const char* const kAxis[3] = {"X", "Y", "Z"};

std::string units_or(const std::string& units, const char* fallback) {
  return units.empty() ? fallback : units;
}

constexpr const char* kStyle = R"css(
:root { color-scheme: light; }
body { font-family: system-ui, -apple-system, "Segoe UI", Roboto, "DejaVu Sans", sans-serif;
       margin: 1.5rem auto; max-width: 1120px; padding: 0 1rem; color: #222; background: #fff; }
h1 { font-size: 1.45rem; margin: 0 0 .2rem; }
h2 { font-size: 1.1rem; margin: 1.6rem 0 .5rem; border-bottom: 1px solid #ddd; padding-bottom: .2rem; }
.sub { color: #555; margin: 0 0 1rem; }
table { border-collapse: collapse; font-size: .9rem; }
td, th { padding: .15rem .7rem .15rem 0; vertical-align: top; text-align: left; }
th { font-weight: 600; color: #444; white-space: nowrap; }
td.num, .mono { font-family: ui-monospace, "DejaVu Sans Mono", monospace; }
table.matrix td { padding: 0 .6rem 0 0; text-align: right; }
table.nested { margin: 0; }
table.nested th { font-weight: 500; }
.verdict { display: inline-block; padding: .15rem .6rem; border-radius: .3rem; font-weight: 700;
           color: #fff; background: #666; }
.verdict.good { background: #2e8b57; } .verdict.warn { background: #c77c00; }
.verdict.bad { background: #c0392b; }
ul.reasons { margin: .4rem 0 .8rem 1.2rem; padding: 0; }
ul.notes { color: #444; font-size: .9rem; }
.grid { display: flex; flex-wrap: wrap; gap: .8rem; }
figure { margin: 0; width: min-content; break-inside: avoid; page-break-inside: avoid; }
figcaption { font-size: .8rem; color: #555; }
svg.plot { display: block; background: #fff; }
svg.plot text { font-size: 10px; fill: #333; }
svg.plot text.title { font-size: 12px; font-weight: 600; }
svg.plot text.label { font-size: 11px; }
svg.plot text.legend { font-size: 10px; }
svg.plot .area { fill: #fbfbfb; }
svg.plot .frame { fill: none; stroke: #777; stroke-width: 1; }
svg.plot .grid { fill: none; stroke: #e4e4e4; stroke-width: 1; }
svg.plot rect.missing { stroke: #8b0000; stroke-width: .8; }
footer { margin-top: 2rem; font-size: .8rem; color: #666; border-top: 1px solid #ddd;
         padding-top: .5rem; }
@media print {
  body { margin: 0; max-width: none; font-size: 10pt; }
  h2 { break-after: avoid; page-break-after: avoid; }
  section { break-inside: avoid-page; }
  svg.plot .area { fill: #fff; }
  .verdict { print-color-adjust: exact; -webkit-print-color-adjust: exact; }
}
)css";

// Generic rendering of a JSON value: scalars in place, arrays of scalars as a list, objects and
// arrays of objects as nested tables (long arrays are cut, saying how many were left out).
std::string json_html(const nlohmann::json& j, int depth = 0) {
  if (j.is_null()) return "&ndash;";
  if (j.is_boolean()) return j.get<bool>() ? "yes" : "no";
  if (j.is_number()) return "<span class=\"mono\">" + format_number(j.get<double>()) + "</span>";
  if (j.is_string()) return svg::escape(j.get<std::string>());
  if (depth > 6) return svg::escape(j.dump());
  constexpr std::size_t kMaxItems = 40;
  if (j.is_array()) {
    const bool scalars = std::all_of(j.begin(), j.end(), [](const auto& e) {
      return e.is_primitive();  // null, bool, number, string
    });
    std::string s;
    std::size_t shown = 0;
    if (scalars) {
      s += "[";
      for (const auto& e : j) {
        if (shown == kMaxItems) break;
        s += (shown++ ? ", " : "") + json_html(e, depth + 1);
      }
      if (j.size() > kMaxItems) s += fmt::format(", &hellip; {} more", j.size() - kMaxItems);
      return s + "]";
    }
    s += "<table class=\"nested\">";
    for (const auto& e : j) {
      if (shown == kMaxItems) break;
      s += fmt::format("<tr><th>{}</th><td>{}</td></tr>", shown++, json_html(e, depth + 1));
    }
    if (j.size() > kMaxItems)
      s += fmt::format("<tr><td colspan=\"2\">&hellip; {} more</td></tr>", j.size() - kMaxItems);
    return s + "</table>";
  }
  std::string s = "<table class=\"nested\">";
  for (const auto& [key, value] : j.items())
    s += fmt::format("<tr><th>{}</th><td>{}</td></tr>", svg::escape(key),
                     json_html(value, depth + 1));
  return s + "</table>";
}

std::string verdict_class(std::string v) {
  std::transform(v.begin(), v.end(), v.begin(), [](unsigned char c) { return std::tolower(c); });
  for (const char* w : {"good", "ok", "pass", "excellent", "accept"})
    if (v.find(w) != std::string::npos) return "good";
  for (const char* w : {"marginal", "warn", "fair", "usable", "caution"})
    if (v.find(w) != std::string::npos) return "warn";
  for (const char* w : {"poor", "bad", "fail", "reject", "unusable", "refuse"})
    if (v.find(w) != std::string::npos) return "bad";
  return "";
}

std::string quality_html(const nlohmann::json& q) {
  std::string s = "<section id=\"quality\"><h2>Quality</h2>\n";
  if (!q.is_object()) return s + json_html(q) + "</section>\n";
  if (q.contains("verdict")) {
    const auto& v = q["verdict"];
    const std::string text = v.is_string() ? v.get<std::string>() : v.dump();
    s += fmt::format("<p>verdict <span class=\"verdict {}\">{}</span></p>\n", verdict_class(text),
                     svg::escape(text));
  }
  if (q.contains("reasons")) {
    const auto& r = q["reasons"];
    if (r.is_array()) {
      s += "<ul class=\"reasons\">";
      for (const auto& e : r)
        s += "<li>" + (e.is_string() ? svg::escape(e.get<std::string>()) : json_html(e)) + "</li>";
      s += "</ul>\n";
    } else {
      s += "<p>" + json_html(r) + "</p>\n";
    }
  }
  s += "<table>";
  for (const auto& [key, value] : q.items()) {
    if (key == "verdict" || key == "reasons") continue;
    s += fmt::format("<tr><th>{}</th><td>{}</td></tr>\n", svg::escape(key), json_html(value));
  }
  return s + "</table></section>\n";
}

// Row ranges "12-40, 77" of the flagged samples, by input line when known.
std::string flagged_ranges(const std::vector<bool>& flags, std::span<const std::size_t> lines,
                           std::size_t max_ranges = 12) {
  std::string s;
  std::size_t ranges = 0, total = 0;
  for (std::size_t i = 0; i < flags.size();) {
    if (!flags[i]) {
      ++i;
      continue;
    }
    std::size_t j = i;
    while (j + 1 < flags.size() && flags[j + 1]) ++j;
    ++total;
    if (ranges < max_ranges) {
      const auto name = [&](std::size_t k) { return lines.empty() ? k + 1 : lines[k]; };
      s += (ranges++ ? ", " : "") +
           (i == j ? fmt::format("{}", name(i)) : fmt::format("{}&ndash;{}", name(i), name(j)));
    }
    i = j + 1;
  }
  if (total > ranges) s += fmt::format(" and {} more runs", total - ranges);
  return s;
}

std::string figure(const svg::Plot& plot, const std::string& caption) {
  return "<figure>" + plot.str() + "<figcaption>" + caption + "</figcaption></figure>\n";
}

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  const auto k = static_cast<std::size_t>(std::clamp(p, 0.0, 1.0) * (v.size() - 1));
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
  return v[k];
}

double wrap_180(double deg) {
  double w = std::fmod(deg + 180.0, 360.0);
  if (w < 0) w += 360.0;
  return w - 180.0;
}

}  // namespace

std::string render_report_html(const ReportInput& in) {
  const auto& cal = in.calibration;
  const std::size_t n = in.samples.size();
  if (!(cal.field_strength > 0) || !std::isfinite(cal.field_strength) ||
      !(std::fabs(cal.soft_iron.determinant()) > 0) || !cal.soft_iron.allFinite() ||
      !cal.hard_iron.allFinite())
    throw std::invalid_argument(
        "report: the calibration is not usable (needs F > 0 and an invertible, finite W)");
  const auto check_size = [n](std::size_t size, const char* what) {
    if (size != 0 && size != n)
      throw std::invalid_argument(
          fmt::format("report: {} has {} entries, expected one per sample ({})", what, size, n));
  };
  check_size(in.lines.size(), "lines");
  check_size(in.time.size(), "time");
  const auto check_exact = [n](std::size_t size, const char* what) {
    if (size != n)
      throw std::invalid_argument(
          fmt::format("report: {} has {} entries, expected one per sample ({})", what, size, n));
  };
  if (in.rejected) check_exact(in.rejected->size(), "rejected");
  if (in.heading) {
    check_exact(in.heading->heading_deg.size(), "heading_deg");
    if (in.heading->reference_deg) check_exact(in.heading->reference_deg->size(), "reference_deg");
  }

  const double f = cal.field_strength;
  const std::string raw_units = units_or(in.raw_units, "input units");
  const std::string cal_units = units_or(in.calibrated_units, "units of F");
  const bool have_rejected = in.rejected && std::find(in.rejected->begin(), in.rejected->end(),
                                                      true) != in.rejected->end();
  const auto rejected = [&](std::size_t i) { return have_rejected && (*in.rejected)[i]; };

  std::vector<Eigen::Vector3d> m_cal(n);
  std::vector<double> norm(n), residual(n), xs(n);
  for (std::size_t i = 0; i < n; ++i) {
    m_cal[i] = cal.apply(in.samples[i]);
    norm[i] = m_cal[i].norm();
    residual[i] = norm[i] - f;
    xs[i] = in.time.empty() ? static_cast<double>(i + 1) : in.time[i];
  }
  const std::string x_label = in.time.empty() ? "row (sample number)" : in.time_label;

  // Thinned samples for the scatter plots: accepted ones by a stride, rejected ones likewise, with
  // a quarter of the budget.
  std::vector<std::size_t> accepted_idx, rejected_idx;
  {
    std::vector<std::size_t> acc, rej;
    for (std::size_t i = 0; i < n; ++i) (rejected(i) ? rej : acc).push_back(i);
    const std::size_t cap = std::max<std::size_t>(in.thinning.scatter_points, 1);
    for (const auto k : svg::stride_indices(acc.size(), cap)) accepted_idx.push_back(acc[k]);
    for (const auto k : svg::stride_indices(rej.size(), std::max<std::size_t>(cap / 4, 1)))
      rejected_idx.push_back(rej[k]);
  }
  const std::size_t n_rejected =
      have_rejected
          ? static_cast<std::size_t>(std::count(in.rejected->begin(), in.rejected->end(), true))
          : 0;

  std::string h;
  h.reserve(2u << 20);
  h += "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n";
  h += "<meta http-equiv=\"Content-Security-Policy\" content=\"default-src 'none'; style-src "
       "'unsafe-inline'; img-src data:\">\n";
  h += "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n";
  h += "<meta name=\"generator\" content=\"magcal report\">\n";
  h += fmt::format("<title>magcal report: {}</title>\n", svg::escape(in.input_name));
  h += "<style>" + std::string(kStyle) + "</style>\n</head>\n<body>\n";
  h += fmt::format("<header><h1>Magnetometer calibration: {}</h1>\n", svg::escape(in.input_name));
  h += "<p class=\"sub\">m<sub>cal</sub> = W (m<sub>raw</sub> &minus; b): b is subtracted, W is "
       "symmetric positive definite, |m<sub>cal</sub>| = F on a perfect fit.</p></header>\n";

  // Summary.
  h += "<section id=\"summary\"><h2>Summary</h2>\n<table>\n";
  const auto row = [&h](const std::string& key, const std::string& value) {
    h += "<tr><th>" + key + "</th><td>" + value + "</td></tr>\n";
  };
  row("input", "<span class=\"mono\">" + svg::escape(in.input_name) + "</span>");
  row("method", svg::escape(in.method.empty() ? "-" : in.method));
  row("model", core::to_string(cal.model));
  row("hard iron b", fmt::format("<span class=\"mono\">[{}, {}, {}]</span> ({}, subtracted)",
                                 format_number(cal.hard_iron.x()), format_number(cal.hard_iron.y()),
                                 format_number(cal.hard_iron.z()), svg::escape(raw_units)));
  {
    std::string w = "<table class=\"matrix mono\">";
    for (int i = 0; i < 3; ++i)
      w += fmt::format("<tr><td>{:.6f}</td><td>{:.6f}</td><td>{:.6f}</td></tr>",
                       cal.soft_iron(i, 0), cal.soft_iron(i, 1), cal.soft_iron(i, 2));
    row("soft iron W", w + "</table>");
  }
  row("field strength F",
      fmt::format("<span class=\"mono\">{}</span> ({})", format_number(f), svg::escape(cal_units)));
  const auto& r = in.residuals;
  row("residual |m<sub>cal</sub>| &minus; F",
      fmt::format("rms <span class=\"mono\">{}</span> ({} % of F), std <span "
                  "class=\"mono\">{}</span> ({} %), max <span class=\"mono\">{}</span>",
                  format_number(r.rms, 4), format_number(r.rms_percent, 4),
                  format_number(r.std_dev, 4), format_number(r.std_percent, 4),
                  format_number(r.max_abs, 4)));
  row("samples", fmt::format("{}", n));
  if (have_rejected)
    row("rejected",
        fmt::format("{} ({} % of the samples), {}: {}", n_rejected,
                    format_number(100.0 * n_rejected / std::max<std::size_t>(n, 1), 3),
                    in.lines.empty() ? "rows" : "lines", flagged_ranges(*in.rejected, in.lines)));
  if (in.coverage)
    row("coverage",
        fmt::format("{} % of the sphere of directions ({} of 100 equal-area cells)",
                    format_number(in.coverage->percent(), 3), in.coverage->covered_cells()));
  h += "</table>\n";
  if (!in.notes.empty()) {
    h += "<ul class=\"notes\">";
    for (const auto& note : in.notes) h += "<li>" + svg::escape(note) + "</li>";
    h += "</ul>\n";
  }
  h += "</section>\n";

  if (in.quality) h += quality_html(*in.quality);

  const std::string drawn =
      n > accepted_idx.size() + rejected_idx.size()
          ? fmt::format(
                " Drawn: {} of {} samples (every {}th, thinned for drawing).",
                accepted_idx.size() + rejected_idx.size(), n,
                format_number(
                    static_cast<double>(n) / std::max<std::size_t>(accepted_idx.size(), 1), 3))
          : fmt::format(" All {} samples drawn.", n);

  // Raw and calibrated projections.
  static const int planes[3][2] = {{0, 1}, {1, 2}, {0, 2}};
  const auto projection_plots = [&](bool calibrated) {
    std::string s;
    for (const auto& pl : planes) {
      const int u = pl[0], v = pl[1];
      std::vector<Eigen::Vector2d> pts, rej, curve;
      for (const auto i : accepted_idx) {
        const Eigen::Vector3d& p = calibrated ? m_cal[i] : in.samples[i];
        pts.emplace_back(p(u), p(v));
      }
      for (const auto i : rejected_idx) {
        const Eigen::Vector3d& p = calibrated ? m_cal[i] : in.samples[i];
        rej.emplace_back(p(u), p(v));
      }
      if (calibrated) {
        for (int k = 0; k <= 120; ++k) {
          const double t = 2.0 * M_PI * k / 120;
          curve.emplace_back(f * std::cos(t), f * std::sin(t));
        }
      } else {
        curve = ellipsoid_outline(cal, u, v).outline(120);
        curve.push_back(curve.front());
      }
      // The samples set the axes; the curve widens them unless it is far larger (a degenerate
      // fit), when it is left to run off the plot rather than shrink the samples to a dot.
      std::vector<double> cx, cy, kx, ky;
      for (const auto* set : {&pts, &rej})
        for (const auto& p : *set) cx.push_back(p.x()), cy.push_back(p.y());
      for (const auto& p : curve) kx.push_back(p.x()), ky.push_back(p.y());
      const svg::Range sx = svg::range_of(cx), sy = svg::range_of(cy);
      const svg::Range ox = svg::range_of(kx), oy = svg::range_of(ky);
      if (cx.empty() || (ox.span() < 3 * sx.span() && oy.span() < 3 * sy.span())) {
        cx.insert(cx.end(), kx.begin(), kx.end());
        cy.insert(cy.end(), ky.begin(), ky.end());
      }
      svg::PlotOptions o;
      o.id = fmt::format("{}-{}{}", calibrated ? "cal" : "raw", "xyz"[u], "xyz"[v]);
      o.title = fmt::format("{} {}{}", calibrated ? "calibrated" : "raw", kAxis[u], kAxis[v]);
      const std::string units = calibrated ? cal_units : raw_units;
      o.x_label = fmt::format("{} ({})", kAxis[u], units);
      o.y_label = fmt::format("{} ({})", kAxis[v], units);
      o.equal_axes = true;
      svg::Plot plot(o, svg::range_of(cx), svg::range_of(cy));
      plot.scatter(pts, calibrated ? kCalColour : kRawColour, 1.2, "samples");
      if (!rej.empty()) plot.scatter(rej, kRejectedColour, 1.6, "rejected");
      plot.polyline(curve, kFitColour, 1.6, false, calibrated ? "|m_cal| = F" : "fitted ellipsoid");
      s += figure(plot, "");
    }
    return s;
  };
  h += "<section id=\"raw\"><h2>Raw samples</h2>\n<p>Samples projected on the coordinate planes "
       "(equal axes), with the outline of the fitted ellipsoid |W (x &minus; b)| = F seen along "
       "the third axis." +
       drawn + "</p>\n<div class=\"grid\">\n" + projection_plots(false) + "</div></section>\n";
  h += "<section id=\"calibrated\"><h2>Calibrated samples</h2>\n<p>m<sub>cal</sub> = W "
       "(m<sub>raw</sub> &minus; b) on the same planes with the circle of radius F centred on "
       "zero: a good calibration fills a disc whose rim is this circle.</p>\n<div "
       "class=\"grid\">\n" +
       projection_plots(true) + "</div></section>\n";

  // Residuals: histogram and |m_cal| along the recording.
  h += "<section id=\"residuals\"><h2>Residuals</h2>\n<div class=\"grid\">\n";
  {
    const double lo0 = percentile(residual, 0.001), hi0 = percentile(residual, 0.999);
    svg::Range xr = svg::range_of(std::vector<double>{lo0, hi0, 0.0}, 0.02);
    const std::size_t bins = std::max<std::size_t>(in.thinning.histogram_bins, 1);
    const double width = xr.span() / static_cast<double>(bins);
    std::vector<std::size_t> acc(bins, 0), rej(bins, 0);
    std::size_t below = 0, above = 0;
    for (std::size_t i = 0; i < n; ++i) {
      const double e = residual[i];
      if (!std::isfinite(e)) continue;
      if (e < xr.lo) {
        ++below;
        continue;
      }
      if (e > xr.hi) {
        ++above;
        continue;
      }
      auto b = static_cast<std::size_t>((e - xr.lo) / width);
      if (b >= bins) b = bins - 1;
      ++(rejected(i) ? rej : acc)[b];
    }
    std::size_t top = 1;
    for (std::size_t b = 0; b < bins; ++b) top = std::max(top, acc[b] + rej[b]);
    svg::PlotOptions o;
    o.id = "residual-histogram";
    o.title = "histogram of |m_cal| - F";
    o.x_label = fmt::format("|m_cal| - F ({})", cal_units);
    o.y_label = "samples";
    o.width_px = 500;
    o.height_px = 300;
    svg::Plot plot(o, xr, {0, 1.05 * static_cast<double>(top)});
    for (std::size_t b = 0; b < bins; ++b) {
      const double x0 = xr.lo + static_cast<double>(b) * width, x1 = x0 + width;
      if (acc[b])
        plot.rect(x0, 0, x1, static_cast<double>(acc[b]), kRawColour, "bar",
                  fmt::format("{} to {}: {} samples", format_number(x0, 4), format_number(x1, 4),
                              acc[b]));
      if (rej[b])
        plot.rect(x0, static_cast<double>(acc[b]), x1, static_cast<double>(acc[b] + rej[b]),
                  kRejectedColour, "bar", fmt::format("{} rejected", rej[b]));
    }
    plot.polyline(std::vector<Eigen::Vector2d>{{0, 0}, {0, 1.05 * static_cast<double>(top)}},
                  kFitColour, 1, true);
    if (have_rejected) plot.legend(kRejectedColour, "rejected");
    std::string cap = fmt::format(
        "All {} samples, {} bins of {} {}; the range is the 0.1st to 99.9th percentile.", n, bins,
        format_number(width, 3), svg::escape(cal_units));
    if (below + above)
      cap += fmt::format(" Outside it: {} below, {} above (largest |residual| {}).", below, above,
                         format_number(r.max_abs, 4));
    h += figure(plot, cap);
  }
  {
    std::vector<double> xa, ya;
    xa.reserve(n), ya.reserve(n);
    for (std::size_t i = 0; i < n; ++i)
      if (!rejected(i)) xa.push_back(xs[i]), ya.push_back(norm[i]);
    const auto bins = svg::min_max_bins(xa, ya, std::max<std::size_t>(in.thinning.series_bins, 1));
    std::vector<Eigen::Vector2d> rej;
    for (const auto i : rejected_idx) rej.emplace_back(xs[i], norm[i]);
    std::vector<double> yr = ya;
    for (const auto& p : rej) yr.push_back(p.y());
    yr.push_back(f);
    svg::PlotOptions o;
    o.id = "norm-series";
    o.title = "|m_cal| along the recording";
    o.x_label = x_label;
    o.y_label = fmt::format("|m_cal| ({})", cal_units);
    o.width_px = 540;
    o.height_px = 300;
    const svg::Range xr = svg::range_of(xs, 0.01);
    svg::Plot plot(o, xr, svg::range_of(yr));
    plot.envelope(bins, kCalColour, 1.2, "|m_cal|");
    if (!rej.empty()) plot.scatter(rej, kRejectedColour, 1.8, "rejected");
    plot.polyline(std::vector<Eigen::Vector2d>{{xr.lo, f}, {xr.hi, f}}, kFitColour, 1, true, "F");
    h += figure(plot, fmt::format("{} bins across the recording, each drawn from its smallest to "
                                  "its largest |m<sub>cal</sub>|{}.",
                                  bins.size(),
                                  have_rejected ? "; rejected samples in orange (thinned like "
                                                  "the scatter plots)"
                                                : ""));
  }
  h += "</div></section>\n";

  // Coverage of the sphere of directions.
  if (in.coverage) {
    const auto& cov = *in.coverage;
    svg::PlotOptions o;
    o.id = "coverage";
    o.title = fmt::format("coverage: {} of 100 cells reached", cov.covered_cells());
    o.x_label = "azimuth of m_cal from +X towards +Y (deg)";
    o.y_label = "z = cos(angle from +Z)";
    o.width_px = 700;
    o.height_px = 320;
    o.x_tick_values = {0, 90, 180, 270, 360};
    o.y_tick_values = {-1, -0.5, 0, 0.5, 1};
    svg::Plot plot(o, {0, 360}, {-1, 1});
    std::uint32_t top = 1;
    for (int c = 0; c < core::CoverageMap::kCells; ++c) top = std::max(top, cov.count(c));
    int first = 0;
    for (int b = 0; b < core::CoverageMap::kBands; ++b) {
      const int cells = core::CoverageMap::kBandCells[static_cast<std::size_t>(b)];
      const double z_top = 1.0 - 2.0 * first / core::CoverageMap::kCells;
      const double z_bottom = 1.0 - 2.0 * (first + cells) / core::CoverageMap::kCells;
      for (int k = 0; k < cells; ++k) {
        const int c = first + k;
        const std::uint32_t count = cov.count(c);
        std::string fill = "#e8412c";
        if (count > 0) {
          // Darker with more samples, on a log scale: 1 sample light, the fullest cell dark.
          const double t = std::log1p(count) / std::log1p(top);
          const int g = static_cast<int>(225 - 150 * t);
          fill = fmt::format("#{:02x}{:02x}{:02x}", g / 3, g, static_cast<int>(130 + 90 * (1 - t)));
        }
        plot.rect(360.0 * k / cells, z_bottom, 360.0 * (k + 1) / cells, z_top, fill,
                  count ? "cell" : "cell missing", fmt::format("cell {}: {} samples", c, count),
                  "#ffffff");
      }
      first += cells;
    }
    h += "<section id=\"coverage-map\"><h2>Coverage of the sphere of directions</h2>\n";
    h += figure(
        plot,
        "The 100 equal-area cells of core/coverage.hpp (bands of 1, 15, 34, 34, 15 and 1 cells "
        "from +Z to -Z) on a cylindrical equal-area map: every cell has the same area here as on "
        "the sphere. Red cells were never reached; darker cells hold more samples.");
    h += "</section>\n";
  }

  // Heading.
  if (in.heading && !in.heading->heading_deg.empty()) {
    const auto& hs = *in.heading;
    h += "<section id=\"heading\"><h2>Heading</h2>\n<div class=\"grid\">\n";
    const auto idx = svg::stride_indices(n, std::max<std::size_t>(in.thinning.scatter_points, 1));
    std::vector<Eigen::Vector2d> pts, ref;
    for (const auto i : idx) {
      pts.emplace_back(xs[i], hs.heading_deg[i]);
      if (hs.reference_deg) ref.emplace_back(xs[i], (*hs.reference_deg)[i]);
    }
    svg::PlotOptions o;
    o.id = "heading-series";
    o.title = "heading along the recording";
    o.x_label = x_label;
    o.y_label = "heading (deg)";
    o.width_px = 530;
    o.height_px = 300;
    o.y_tick_values = {0, 90, 180, 270, 360};
    const svg::Range xr = svg::range_of(xs, 0.01);
    svg::Plot plot(o, xr, {-8, 368});
    if (!ref.empty()) plot.scatter(ref, kRefColour, 1.6, hs.reference_label);
    plot.scatter(pts, kRawColour, 1.1, hs.label);
    h += figure(plot, idx.size() < n
                          ? fmt::format("Every {}th sample drawn ({} of {}).",
                                        format_number(double(n) / idx.size(), 3), idx.size(), n)
                          : std::string("All samples drawn."));
    if (hs.reference_deg) {
      std::vector<double> xd, d;
      double sum_sq = 0, max_abs = 0;
      for (std::size_t i = 0; i < n; ++i) {
        const double e = wrap_180(hs.heading_deg[i] - (*hs.reference_deg)[i]);
        if (!std::isfinite(e)) continue;
        xd.push_back(xs[i]), d.push_back(e);
        sum_sq += e * e;
        max_abs = std::max(max_abs, std::fabs(e));
      }
      const auto bins = svg::min_max_bins(xd, d, std::max<std::size_t>(in.thinning.series_bins, 1));
      svg::PlotOptions od;
      od.id = "heading-difference";
      od.title = fmt::format("{} - {}", hs.label, hs.reference_label);
      od.x_label = x_label;
      od.y_label = "difference (deg)";
      od.width_px = 530;
      od.height_px = 300;
      std::vector<double> yr = d;
      yr.push_back(1), yr.push_back(-1);
      svg::Plot pd(od, xr, svg::range_of(yr));
      pd.envelope(bins, kRefColour, 1.2);
      pd.polyline(std::vector<Eigen::Vector2d>{{xr.lo, 0}, {xr.hi, 0}}, "#555555", 1, true);
      const double rms = d.empty() ? 0 : std::sqrt(sum_sq / static_cast<double>(d.size()));
      h += figure(
          pd, fmt::format("Difference wrapped to [-180, 180) degrees over {} samples: rms "
                          "{} deg, largest {} deg; {} bins, smallest to largest each.",
                          d.size(), format_number(rms, 3), format_number(max_abs, 3), bins.size()));
    }
    h += "</div></section>\n";
  }

  h += fmt::format(
      "<footer>Made by <span class=\"mono\">magcal report</span>. Thinning for drawing: scatter "
      "plots show at most {} samples each (an even stride through the recording), series plots "
      "{} bins (minimum and maximum of each), the histogram every sample. The page is static: "
      "no script, no external file.</footer>\n",
      in.thinning.scatter_points, in.thinning.series_bins);
  h += "</body>\n</html>\n";
  return h;
}

void write_report(const std::string& path, const ReportInput& input) {
  write_file_atomically(path, render_report_html(input));
}

}  // namespace magcal::io
