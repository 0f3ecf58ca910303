#include "client/html_report.h"

#include <png.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "kernels/depth_image.h"
#include "kernels/text.h"

namespace rapidplan {
namespace {


std::string Number(double v) {
  if (v == 0) return "0";
  const double a = std::abs(v);
  if (a >= 1e5 || a < 1e-3) return Format("%.3g", v);
  if (a >= 100) return Format("%.0f", v);
  if (a >= 10) return Format("%.1f", v);
  return Format("%.3g", v);
}

struct Axis {
  double lo = 0, hi = 1;
  bool log = false;
  std::string label;
  double F(double v) const { return log ? std::log10(std::max(v, 1e-300)) : v; }
};

// "Nice" tick values covering [lo, hi].
std::vector<double> Ticks(const Axis& axis) {
  std::vector<double> ticks;
  if (axis.log) {
    for (int e = static_cast<int>(std::floor(std::log10(axis.lo))) - 1;
         e <= static_cast<int>(std::ceil(std::log10(axis.hi))); ++e) {
      for (double m : {1.0, 2.0, 5.0}) {
        const double v = m * std::pow(10.0, e);
        if (v >= axis.lo * 0.999 && v <= axis.hi * 1.001) ticks.push_back(v);
      }
    }
    if (ticks.size() > 9) {  // keep the powers of ten only
      std::vector<double> decades;
      for (double v : ticks) {
        const double m = v / std::pow(10.0, std::floor(std::log10(v) + 1e-9));
        if (std::abs(m - 1) < 1e-6) decades.push_back(v);
      }
      ticks = decades;
    }
    return ticks;
  }
  const double span = axis.hi - axis.lo;
  if (!(span > 0)) return {axis.lo};
  const double raw = span / 5;
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  double step = mag;
  for (double m : {1.0, 2.0, 5.0, 10.0}) {
    if (m * mag >= raw) {
      step = m * mag;
      break;
    }
  }
  for (double v = std::ceil(axis.lo / step) * step; v <= axis.hi + step * 1e-6; v += step) {
    ticks.push_back(std::abs(v) < step * 1e-9 ? 0 : v);
  }
  return ticks;
}

class Chart {
 public:
  static constexpr double kWidth = 720, kHeight = 280, kLeft = 70, kRight = 20, kTop = 30,
                          kBottom = 50;

  Chart(std::string id, std::string title, Axis x, Axis y)
      : id_(std::move(id)), title_(std::move(title)), x_(std::move(x)), y_(std::move(y)) {
    if (!(x_.hi > x_.lo)) x_.hi = x_.lo + (x_.log ? x_.lo : 1);
    if (!(y_.hi > y_.lo)) y_.hi = y_.lo + (y_.log ? y_.lo : 1);
  }

  double X(double v) const {
    return kLeft + (x_.F(v) - x_.F(x_.lo)) / (x_.F(x_.hi) - x_.F(x_.lo)) * (kWidth - kLeft - kRight);
  }
  double Y(double v) const {
    const double y = (y_.F(v) - y_.F(y_.lo)) / (y_.F(y_.hi) - y_.F(y_.lo));
    return kHeight - kBottom - std::clamp(y, 0.0, 1.0) * (kHeight - kTop - kBottom);
  }

  void Bar(double x0, double x1, double y, const char* colour) {
    const double px0 = X(x0), px1 = X(x1), py = Y(y);
    body_ += Format(
        "<rect class=\"bar\" x=\"%.2f\" y=\"%.2f\" width=\"%.2f\" height=\"%.2f\" "
        "fill=\"%s\"/>\n",
        px0, py, std::max(0.5, px1 - px0 - 0.5), kHeight - kBottom - py, colour);
  }
  void Line(const std::vector<std::pair<double, double>>& points, const char* colour,
            const char* dash = nullptr) {
    if (points.empty()) return;
    std::string pts;
    for (const auto& [x, y] : points) pts += Format("%.2f,%.2f ", X(x), Y(y));
    body_ += Format(
        "<polyline class=\"series\" fill=\"none\" stroke=\"%s\" stroke-width=\"1.8\"%s "
        "points=\"%s\"/>\n",
        colour, dash ? (std::string(" stroke-dasharray=\"") + dash + "\"").c_str() : "",
        pts.c_str());
  }
  void Dot(double x, double y, const char* colour) {
    body_ += Format("<circle class=\"dot\" cx=\"%.2f\" cy=\"%.2f\" r=\"1.8\" fill=\"%s\"/>\n", X(x),
                    Y(y), colour);
  }
  void Legend(const std::vector<std::pair<std::string, std::string>>& entries) {
    double x = kLeft + 10;
    for (const auto& [label, colour] : entries) {
      body_ += Format(
          "<rect x=\"%.1f\" y=\"%.1f\" width=\"12\" height=\"4\" fill=\"%s\"/>"
          "<text x=\"%.1f\" y=\"%.1f\" font-size=\"11\">%s</text>\n",
          x, kTop + 4, colour.c_str(), x + 16, kTop + 9, HtmlEscape(label).c_str());
      x += 30 + 7 * label.size();
    }
  }

  std::string Svg() const {
    std::string out = Format(
        "<svg id=\"%s\" class=\"chart\" xmlns=\"http://www.w3.org/2000/svg\" "
        "width=\"%.0f\" height=\"%.0f\" viewBox=\"0 0 %.0f %.0f\">\n",
        id_.c_str(), kWidth, kHeight, kWidth, kHeight);
    out += Format("<rect x=\"0\" y=\"0\" width=\"%.0f\" height=\"%.0f\" fill=\"white\"/>\n", kWidth,
                  kHeight);
    out += Format("<text x=\"%.0f\" y=\"18\" font-size=\"14\" font-weight=\"bold\">%s</text>\n",
                  kLeft, HtmlEscape(title_).c_str());
    const double x0 = kLeft, x1 = kWidth - kRight, y0 = kHeight - kBottom, y1 = kTop;
    for (double t : Ticks(x_)) {
      const double px = X(t);
      out += Format(
          "<line x1=\"%.2f\" y1=\"%.2f\" x2=\"%.2f\" y2=\"%.2f\" stroke=\"#ddd\"/>"
          "<text x=\"%.2f\" y=\"%.2f\" font-size=\"11\" text-anchor=\"middle\">%s</text>\n",
          px, y0, px, y1, px, y0 + 15, Number(t).c_str());
    }
    for (double t : Ticks(y_)) {
      const double py = Y(t);
      out += Format(
          "<line x1=\"%.2f\" y1=\"%.2f\" x2=\"%.2f\" y2=\"%.2f\" stroke=\"#ddd\"/>"
          "<text x=\"%.2f\" y=\"%.2f\" font-size=\"11\" text-anchor=\"end\">%s</text>\n",
          x0, py, x1, py, x0 - 5, py + 4, Number(t).c_str());
    }
    out += body_;
    out += Format(
        "<line x1=\"%.0f\" y1=\"%.0f\" x2=\"%.0f\" y2=\"%.0f\" stroke=\"black\"/>"
        "<line x1=\"%.0f\" y1=\"%.0f\" x2=\"%.0f\" y2=\"%.0f\" stroke=\"black\"/>\n",
        x0, y0, x1, y0, x0, y0, x0, y1);
    out += Format("<text x=\"%.0f\" y=\"%.0f\" font-size=\"12\" text-anchor=\"middle\">%s</text>\n",
                  (x0 + x1) / 2, kHeight - 12, HtmlEscape(x_.label).c_str());
    out += Format(
        "<text x=\"14\" y=\"%.0f\" font-size=\"12\" text-anchor=\"middle\" "
        "transform=\"rotate(-90 14 %.0f)\">%s</text>\n",
        (y0 + y1) / 2, (y0 + y1) / 2, HtmlEscape(y_.label).c_str());
    out += "</svg>\n";
    return out;
  }

 private:
  std::string id_, title_;
  Axis x_, y_;
  std::string body_;
};

// Regroups a log histogram into about `bars` equal-width bars on a log axis.
std::string LogHistogramChart(const std::string& id, const std::string& title,
                              const std::string& x_label, const std::string& y_label,
                              const LogHistogram& h, int bars) {
  double lo = std::max(h.min(), LogHistogram::kMin), hi = std::max(h.max(), lo * 1.05);
  lo /= 1.02;
  hi *= 1.02;
  const double ratio = std::pow(hi / lo, 1.0 / bars);
  std::vector<uint64_t> counts(bars, 0);
  for (std::size_t b = 0; b < h.counts().size(); ++b) {
    if (h.counts()[b] == 0) continue;
    const double centre = std::clamp(
        std::sqrt(LogHistogram::BucketLow(b) * LogHistogram::BucketHigh(b)), h.min(), h.max());
    const int bar = std::clamp(static_cast<int>(std::log(centre / lo) / std::log(ratio)), 0,
                               bars - 1);
    counts[bar] += h.counts()[b];
  }
  const uint64_t most = counts.empty() ? 1 : std::max<uint64_t>(1, *std::max_element(counts.begin(), counts.end()));
  Chart chart(id, title, Axis{lo, hi, true, x_label}, Axis{0, most * 1.1, false, y_label});
  for (int i = 0; i < bars; ++i) {
    if (counts[i] == 0) continue;
    chart.Bar(lo * std::pow(ratio, i), lo * std::pow(ratio, i + 1), counts[i], "#4878d0");
  }
  return chart.Svg();
}

std::string LatencyOverTime(const LoadtestReport& r) {
  double hi = 0, t_end = 0;
  for (const TimelinePoint& p : r.timeline) {
    hi = std::max(hi, p.max_ms);
    t_end = std::max(t_end, p.start_s + p.width_s);
  }
  Chart chart("latency-over-time", "Latency over time (per window of completions)",
              Axis{0, t_end, false, "time since the start (s)"},
              Axis{0, hi * 1.1, false, "latency (ms)"});
  std::vector<std::pair<double, double>> p50, p99;
  for (const TimelinePoint& p : r.timeline) {
    if (p.done == 0) continue;
    const double mid = p.start_s + p.width_s / 2;
    p50.emplace_back(mid, p.p50_ms);
    p99.emplace_back(mid, p.p99_ms);
    chart.Dot(mid, p.max_ms, "#999");
    chart.Dot(mid, p.p50_ms, "#4878d0");
    chart.Dot(mid, p.p99_ms, "#d65f5f");
  }
  chart.Line(p50, "#4878d0");
  chart.Line(p99, "#d65f5f");
  chart.Legend({{"p50", "#4878d0"}, {"p99", "#d65f5f"}, {"max", "#999"}});
  return chart.Svg();
}

std::string ThroughputOverTime(const LoadtestReport& r) {
  double hi = 0, t_end = 0;
  for (const TimelinePoint& p : r.timeline) {
    hi = std::max(hi, p.done / p.width_s);
    t_end = std::max(t_end, p.start_s + p.width_s);
  }
  const LoadtestOptions& s = r.settings;
  std::vector<std::pair<double, double>> target;
  if (s.open_loop) {
    const int n = 200;
    for (int i = 0; i <= n; ++i) {
      const double t = t_end * i / n;
      target.emplace_back(t, s.schedule.RateAt(t));
      hi = std::max(hi, s.schedule.RateAt(t));
    }
  }
  Chart chart("throughput-over-time", "Throughput over time (answers per second, per window)",
              Axis{0, t_end, false, "time since the start (s)"},
              Axis{0, hi * 1.1, false, "requests / s"});
  std::vector<std::pair<double, double>> done, errors;
  for (const TimelinePoint& p : r.timeline) {
    const double mid = p.start_s + p.width_s / 2;
    done.emplace_back(mid, p.done / p.width_s);
    errors.emplace_back(mid, p.errors / p.width_s);
  }
  chart.Line(done, "#4878d0");
  chart.Line(errors, "#d65f5f");
  if (!target.empty()) chart.Line(target, "#333", "5,4");
  if (!target.empty()) {
    chart.Legend({{"answers/s", "#4878d0"}, {"errors/s", "#d65f5f"}, {"target rate", "#333"}});
  } else {
    chart.Legend({{"answers/s", "#4878d0"}, {"errors/s", "#d65f5f"}});
  }
  return chart.Svg();
}

// A depth image (near bright, far dark; no-return pixels magenta, filled sensor holes violet,
// too-close pixels red) with the focal point's path projected onto it.
std::string DepthExampleSvg(const DepthExample& e, int k) {
  const DepthImage& image = *e.problem->depth->image;
  const int w = image.width(), h = image.height();
  const double range = image.options().max_range;
  std::vector<uint8_t> pixels(static_cast<std::size_t>(w) * h * 3);
  for (int row = 0; row < h; ++row) {
    for (int col = 0; col < w; ++col) {
      uint8_t* rgb = &pixels[(static_cast<std::size_t>(row) * w + col) * 3];
      const DepthImage::PixelKind kind = image.kind(col, row);
      if (kind == DepthImage::PixelKind::kNoReturn) {
        rgb[0] = 220, rgb[1] = 40, rgb[2] = 220;
        continue;
      }
      if (kind == DepthImage::PixelKind::kTooClose) {
        rgb[0] = 230, rgb[1] = 30, rgb[2] = 30;
        continue;
      }
      const double d = std::min<double>(image.OccupiedFrom(col, row), range);
      const uint8_t shade = static_cast<uint8_t>(30 + 225 * (1.0 - std::clamp(d / range, 0.0, 1.0)));
      rgb[0] = rgb[1] = rgb[2] = shade;
      if (kind == DepthImage::PixelKind::kFilledHole) rgb[0] = shade / 2 + 60, rgb[1] = shade / 3, rgb[2] = 200;
    }
  }
  const std::string png = EncodeRgb8Png(w, h, pixels);
  const double scale = 480.0 / w;  // shown 480 px wide
  const double sw = w * scale, sh = h * scale;
  std::string out = Format(
      "<svg id=\"depth-example-%d\" class=\"depth\" xmlns=\"http://www.w3.org/2000/svg\" "
      "width=\"%.0f\" height=\"%.0f\" viewBox=\"0 0 %.0f %.0f\">\n",
      k, sw, sh, sw, sh);
  out += Format(
      "<image x=\"0\" y=\"0\" width=\"%.0f\" height=\"%.0f\" preserveAspectRatio=\"none\" "
      "href=\"data:image/png;base64,%s\"/>\n",
      sw, sh, Base64(png).c_str());
  const Trajectory s_C = FocalPointPath(e.trajectory);
  std::string pts;
  const int n = 100;
  double u = 0, v = 0;
  for (int i = 0; i <= n; ++i) {
    const Vec3 p = s_C.Position(s_C.duration * i / n);
    if (!(p.z() > 1e-3)) continue;
    image.Project(p, &u, &v);
    pts += Format("%.1f,%.1f ", (u + 0.5) * scale, (v + 0.5) * scale);
  }
  out += Format(
      "<polyline class=\"trajectory\" fill=\"none\" stroke=\"#ffb000\" stroke-width=\"2.5\" "
      "points=\"%s\"/>\n",
      pts.c_str());
  const Vec3 end = s_C.Position(s_C.duration);
  if (end.z() > 1e-3) {
    image.Project(end, &u, &v);
    out += Format("<circle cx=\"%.1f\" cy=\"%.1f\" r=\"5\" fill=\"#d62728\"/>\n", (u + 0.5) * scale,
                  (v + 0.5) * scale);
  }
  out += "</svg>\n";
  return out;
}

std::string Row(const std::string& name, const std::string& value) {
  return "<tr><th>" + HtmlEscape(name) + "</th><td>" + HtmlEscape(value) + "</td></tr>\n";
}

void PngWrite(png_structp png, png_bytep data, png_size_t length) {
  static_cast<std::string*>(png_get_io_ptr(png))->append(reinterpret_cast<char*>(data), length);
}
void PngFlush(png_structp) {}

}  // namespace

namespace {

std::string EncodePng8(int width, int height, int channels, const std::vector<uint8_t>& pixels) {
  if (width <= 0 || height <= 0 ||
      pixels.size() != static_cast<std::size_t>(width) * height * channels) {
    return "";
  }
  std::string out;
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
  if (!png) return "";
  png_infop info = png_create_info_struct(png);
  if (!info || setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, info ? &info : nullptr);
    return "";
  }
  png_set_write_fn(png, &out, PngWrite, PngFlush);
  png_set_IHDR(png, info, width, height, 8, channels == 3 ? PNG_COLOR_TYPE_RGB : PNG_COLOR_TYPE_GRAY,
               PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_write_info(png, info);
  for (int row = 0; row < height; ++row) {
    png_write_row(png, const_cast<png_bytep>(pixels.data() +
                                             static_cast<std::size_t>(row) * width * channels));
  }
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  return out;
}

}  // namespace

std::string EncodeGray8Png(int width, int height, const std::vector<uint8_t>& pixels) {
  return EncodePng8(width, height, 1, pixels);
}

std::string EncodeRgb8Png(int width, int height, const std::vector<uint8_t>& pixels) {
  return EncodePng8(width, height, 3, pixels);
}

std::string HtmlEscape(const std::string& text) {
  std::string out;
  for (char c : text) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      default: out += c;
    }
  }
  return out;
}

std::string Base64(const std::string& bytes) {
  static const char* kTable = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  std::size_t i = 0;
  for (; i + 2 < bytes.size(); i += 3) {
    const uint32_t n = (uint8_t(bytes[i]) << 16) | (uint8_t(bytes[i + 1]) << 8) | uint8_t(bytes[i + 2]);
    out += kTable[n >> 18];
    out += kTable[(n >> 12) & 63];
    out += kTable[(n >> 6) & 63];
    out += kTable[n & 63];
  }
  if (i + 1 == bytes.size()) {
    const uint32_t n = uint8_t(bytes[i]) << 16;
    out += kTable[n >> 18];
    out += kTable[(n >> 12) & 63];
    out += "==";
  } else if (i + 2 == bytes.size()) {
    const uint32_t n = (uint8_t(bytes[i]) << 16) | (uint8_t(bytes[i + 1]) << 8);
    out += kTable[n >> 18];
    out += kTable[(n >> 12) & 63];
    out += kTable[(n >> 6) & 63];
    out += '=';
  }
  return out;
}

namespace {

// The page's head: title and style sheet.
std::string PageHead(const LoadtestOptions& s) {
  return "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\n"
         "<title>rapidplan load test: " +
         HtmlEscape(s.scenario) +
         "</title>\n"
         "<style>body{font-family:sans-serif;margin:20px;max-width:900px}"
         "table{border-collapse:collapse;margin:8px 0}th,td{border:1px solid #ccc;padding:3px 8px;"
         "text-align:left;font-size:13px}th{background:#f4f4f4}svg{display:block;margin:10px 0}"
         ".bad{color:#b00;font-weight:bold}</style>\n</head><body>\n";
}

// The summary table: settings, throughput, latency, status codes, planner and checker figures.
void AppendSummaryTable(const LoadtestReport& r, std::string* out) {
  const LoadtestOptions& s = r.settings;
  const LatencySummary& l = r.latency;
  *out += "<h1>rapidplan load test</h1>\n<h2>Summary</h2>\n<table id=\"summary\">\n";
  *out += Row("target", s.target);
  *out += Row("scenario (seed)", s.scenario + " (" + std::to_string(s.seed) + ")");
  *out += Row("load model", DescribeLoadModel(s));
  *out += Row("requests counted", std::to_string(r.count));
  if (r.warmup_count) *out += Row("warmup (not counted)", std::to_string(r.warmup_count));
  *out += Row("total", Format("%.3f s", r.total_s));
  *out += Row("requests/s (achieved)", Format("%.1f", r.rps));
  if (s.open_loop) {
    *out += Row("offered requests/s", Format("%.1f", r.offered_rps));
    *out +=
        Row("late / not sent",
            Format("%llu / %llu (worst lateness %.1f ms)", static_cast<unsigned long long>(r.late),
                   static_cast<unsigned long long>(r.not_sent), r.max_lateness_ms));
  }
  *out += Row("latency min / mean / max",
              Format("%.3f / %.3f / %.3f ms", l.min_ms, l.mean_ms, l.max_ms));
  *out += Row("latency p50 / p90 / p99 / p99.9",
              Format("%.3f / %.3f / %.3f / %.3f ms", l.p50_ms, l.p90_ms, l.p99_ms, l.p999_ms));
  std::string codes;
  for (const auto& [code, count] : r.status_codes) {
    codes += (codes.empty() ? "" : ", ") + code + " " + std::to_string(count);
  }
  *out += Row("status codes", codes);
  std::string targets;
  for (const auto& [peer, count] : r.targets) {
    targets += (targets.empty() ? "" : ", ") + peer + " " + std::to_string(count);
  }
  *out += Row("served by", targets);
  const PlannerSummary& p = r.planner;
  *out += Row("planner",
              Format("mean candidates %.1f, mean pyramids %.1f, found %.1f %%, mean planning "
                     "time %.3f ms (server side)",
                     p.mean_candidates, p.mean_pyramids, 100 * p.found_fraction, p.mean_plan_ms));
  if (!p.diagnostics.empty()) {
    std::string shares;
    for (const auto& [code, count] : p.diagnostics) {
      shares += (shares.empty() ? "" : ", ") + code + " " +
                Format("%.1f %%", p.problems ? 100.0 * count / p.problems : 0.0);
    }
    *out += Row("diagnostics (share of answers)", shares);
  }
  if (r.settings.rpc == "check") {
    const CheckSummary& k = r.check;
    *out +=
        Row("check", Format("%u trajectories a call, %.0f labelled per second; FREE %llu, COLLIDES "
                            "%llu, UNDECIDED %llu; %.3f us per fast check (server side)",
                            r.settings.trajectories_per_call, k.trajectories_per_s,
                            static_cast<unsigned long long>(k.free),
                            static_cast<unsigned long long>(k.collides),
                            static_cast<unsigned long long>(k.undecided), k.mean_fast_us));
  }
  *out += "</table>\n";
}

void AppendErrors(const LoadtestReport& r, std::string* out) {
  if (r.errors.empty()) return;
  *out += "<h2>Errors</h2>\n<table>\n";
  for (const auto& [message, count] : r.errors) *out += Row(std::to_string(count), message);
  *out += "</table>\n";
}

// --verify: the counts by kind and the examples (nothing without it).
void AppendVerification(const LoadtestReport& r, std::string* out) {
  if (!r.verified) return;
  const VerificationSummary& v = r.verification;
  *out += "<h2>Verification</h2>\n<table id=\"verification\">\n";
  *out += Row("checked", Format("%llu of %llu returned trajectories (%llu skipped: queue full)",
                                static_cast<unsigned long long>(v.checked),
                                static_cast<unsigned long long>(v.submitted),
                                static_cast<unsigned long long>(v.skipped_queue_full)));
  for (const auto& [kind, count] : v.violations) *out += Row(kind, std::to_string(count));
  *out += "</table>\n";
  const uint64_t bad = v.total_violations();
  *out += bad || v.skipped_queue_full
              ? "<p class=\"bad\">" + std::to_string(bad) + " violations</p>\n"
              : "<p>No violation.</p>\n";
  for (const std::string& e : v.examples) *out += "<p class=\"bad\">" + HtmlEscape(e) + "</p>\n";
}

void AppendCharts(const LoadtestReport& r, std::string* out) {
  *out += "<h2>Charts</h2>\n";
  if (r.latency_histogram.count() > 0) {
    *out += LogHistogramChart("latency-histogram", "Latency histogram", "latency (ms, log scale)",
                              "requests", r.latency_histogram, 40);
  }
  if (!r.timeline.empty()) {
    *out += LatencyOverTime(r);
    *out += ThroughputOverTime(r);
  }
  if (r.candidates_histogram.count() > 0) {
    *out += LogHistogramChart("candidates-distribution", "Candidates evaluated per answer",
                              "candidates (log scale)", "answers", r.candidates_histogram, 30);
  }
}

// One row a step of a stepped or ramped schedule (none for a constant rate).
void AppendScheduleSteps(const LoadtestReport& r, std::string* out) {
  if (r.steps.empty() || r.settings.schedule.kind == LoadSchedule::Kind::kConst) return;
  *out +=
      "<h2>Schedule steps</h2>\n<table id=\"steps\"><tr><th>start (s)</th><th>target/s</th>"
      "<th>achieved/s</th><th>late</th><th>not sent</th><th>errors</th><th>p50 (ms)</th>"
      "<th>p99 (ms)</th></tr>\n";
  for (const StepReport& st : r.steps) {
    *out += Format(
        "<tr><td>%.2f</td><td>%.1f</td><td>%.1f</td><td>%llu</td><td>%llu</td><td>%llu</td>"
        "<td>%.3f</td><td>%.3f</td></tr>\n",
        st.start_s, st.target_rps, st.achieved_rps, static_cast<unsigned long long>(st.late),
        static_cast<unsigned long long>(st.not_sent), static_cast<unsigned long long>(st.errors),
        st.p50_ms, st.p99_ms);
  }
  *out += "</table>\n";
}

// Depth scenarios: a few images with the returned trajectories drawn on them.
void AppendDepthExamples(const LoadtestReport& r, std::string* out) {
  if (r.depth_examples.empty()) return;
  *out +=
      "<h2>Depth images with the returned trajectories</h2>\n<p>Near is bright, far is "
      "dark; magenta pixels have no return (unknown beyond the no-return rule's depth), "
      "violet ones are sensor holes filled at their rim's depth, red ones read too close; "
      "the orange line is the focal point's path projected onto the image, the red dot its "
      "end.</p>\n";
  for (std::size_t k = 0; k < r.depth_examples.size(); ++k) {
    const DepthOptions& o = r.depth_examples[k].problem->depth->image->options();
    const char* rule = o.no_return == DepthOptions::NoReturn::kUnknown ? "unknown from min range"
                       : o.no_return == DepthOptions::NoReturn::kFreeToMaxRange
                           ? "free to max range"
                           : "unknown beyond the near field";
    *out += Format(
        "<p>request %llu; depth options: scale %g m, range %g-%g m, near field %g m, "
        "no return %s, holes %s</p>\n",
        static_cast<unsigned long long>(r.depth_examples[k].index), o.depth_scale, o.min_range,
        o.max_range, o.fov_free_within, rule,
        o.hole_fill == DepthOptions::HoleFill::kNone
            ? "not filled"
            : Format("filled up to %d px", o.max_hole_width).c_str());
    *out += DepthExampleSvg(r.depth_examples[k], static_cast<int>(k));
  }
}

}  // namespace

std::string LoadtestReportToHtml(const LoadtestReport& r) {
  std::string out = PageHead(r.settings);
  AppendSummaryTable(r, &out);
  AppendErrors(r, &out);
  AppendVerification(r, &out);
  AppendCharts(r, &out);
  AppendScheduleSteps(r, &out);
  AppendDepthExamples(r, &out);
  out += "</body></html>\n";
  return out;
}

}  // namespace rapidplan
