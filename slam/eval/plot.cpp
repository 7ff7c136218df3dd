#include "slam/eval/plot.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <utility>
#include <vector>

#include "slam/eval/error.hpp"

namespace slam::eval {
namespace {

constexpr const char* kGroundTruthColor = "#2166ac";
constexpr const char* kEstimateColor = "#d6604d";
constexpr const char* kErrorColor = "#8f8f8f";
constexpr const char* kFont = "DejaVu Sans, Helvetica, Arial, sans-serif";

struct Plane {
  int u;  // coordinate index drawn to the right
  int v;  // coordinate index drawn upwards
};

Plane plane_axes(PlotPlane plane) {
  switch (plane) {
    case PlotPlane::kXY:
      return {0, 1};
    case PlotPlane::kXZ:
      return {0, 2};
    case PlotPlane::kYZ:
      return {1, 2};
  }
  return {0, 1};
}

const char* axis_name(int i) { return i == 0 ? "x" : i == 1 ? "y" : "z"; }

std::string xml_escape(std::string_view s) {
  std::string out;
  out.reserve(s.size());
  for (const char c : s) {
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
        out += "&apos;";
        break;
      default:
        // Control characters are not allowed in XML 1.0 text.
        if (static_cast<unsigned char>(c) >= 0x20 || c == '\t') out += c;
    }
  }
  return out;
}

/// A long label keeps its tail (the file name), with a leading ellipsis.
std::string shorten(const std::string& s, std::size_t max_chars) {
  if (s.size() <= max_chars) return s;
  return "\xE2\x80\xA6" + s.substr(s.size() - (max_chars - 1));
}

std::string fmt(const char* format, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, format, v);
  return buf;
}

/// Pixel coordinate with 0.1 px resolution.
std::string px(double v) { return fmt("%.1f", v); }

/// Metres for a title: 3 significant digits, scientific when tiny.
std::string metres(double v) {
  if (v != 0.0 && std::abs(v) < 1e-4) return fmt("%.2e", v) + " m";
  if (std::abs(v) < 1.0) return fmt("%.4f", v) + " m";
  return fmt("%.3f", v) + " m";
}

/// Of 1, 2 and 5 times a power of ten, the one nearest to `raw` on a log scale.
double nice_step(double raw) {
  const double e = std::pow(10.0, std::floor(std::log10(raw)));
  double best = e;
  for (const double f : {1.0, 2.0, 5.0, 10.0}) {
    if (std::abs(std::log(f * e / raw)) < std::abs(std::log(best / raw))) best = f * e;
  }
  return best;
}

/// Rough advance width of a text in the sans-serif font (px).
double text_width(std::string_view s, double font_px) {
  return 0.55 * font_px * static_cast<double>(s.size());
}

/// Maps world (u, v) in metres to pixels, one scale for both axes.
struct View {
  double cx_px, cy_px;  // pixel centre of the plot area
  double cu, cv;        // world centre (m)
  double s;             // px per metre
  double x(double u) const { return cx_px + (u - cu) * s; }
  double y(double v) const { return cy_px - (v - cv) * s; }
};

/// A polyline's points attribute, dropping points closer than `min_px` to the last one kept.
std::string polyline_points(const std::vector<Eigen::Vector2d>& pts, const View& view,
                            double min_px) {
  std::string out;
  out.reserve(pts.size() * 12);
  double last_x = std::numeric_limits<double>::quiet_NaN();
  double last_y = last_x;
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const double x = view.x(pts[i].x());
    const double y = view.y(pts[i].y());
    const bool keep = i == 0 || i + 1 == pts.size() || std::hypot(x - last_x, y - last_y) >= min_px;
    if (!keep) continue;
    if (!out.empty()) out += ' ';
    out += px(x) + "," + px(y);
    last_x = x;
    last_y = y;
  }
  return out;
}

void markers(std::string& svg, const std::vector<Eigen::Vector2d>& pts, const View& view,
             const char* color, double r, const char* cls) {
  if (pts.empty()) return;
  const Eigen::Vector2d& a = pts.front();
  const Eigen::Vector2d& b = pts.back();
  svg += "  <g class=\"" + std::string(cls) + "-markers\" stroke=\"white\" stroke-width=\"" +
         px(0.3 * r) + "\" fill=\"" + color + "\">\n";
  svg += "    <circle class=\"start\" cx=\"" + px(view.x(a.x())) + "\" cy=\"" + px(view.y(a.y())) +
         "\" r=\"" + px(r) + "\"/>\n";
  svg += "    <rect class=\"end\" x=\"" + px(view.x(b.x()) - r) + "\" y=\"" +
         px(view.y(b.y()) - r) + "\" width=\"" + px(2 * r) + "\" height=\"" + px(2 * r) + "\"/>\n";
  svg += "  </g>\n";
}

}  // namespace

std::string_view to_string(PlotPlane plane) {
  switch (plane) {
    case PlotPlane::kXY:
      return "xy";
    case PlotPlane::kXZ:
      return "xz";
    case PlotPlane::kYZ:
      return "yz";
  }
  return "?";
}

PlotPlane dominant_plane(std::span<const api::StampedPose> poses) {
  if (poses.empty()) return PlotPlane::kXY;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : poses) mean += p.p;
  mean /= static_cast<double>(poses.size());
  Eigen::Vector3d var = Eigen::Vector3d::Zero();
  for (const auto& p : poses) var += (p.p - mean).cwiseAbs2();
  // Drop the axis of least variance; on ties keep x-y.
  if (var.z() <= var.x() && var.z() <= var.y()) return PlotPlane::kXY;
  return var.y() <= var.x() ? PlotPlane::kXZ : PlotPlane::kYZ;
}

std::string render_trajectory_svg(std::span<const api::StampedPose> gt,
                                  std::span<const api::StampedPose> est, const AteResult& ate,
                                  const PlotOptions& options) {
  const int W = std::max(options.width_px, 300);
  const int H = std::max(options.height_px, 250);
  const Plane plane = plane_axes(options.plane);
  for (const AtePair& p : ate.pairs) {
    if (p.gt_index >= gt.size() || p.est_index >= est.size()) {
      throw EvalError(
          "render_trajectory_svg: the ATE result does not belong to these trajectories");
    }
  }

  auto project = [&](const Eigen::Vector3d& p) { return Eigen::Vector2d(p[plane.u], p[plane.v]); };
  std::vector<Eigen::Vector2d> gt_uv;
  std::vector<Eigen::Vector2d> est_uv;
  gt_uv.reserve(gt.size());
  est_uv.reserve(est.size());
  for (const auto& p : gt) gt_uv.push_back(project(p.p));
  for (const auto& p : est) est_uv.push_back(project(aligned_position(ate, p.p)));

  // Layout: header (title, subtitle, legend) on top, axis labels left and below.
  const double unit = std::min(W, H) / 700.0;  // line widths and markers follow the canvas size
  const double left = 74;
  const double right = W - 22.0;
  const double top = 96;
  const double bottom = H - 54.0;
  const double pw = right - left;
  const double ph = bottom - top;

  // Equal scale: fit the data's bounding box with a margin, centred.
  Eigen::Vector2d lo = Eigen::Vector2d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector2d hi = -lo;
  for (const auto* pts : {&gt_uv, &est_uv}) {
    for (const auto& p : *pts) {
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
  }
  if (!(lo.x() <= hi.x())) lo = hi = Eigen::Vector2d::Zero();
  const Eigen::Vector2d span = hi - lo;
  const double extent = std::max({span.x(), span.y(), 1e-6});
  const double span_u = std::max(span.x(), 0.05 * extent) * 1.08;
  const double span_v = std::max(span.y(), 0.05 * extent) * 1.08;
  View view{left + pw / 2, top + ph / 2, 0.5 * (lo.x() + hi.x()), 0.5 * (lo.y() + hi.y()),
            std::min(pw / span_u, ph / span_v)};

  const double step = nice_step(90.0 * unit / view.s);  // grid lines ~90 px apart
  const int decimals = std::max(0, static_cast<int>(-std::floor(std::log10(step) + 1e-9)));
  const std::string label_format = "%." + std::to_string(decimals) + "f";
  auto tick_label = [&](double value) {
    if (std::abs(value) < 1e-6 * step) value = 0.0;  // no "-0.0"
    return fmt(label_format.c_str(), value);
  };

  // Title labels: as long as the title line fits (17 px bold, ~0.62 em a character); when both
  // do not, the shorter keeps up to half and the longer gets the rest.
  std::string gt_label =
      options.groundtruth_label.empty() ? "ground truth" : options.groundtruth_label;
  std::string est_label = options.estimate_label.empty() ? "estimate" : options.estimate_label;
  {
    const auto budget = static_cast<std::size_t>(std::max(40.0, (W - 40) / (0.62 * 17) - 24));
    if (gt_label.size() + est_label.size() > budget) {
      std::string& shorter = gt_label.size() <= est_label.size() ? gt_label : est_label;
      std::string& longer = &shorter == &gt_label ? est_label : gt_label;
      shorter = shorten(shorter, budget / 2);
      longer = shorten(longer, budget - shorter.size());
    }
  }
  const std::string align_text = ate.options.align == AlignmentKind::kNone
                                     ? "no alignment"
                                     : std::string(to_string(ate.options.align)) + " alignment" +
                                           (ate.options.align == AlignmentKind::kSim3
                                                ? " (scale " + fmt("%.4f", ate.T_gt_est.scale) + ")"
                                                : "");
  const std::string plane_text = std::string(axis_name(plane.u)) + "-" + axis_name(plane.v) +
                                 (options.plane == PlotPlane::kXY ? " (top-down)" : "") + " view";

  std::string svg;
  svg.reserve(64 * 1024 + (gt.size() + est.size()) * 14 + ate.pairs.size() * 28);
  svg += "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n";
  svg += "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" + std::to_string(W) + "\" height=\"" +
         std::to_string(H) + "\" viewBox=\"0 0 " + std::to_string(W) + " " + std::to_string(H) +
         "\" font-family=\"" + kFont + "\">\n";
  svg += "  <title>" + xml_escape("ATE of " + est_label + " against " + gt_label) + "</title>\n";
  svg += "  <defs><clipPath id=\"plot-area\"><rect x=\"" + px(left) + "\" y=\"" + px(top) +
         "\" width=\"" + px(pw) + "\" height=\"" + px(ph) + "\"/></clipPath></defs>\n";
  svg += "  <rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";

  // Header.
  svg += "  <text class=\"title\" x=\"" + px(W / 2.0) +
         "\" y=\"30\" text-anchor=\"middle\" font-size=\"17\" font-weight=\"bold\" "
         "fill=\"#222\">" +
         xml_escape("ATE RMSE " + metres(ate.error_m.rmse) + " \xE2\x80\x94 " + est_label + " vs " +
                    gt_label) +
         "</text>\n";
  svg += "  <text class=\"subtitle\" x=\"" + px(W / 2.0) +
         "\" y=\"51\" text-anchor=\"middle\" font-size=\"12.5\" fill=\"#555\">" +
         xml_escape(std::to_string(ate.pairs.size()) + " associated pairs \xC2\xB7 " + align_text +
                    " \xC2\xB7 mean " + metres(ate.error_m.mean) + ", max " +
                    metres(ate.error_m.max) + " \xC2\xB7 " + plane_text) +
         "</text>\n";

  // Legend: one row of (swatch, label) items, centred.
  {
    struct Item {
      std::string kind;  // "line" or "start" / "end"
      std::string color;
      double width;
      std::string label;
    };
    const std::vector<Item> items = {
        {"line", kGroundTruthColor, 2.4, "ground truth"},
        {"line", kEstimateColor, 2.0,
         ate.options.align == AlignmentKind::kNone
             ? "estimate"
             : "estimate (" + std::string(to_string(ate.options.align)) + "-aligned)"},
        {"line", kErrorColor, 1.2, "error of each pair"},
        {"start", "#555", 0, "start"},
        {"end", "#555", 0, "end"},
    };
    const double font = 12.5;
    const double gap = 20;
    auto swatch = [](const Item& it) { return it.kind == "line" ? 24.0 : 11.0; };
    auto advance = [&](const Item& it) { return swatch(it) + 6 + text_width(it.label, font); };
    double total = -gap;
    for (const Item& it : items) total += advance(it) + gap;
    double x = W / 2.0 - total / 2;
    const double y = 76;
    svg += "  <g class=\"legend\" font-size=\"12.5\" fill=\"#333\">\n";
    for (const Item& it : items) {
      const double mid = x + swatch(it) / 2;
      if (it.kind == "line") {
        svg += "    <line x1=\"" + px(x) + "\" y1=\"" + px(y - 4) + "\" x2=\"" +
               px(x + swatch(it)) + "\" y2=\"" + px(y - 4) + "\" stroke=\"" + it.color +
               "\" stroke-width=\"" + px(it.width) + "\"/>\n";
      } else if (it.kind == "start") {
        svg += "    <circle cx=\"" + px(mid) + "\" cy=\"" + px(y - 4) + "\" r=\"5\" fill=\"" +
               it.color + "\"/>\n";
      } else {
        svg += "    <rect x=\"" + px(mid - 4.5) + "\" y=\"" + px(y - 8.5) +
               "\" width=\"9\" height=\"9\" fill=\"" + it.color + "\"/>\n";
      }
      svg += "    <text x=\"" + px(x + swatch(it) + 6) + "\" y=\"" + px(y) + "\">" +
             xml_escape(it.label) + "</text>\n";
      x += advance(it) + gap;
    }
    svg += "  </g>\n";
  }

  // Grid with metre labels.
  const double u_min = view.cu - pw / (2 * view.s);
  const double u_max = view.cu + pw / (2 * view.s);
  const double v_min = view.cv - ph / (2 * view.s);
  const double v_max = view.cv + ph / (2 * view.s);
  svg += "  <g class=\"grid\" stroke=\"#e4e4e4\" stroke-width=\"1\">\n";
  std::string labels;
  for (double u = std::ceil(u_min / step) * step; u <= u_max; u += step) {
    const double x = view.x(u);
    svg += "    <line x1=\"" + px(x) + "\" y1=\"" + px(top) + "\" x2=\"" + px(x) + "\" y2=\"" +
           px(bottom) + "\"/>\n";
    labels += "    <text x=\"" + px(x) + "\" y=\"" + px(bottom + 17) +
              "\" text-anchor=\"middle\">" + tick_label(u) + "</text>\n";
  }
  for (double v = std::ceil(v_min / step) * step; v <= v_max; v += step) {
    const double y = view.y(v);
    svg += "    <line x1=\"" + px(left) + "\" y1=\"" + px(y) + "\" x2=\"" + px(right) + "\" y2=\"" +
           px(y) + "\"/>\n";
    labels += "    <text x=\"" + px(left - 7) + "\" y=\"" + px(y + 4) + "\" text-anchor=\"end\">" +
              tick_label(v) + "</text>\n";
  }
  svg += "  </g>\n";
  svg += "  <g class=\"tick-labels\" font-size=\"11.5\" fill=\"#555\">\n" + labels + "  </g>\n";
  svg += "  <text class=\"axis-label\" x=\"" + px(left + pw / 2) + "\" y=\"" + px(H - 12.0) +
         "\" text-anchor=\"middle\" font-size=\"13\" fill=\"#333\">" + axis_name(plane.u) +
         " [m]</text>\n";
  svg += "  <text class=\"axis-label\" x=\"18\" y=\"" + px(top + ph / 2) +
         "\" text-anchor=\"middle\" font-size=\"13\" fill=\"#333\" transform=\"rotate(-90 18 " +
         px(top + ph / 2) + ")\">" + axis_name(plane.v) + " [m]</text>\n";

  // Data, clipped to the plot area: errors below, ground truth, estimate on top.
  svg +=
      "  <g clip-path=\"url(#plot-area)\" fill=\"none\" stroke-linejoin=\"round\" "
      "stroke-linecap=\"round\">\n";
  {
    std::string d;
    d.reserve(ate.pairs.size() * 28);
    for (const AtePair& p : ate.pairs) {
      const Eigen::Vector2d& a = gt_uv[p.gt_index];
      const Eigen::Vector2d& b = est_uv[p.est_index];
      const double xa = view.x(a.x()), ya = view.y(a.y()), xb = view.x(b.x()), yb = view.y(b.y());
      if (std::hypot(xb - xa, yb - ya) < 0.25) continue;  // invisible
      d += "M" + px(xa) + " " + px(ya) + "L" + px(xb) + " " + px(yb);
    }
    if (!d.empty()) {
      svg += "    <path class=\"errors\" stroke=\"" + std::string(kErrorColor) +
             "\" stroke-width=\"" + px(std::max(0.6, 0.8 * unit)) +
             "\" stroke-opacity=\"0.75\" d=\"" + d + "\"/>\n";
    }
  }
  svg += "    <polyline class=\"groundtruth\" stroke=\"" + std::string(kGroundTruthColor) +
         "\" stroke-width=\"" + px(2.2 * unit) + "\" points=\"" +
         polyline_points(gt_uv, view, 0.4) + "\"/>\n";
  svg += "    <polyline class=\"estimate\" stroke=\"" + std::string(kEstimateColor) +
         "\" stroke-width=\"" + px(1.5 * unit) + "\" stroke-opacity=\"0.95\" points=\"" +
         polyline_points(est_uv, view, 0.4) + "\"/>\n";
  svg += "  </g>\n";
  markers(svg, gt_uv, view, kGroundTruthColor, 5.5 * unit, "groundtruth");
  markers(svg, est_uv, view, kEstimateColor, 4.5 * unit, "estimate");

  // Frame and scale bar.
  svg += "  <rect class=\"frame\" x=\"" + px(left) + "\" y=\"" + px(top) + "\" width=\"" + px(pw) +
         "\" height=\"" + px(ph) + "\" fill=\"none\" stroke=\"#9a9a9a\" stroke-width=\"1\"/>\n";
  {
    const double len = step * view.s;
    const double x1 = right - 18;
    const double x0 = x1 - len;
    const double y = bottom - 16;
    const std::string text = tick_label(step) + " m";
    const double box_w = std::max(len, text_width(text, 12)) + 16;
    svg += "  <g class=\"scale-bar\">\n";
    svg += "    <rect x=\"" + px((x0 + x1) / 2 - box_w / 2) + "\" y=\"" + px(y - 27) +
           "\" width=\"" + px(box_w) +
           "\" height=\"36\" rx=\"3\" fill=\"white\" "
           "fill-opacity=\"0.85\"/>\n";
    svg += "    <path d=\"M" + px(x0) + " " + px(y - 6) + "V" + px(y) + "H" + px(x1) + "V" +
           px(y - 6) + "\" fill=\"none\" stroke=\"#222\" stroke-width=\"2\"/>\n";
    svg += "    <text x=\"" + px((x0 + x1) / 2) + "\" y=\"" + px(y - 11) +
           "\" text-anchor=\"middle\" font-size=\"12\" fill=\"#222\">" + text + "</text>\n";
    svg += "  </g>\n";
  }
  svg += "</svg>\n";
  return svg;
}

namespace {

void write_svg(const std::filesystem::path& path, const std::string& svg) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) throw EvalError(path.string() + ": cannot open the plot file for writing");
  out.write(svg.data(), static_cast<std::streamsize>(svg.size()));
  out.close();
  if (!out) throw EvalError(path.string() + ": writing the plot failed");
}

/// Tick positions of a nice step covering [lo, hi], about `target` of them.
std::vector<double> ticks(double lo, double hi, int target) {
  std::vector<double> out;
  if (!(hi > lo)) return out;
  const double step = nice_step((hi - lo) / target);
  for (double v = std::ceil(lo / step - 1e-9) * step; v <= hi + 1e-9 * step; v += step) {
    out.push_back(std::abs(v) < 1e-9 * step ? 0.0 : v);
  }
  return out;
}

/// Label of a tick, with as many decimals as the step needs.
std::string tick_text(double v, double step) {
  const int decimals = std::max(0, static_cast<int>(-std::floor(std::log10(step) + 1e-9)));
  const std::string format = "%." + std::to_string(decimals) + "f";
  return fmt(format.c_str(), v);
}

}  // namespace

void write_trajectory_svg(const std::filesystem::path& path, std::span<const api::StampedPose> gt,
                          std::span<const api::StampedPose> est, const AteResult& ate,
                          const PlotOptions& options) {
  write_svg(path, render_trajectory_svg(gt, est, ate, options));
}

std::string render_slip_svg(std::span<const EstimateRow> rows, std::span<const api::SlipInterval> truth,
                            std::span<const api::SlipInterval> detected, const SlipPlotOptions& options) {
  constexpr const char* kTruthFill = "#7fbf7b";     // true slips: green boxes, as the paper's
  constexpr const char* kDetectedFill = "#d6604d";  // detected slips
  constexpr const char* kDiffColor = "#2166ac";
  constexpr const char* kPhiColor = "#b2182b";
  const int W = std::max(options.width_px, 400);
  const int H = std::max(options.height_px, 350);
  const double left = 78, right = W - 24.0;
  const double top = 92, bottom = H - 50.0;
  const double gap = 46;                        // between the panels (detected bars, labels)
  const double panel_h = (bottom - top - gap) / 2;
  const double top1 = top, bottom1 = top + panel_h;  // yaw-rate difference
  const double top2 = bottom1 + gap, bottom2 = bottom;  // phi_k

  // Time range: the data and every interval.
  double t_lo = std::numeric_limits<double>::infinity(), t_hi = -t_lo;
  const auto extend = [&](double t) {
    if (!std::isfinite(t)) return;
    t_lo = std::min(t_lo, t);
    t_hi = std::max(t_hi, t);
  };
  for (const auto& r : rows) extend(r.t.seconds());
  for (const auto* list : {&truth, &detected}) {
    for (const auto& s : *list) {
      extend(s.t_start.seconds());
      extend(s.t_end.seconds());
    }
  }
  if (!(t_lo <= t_hi)) t_lo = t_hi = 0.0;
  if (t_hi - t_lo < 1e-3) {
    t_lo -= 0.5;
    t_hi += 0.5;
  }
  double diff_max = 0.0;
  for (const auto& r : rows) {
    if (std::isfinite(r.yaw_rate_diff_radps)) diff_max = std::max(diff_max, std::abs(r.yaw_rate_diff_radps));
  }
  if (options.threshold_radps > 0) diff_max = std::max(diff_max, 1.5 * options.threshold_radps);
  if (diff_max <= 0) diff_max = 0.1;
  diff_max *= 1.08;
  const auto x_of = [&](double t) { return left + (t - t_lo) / (t_hi - t_lo) * (right - left); };
  const auto y_diff = [&](double d) { return (top1 + bottom1) / 2 - d / diff_max * (panel_h / 2); };
  const double phi_lo = -0.05, phi_hi = 1.1;
  const auto y_phi = [&](double p) { return bottom2 - (p - phi_lo) / (phi_hi - phi_lo) * panel_h; };

  std::string svg;
  svg.reserve(32 * 1024 + rows.size() * 30);
  svg += "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n";
  svg += "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" + std::to_string(W) + "\" height=\"" +
         std::to_string(H) + "\" viewBox=\"0 0 " + std::to_string(W) + " " + std::to_string(H) +
         "\" font-family=\"" + kFont + "\">\n";
  const std::string title = options.title.empty() ? "slip detection" : options.title;
  svg += "  <title>" + xml_escape(title) + "</title>\n";
  svg += "  <rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
  svg += "  <text class=\"title\" x=\"" + px(W / 2.0) +
         "\" y=\"28\" text-anchor=\"middle\" font-size=\"17\" font-weight=\"bold\" fill=\"#222\">" +
         xml_escape(title) + "</text>\n";
  svg += "  <text class=\"subtitle\" x=\"" + px(W / 2.0) +
         "\" y=\"49\" text-anchor=\"middle\" font-size=\"12.5\" fill=\"#555\">" +
         xml_escape(std::to_string(rows.size()) + " estimates \xC2\xB7 " + std::to_string(truth.size()) +
                    " true slip intervals \xC2\xB7 " + std::to_string(detected.size()) + " detected") +
         "</text>\n";

  // Legend.
  {
    struct Item {
      bool box;
      const char* color;
      std::string label;
    };
    std::vector<Item> items = {{true, kTruthFill, "true slip (slip.txt)"},
                               {true, kDetectedFill, "detected slip"},
                               {false, kDiffColor, "encoder \xE2\x88\x92 gyro yaw rate"},
                               {false, kPhiColor, "slip factor \xCF\x86k"}};
    if (options.threshold_radps > 0) {
      items.push_back({false, "#555", "\xC2\xB1\xCE\xB2 = " + fmt("%.3g", options.threshold_radps) + " rad/s"});
    }
    const double font = 12.5;
    double total = 0;
    for (const auto& it : items) total += 30 + text_width(it.label, font) + 18;
    double x = W / 2.0 - total / 2;
    const double y = 72;
    svg += "  <g class=\"legend\" font-size=\"12.5\" fill=\"#333\">\n";
    for (const auto& it : items) {
      if (it.box) {
        svg += "    <rect x=\"" + px(x) + "\" y=\"" + px(y - 10) + "\" width=\"24\" height=\"11\" fill=\"" +
               it.color + "\" fill-opacity=\"0.45\"/>\n";
      } else {
        svg += "    <line x1=\"" + px(x) + "\" y1=\"" + px(y - 4) + "\" x2=\"" + px(x + 24) + "\" y2=\"" +
               px(y - 4) + "\" stroke=\"" + it.color + "\" stroke-width=\"2\"/>\n";
      }
      svg += "    <text x=\"" + px(x + 30) + "\" y=\"" + px(y) + "\">" + xml_escape(it.label) + "</text>\n";
      x += 30 + text_width(it.label, font) + 18;
    }
    svg += "  </g>\n";
  }

  // True slips shaded across both panels; detected ones as bars in the gap under the phi panel's
  // title row, so the two can be compared at a glance.
  svg += "  <g class=\"true-slips\" fill=\"" + std::string(kTruthFill) + "\" fill-opacity=\"0.35\">\n";
  for (const auto& s : truth) {
    const double x0 = x_of(s.t_start.seconds());
    const double w = std::max(1.0, x_of(s.t_end.seconds()) - x0);
    for (const auto& [a, b] : {std::pair{top1, bottom1}, std::pair{top2, bottom2}}) {
      svg += "    <rect x=\"" + px(x0) + "\" y=\"" + px(a) + "\" width=\"" + px(w) + "\" height=\"" + px(b - a) +
             "\"/>\n";
    }
  }
  svg += "  </g>\n";
  svg += "  <g class=\"detected-slips\" fill=\"" + std::string(kDetectedFill) + "\" fill-opacity=\"0.75\">\n";
  for (const auto& s : detected) {
    const double x0 = x_of(s.t_start.seconds());
    const double w = std::max(1.5, x_of(s.t_end.seconds()) - x0);
    svg += "    <rect x=\"" + px(x0) + "\" y=\"" + px(bottom1 + 8) + "\" width=\"" + px(w) + "\" height=\"9\"/>\n";
  }
  svg += "  </g>\n";
  svg += "  <text x=\"" + px(left - 8) + "\" y=\"" + px(bottom1 + 16) +
         "\" text-anchor=\"end\" font-size=\"11\" fill=\"#555\">detected</text>\n";

  // Grids, axes and labels.
  const std::vector<double> t_ticks = ticks(t_lo, t_hi, 10);
  const double t_step = t_ticks.size() >= 2 ? t_ticks[1] - t_ticks[0] : 1.0;
  const std::vector<double> d_ticks = ticks(-diff_max, diff_max, 6);
  const double d_step = d_ticks.size() >= 2 ? d_ticks[1] - d_ticks[0] : 0.1;
  svg += "  <g class=\"grid\" stroke=\"#e4e4e4\" stroke-width=\"1\">\n";
  std::string labels;
  for (const double t : t_ticks) {
    const double x = x_of(t);
    for (const auto& [a, b] : {std::pair{top1, bottom1}, std::pair{top2, bottom2}}) {
      svg += "    <line x1=\"" + px(x) + "\" y1=\"" + px(a) + "\" x2=\"" + px(x) + "\" y2=\"" + px(b) + "\"/>\n";
    }
    labels += "    <text x=\"" + px(x) + "\" y=\"" + px(bottom2 + 17) + "\" text-anchor=\"middle\">" +
              tick_text(t, t_step) + "</text>\n";
  }
  for (const double d : d_ticks) {
    const double y = y_diff(d);
    svg += "    <line x1=\"" + px(left) + "\" y1=\"" + px(y) + "\" x2=\"" + px(right) + "\" y2=\"" + px(y) + "\"/>\n";
    labels += "    <text x=\"" + px(left - 7) + "\" y=\"" + px(y + 4) + "\" text-anchor=\"end\">" +
              tick_text(d, d_step) + "</text>\n";
  }
  for (const double p : {0.0, 0.25, 0.5, 0.75, 1.0}) {
    const double y = y_phi(p);
    svg += "    <line x1=\"" + px(left) + "\" y1=\"" + px(y) + "\" x2=\"" + px(right) + "\" y2=\"" + px(y) + "\"/>\n";
    labels += "    <text x=\"" + px(left - 7) + "\" y=\"" + px(y + 4) + "\" text-anchor=\"end\">" +
              tick_text(p, 0.01) + "</text>\n";
  }
  svg += "  </g>\n";
  svg += "  <g class=\"tick-labels\" font-size=\"11.5\" fill=\"#555\">\n" + labels + "  </g>\n";
  svg += "  <text class=\"axis-label\" x=\"" + px((left + right) / 2) + "\" y=\"" + px(H - 12.0) +
         "\" text-anchor=\"middle\" font-size=\"13\" fill=\"#333\">t [s]</text>\n";
  const auto y_label = [&](double mid, const std::string& text) {
    svg += "  <text class=\"axis-label\" x=\"18\" y=\"" + px(mid) +
           "\" text-anchor=\"middle\" font-size=\"13\" fill=\"#333\" transform=\"rotate(-90 18 " + px(mid) +
           ")\">" + xml_escape(text) + "</text>\n";
  };
  y_label((top1 + bottom1) / 2, "yaw-rate difference [rad/s]");
  y_label((top2 + bottom2) / 2, "\xCF\x86k");
  if (options.threshold_radps > 0) {
    svg += "  <g class=\"threshold\" stroke=\"#555\" stroke-width=\"1\" stroke-dasharray=\"6 4\">\n";
    for (const double s : {1.0, -1.0}) {
      const double y = y_diff(s * options.threshold_radps);
      svg += "    <line x1=\"" + px(left) + "\" y1=\"" + px(y) + "\" x2=\"" + px(right) + "\" y2=\"" + px(y) +
             "\"/>\n";
    }
    svg += "  </g>\n";
  }

  // The two series, dropping points closer than 0.4 px to the last one kept (spikes stay).
  const auto series = [&](const char* cls, const char* color, auto value_of, auto y_of) {
    std::string pts;
    double last_x = std::numeric_limits<double>::quiet_NaN(), last_y = last_x;
    for (std::size_t i = 0; i < rows.size(); ++i) {
      const double v = value_of(rows[i]);
      if (!std::isfinite(v)) continue;
      const double x = x_of(rows[i].t.seconds());
      const double y = y_of(v);
      if (i != 0 && i + 1 != rows.size() && std::hypot(x - last_x, y - last_y) < 0.4) continue;
      if (!pts.empty()) pts += ' ';
      pts += px(x) + "," + px(y);
      last_x = x;
      last_y = y;
    }
    svg += "  <polyline class=\"" + std::string(cls) + "\" fill=\"none\" stroke=\"" + color +
           "\" stroke-width=\"1.4\" stroke-linejoin=\"round\" points=\"" + pts + "\"/>\n";
  };
  series(
      "yaw-rate-diff", kDiffColor, [](const EstimateRow& r) { return r.yaw_rate_diff_radps; },
      [&](double d) { return y_diff(std::clamp(d, -diff_max, diff_max)); });
  series(
      "slip-factor", kPhiColor, [](const EstimateRow& r) { return r.slip_factor; },
      [&](double p) { return y_phi(std::clamp(p, phi_lo, phi_hi)); });

  for (const auto& [a, b] : {std::pair{top1, bottom1}, std::pair{top2, bottom2}}) {
    svg += "  <rect class=\"frame\" x=\"" + px(left) + "\" y=\"" + px(a) + "\" width=\"" + px(right - left) +
           "\" height=\"" + px(b - a) + "\" fill=\"none\" stroke=\"#9a9a9a\" stroke-width=\"1\"/>\n";
  }
  svg += "</svg>\n";
  return svg;
}

void write_slip_svg(const std::filesystem::path& path, std::span<const EstimateRow> rows,
                    std::span<const api::SlipInterval> truth, std::span<const api::SlipInterval> detected,
                    const SlipPlotOptions& options) {
  write_svg(path, render_slip_svg(rows, truth, detected, options));
}

}  // namespace slam::eval
