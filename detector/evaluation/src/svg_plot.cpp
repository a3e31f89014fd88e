#include "lasernet/evaluation/svg_plot.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "lasernet/model_io/atomic_file.h"

namespace lasernet::evaluation {
namespace {

constexpr double kWidth = 640, kHeight = 480, kLeft = 70, kRight = 20, kTop = 40, kBottom = 60;
const char* kColours[] = {"#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf"};

std::string escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    if (c == '<')
      out += "&lt;";
    else if (c == '>')
      out += "&gt;";
    else if (c == '&')
      out += "&amp;";
    else
      out += c;
  }
  return out;
}

struct Frame {
  double x0, x1, y0, y1;
  double px(double x) const { return kLeft + (x - x0) / (x1 - x0) * (kWidth - kLeft - kRight); }
  double py(double y) const { return kHeight - kBottom - (y - y0) / (y1 - y0) * (kHeight - kTop - kBottom); }
};

void axes(std::ostringstream& svg, const Frame& f, const std::string& title, const std::string& x_label,
          const std::string& y_label) {
  svg << "<rect width='100%' height='100%' fill='white'/>\n";
  svg << "<text x='" << kWidth / 2 << "' y='24' text-anchor='middle' font-size='16'>" << escape(title) << "</text>\n";
  svg << "<rect x='" << kLeft << "' y='" << kTop << "' width='" << kWidth - kLeft - kRight << "' height='"
      << kHeight - kTop - kBottom << "' fill='none' stroke='black'/>\n";
  for (int i = 0; i <= 5; ++i) {
    const double x = f.x0 + (f.x1 - f.x0) * i / 5, y = f.y0 + (f.y1 - f.y0) * i / 5;
    svg << "<text x='" << f.px(x) << "' y='" << kHeight - kBottom + 18 << "' text-anchor='middle' font-size='12'>" << x
        << "</text>\n";
    svg << "<text x='" << kLeft - 8 << "' y='" << f.py(y) + 4 << "' text-anchor='end' font-size='12'>" << y
        << "</text>\n";
    svg << "<line x1='" << f.px(x) << "' y1='" << kTop << "' x2='" << f.px(x) << "' y2='" << kHeight - kBottom
        << "' stroke='#ddd'/>\n";
    svg << "<line x1='" << kLeft << "' y1='" << f.py(y) << "' x2='" << kWidth - kRight << "' y2='" << f.py(y)
        << "' stroke='#ddd'/>\n";
  }
  svg << "<text x='" << kWidth / 2 << "' y='" << kHeight - 18 << "' text-anchor='middle' font-size='13'>"
      << escape(x_label) << "</text>\n";
  svg << "<text x='18' y='" << kHeight / 2 << "' text-anchor='middle' font-size='13' transform='rotate(-90 18 "
      << kHeight / 2 << ")'>" << escape(y_label) << "</text>\n";
}

void save(const std::string& path, const std::ostringstream& body) {
  std::ostringstream out;
  out << "<svg xmlns='http://www.w3.org/2000/svg' width='" << kWidth << "' height='" << kHeight << "' viewBox='0 0 "
      << kWidth << " " << kHeight << "' font-family='sans-serif'>\n"
      << body.str() << "</svg>\n";
  lasernet::model_io::write_file_atomically(path, out.str());
}

}  // namespace

void write_line_plot(const std::string& path, const std::string& title, const std::string& x_label,
                     const std::string& y_label, const std::vector<Series>& series, double x0, double x1, double y0,
                     double y1) {
  const Frame f{x0, x1, y0, y1};
  std::ostringstream svg;
  axes(svg, f, title, x_label, y_label);
  for (std::size_t s = 0; s < series.size(); ++s) {
    const Series& line = series[s];
    const char* colour = line.dashed ? "#555" : kColours[s % 8];
    svg << "<polyline fill='none' stroke='" << colour << "' stroke-width='2'"
        << (line.dashed ? " stroke-dasharray='6,4'" : "") << " points='";
    for (std::size_t i = 0; i < line.x.size() && i < line.y.size(); ++i)
      svg << f.px(std::clamp(line.x[i], x0, x1)) << "," << f.py(std::clamp(line.y[i], y0, y1)) << " ";
    svg << "'/>\n";
    const double ly = kTop + 18 + 18 * static_cast<double>(s);
    svg << "<line x1='" << kLeft + 12 << "' y1='" << ly << "' x2='" << kLeft + 36 << "' y2='" << ly << "' stroke='"
        << colour << "' stroke-width='2'" << (line.dashed ? " stroke-dasharray='6,4'" : "") << "/>\n";
    svg << "<text x='" << kLeft + 42 << "' y='" << ly + 4 << "' font-size='12'>" << escape(line.name) << "</text>\n";
  }
  save(path, svg);
}

void write_histogram(const std::string& path, const std::string& title, const std::string& x_label,
                     const std::vector<double>& values, int bins, double lo, double hi) {
  std::vector<double> counts(static_cast<std::size_t>(bins), 0.0);
  for (double v : values) {
    if (!(v >= lo && v <= hi)) continue;
    const int b = std::min(bins - 1, static_cast<int>((v - lo) / (hi - lo) * bins));
    counts[static_cast<std::size_t>(b)] += 1;
  }
  const double top = std::max(1.0, *std::max_element(counts.begin(), counts.end()));
  const Frame f{lo, hi, 0, top * 1.1};
  std::ostringstream svg;
  axes(svg, f, title, x_label, "count");
  for (int b = 0; b < bins; ++b) {
    const double a = lo + (hi - lo) * b / bins, z = lo + (hi - lo) * (b + 1) / bins;
    svg << "<rect x='" << f.px(a) << "' y='" << f.py(counts[static_cast<std::size_t>(b)]) << "' width='"
        << f.px(z) - f.px(a) - 1 << "' height='" << f.py(0) - f.py(counts[static_cast<std::size_t>(b)])
        << "' fill='#1f77b4'/>\n";
  }
  save(path, svg);
}

void write_bev(const std::string& path, const std::string& title, const std::vector<std::array<float, 2>>& points,
               const std::vector<BevBox>& boxes, double extent) {
  // Sensor x forward is up the page, y left is to the left: page x = -y, page y = x.
  const Frame f{-extent / 2, extent / 2, 0, extent};
  std::ostringstream svg;
  axes(svg, f, title, "y (m, left is negative page x)", "x (m, forward)");
  for (const auto& p : points)
    if (p[0] >= 0 && p[0] <= extent && std::fabs(p[1]) <= extent / 2)
      svg << "<circle cx='" << f.px(-p[1]) << "' cy='" << f.py(p[0]) << "' r='0.6' fill='#999'/>\n";
  const double metre = (kWidth - kLeft - kRight) / extent;
  for (const BevBox& b : boxes) {
    const char* colour = b.truth ? "#2ca02c" : "#d62728";
    svg << "<polygon fill='none' stroke='" << colour << "' stroke-width='1.5' points='";
    for (int c = 0; c < 4; ++c) svg << f.px(-b.corners[2 * c + 1]) << "," << f.py(b.corners[2 * c]) << " ";
    svg << "'/>\n";
    for (int c = 0; c < 4 && !b.truth; ++c)
      if (b.scales[2 * c] > 0)
        svg << "<circle cx='" << f.px(-b.corners[2 * c + 1]) << "' cy='" << f.py(b.corners[2 * c]) << "' r='"
            << std::min(50.0, b.scales[2 * c] * metre) << "' fill='" << colour
            << "' fill-opacity='0.15' stroke='none'/>\n";
    if (!b.label.empty())
      svg << "<text x='" << f.px(-b.corners[1]) << "' y='" << f.py(b.corners[0]) - 3 << "' font-size='10' fill='"
          << colour << "'>" << escape(b.label) << "</text>\n";
  }
  save(path, svg);
}

}  // namespace lasernet::evaluation
