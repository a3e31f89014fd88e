// lasernet-eval: average precision and calibration of detections against a sequence's labels,
// with the plots a user looks at.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "argument_reader.h"
#include "checked_output.h"
#include "lasernet/detector/point_cloud_io.h"
#include "lasernet/evaluation/average_precision.h"
#include "lasernet/evaluation/calibration.h"
#include "lasernet/evaluation/svg_plot.h"
#include "scored_sequence.h"
#ifdef LASERNET_EVAL_VIEWER
#include "lasernet/model_io/file_bytes.h"
#include "viewer_page.h"
#endif

namespace {

namespace ev = lasernet::evaluation;
using lasernet::tools::load_sequence;
using lasernet::tools::Sequence;

constexpr const char* kUsage =
    "usage: lasernet-eval --labels SEQUENCE_DIR --detections DIR [--truth label|true] [--plots DIR] [--json FILE]\n"
    "                     [--iou CLASS=T]... [--max-range M] [--fov-deg D] [--recall-points N] [--bootstrap N]\n"
    "  SEQUENCE_DIR/labels/NNNNNN.json as lasernet-sim writes them; DIR/NNNNNN.json as lasernet-detect\n"
    "  writes them (a missing file is a sweep without detections). --truth picks the annotated labels\n"
    "  (default, as a data set gives them) or the simulator's true boxes.\n"
    "  AP: bird's-eye-view rotated IoU >= 0.7 (vehicle) or 0.5 (others), front FOV-DEG (90) within\n"
    "  MAX-RANGE (70 m), KITTI's 40 recall points. Heading: KITTI's average orientation similarity\n"
    "  (AOS: the orientation similarity (1 + cos error) / 2 interpolated as precision is for AP), the\n"
    "  share of matched detections within 90 degrees of the truth's heading and their median heading\n"
    "  error. Calibration: the truth's corners, in the matched\n"
    "  detection's box frame (along and across its heading), as standard scores under its Laplace\n"
    "  corner distributions, against the standard Laplace CDF: the gap is the mean |observed - expected|\n"
    "  over 99 probability levels; the coverages are the shares of truths inside the central 50% and\n"
    "  90% intervals; sharpness is the median scale. Each comes with a bootstrap 95% interval over\n"
    "  sweeps (N resamples, 1000), for all coordinates and along and across apart; --plots adds a\n"
    "  reliability diagram per class.\n"
    "  Against the annotated labels, where every label also has its true box (lasernet-sim's do), the\n"
    "  table adds the true-box ceiling: the AP of the true boxes themselves as detections of one score,\n"
    "  what annotation noise leaves to a detector that finds every object exactly but cannot rank them\n"
    "  (one that ranks well-labelled objects first can pass it).\n";

struct Options {
  std::string labels_dir, detections_dir, truth = "label", plots, json_out;
  lasernet::tools::Matching matching;
  int recall_points = 40;
  int bootstrap = 1000;
};

// False when --help was asked for (and printed). Throws std::invalid_argument naming the problem.
bool parse_options(int argc, char** argv, Options& o) {
  for (lasernet::tools::ArgumentReader arg(argc, argv); arg.next();) {
    if (arg.help()) {
      std::fputs(kUsage, stdout);
      return false;
    }
    if (arg.is("--labels")) {
      o.labels_dir = arg.value();
    } else if (arg.is("--detections")) {
      o.detections_dir = arg.value();
    } else if (arg.is("--truth")) {
      o.truth = arg.value();
    } else if (arg.is("--plots")) {
      o.plots = arg.value();
    } else if (arg.is("--json")) {
      o.json_out = arg.value();
    } else if (arg.is("--bootstrap")) {
      o.bootstrap = arg.as_int();
      if (o.bootstrap < 1) throw std::invalid_argument("--bootstrap is a number of resamples, at least 1");
    } else if (arg.is("--recall-points")) {
      o.recall_points = arg.as_int();
    } else if (!o.matching.read(arg)) {
      arg.reject();
    }
  }
  if (o.labels_dir.empty() || o.detections_dir.empty())
    throw std::invalid_argument("--labels and --detections are required");
  if (o.truth != "label" && o.truth != "true") throw std::invalid_argument("--truth is label or true");
  return true;
}

struct ClassResiduals {
  std::string name;
  std::vector<ev::CornerResidual> residuals;
};

struct Report {
  nlohmann::json summary;
  std::vector<ev::Series> calibration_curves, pr_curves;
  std::vector<ClassResiduals> residuals;
};

nlohmann::json interval_json(double value, const ev::Interval& interval) {
  return {{"value", value}, {"interval_95", {interval.low, interval.high}}};
}

// The corner distributions' calibration per class, all coordinates and along and across the
// heading apart, each figure with its bootstrap interval over sweeps: printed as a table and added
// to each class's summary.
void report_calibration(const Options& o, Report& r) {
  std::printf(
      "\ncorner calibration against %s boxes (bootstrap 95%% intervals over sweeps, %d resamples)\n"
      "| class | coordinates | matched corners | gap | 50%% interval holds | 90%% interval holds | median scale (m) "
      "| mean NLL (nats) |\n| --- | --- | --- | --- | --- | --- | --- | --- |\n",
      o.truth == "true" ? "the true" : "the labelled", o.bootstrap);
  const std::pair<const char*, int> axes[] = {{"all", -1}, {"along", 0}, {"across", 1}};
  for (const ClassResiduals& c : r.residuals) {
    nlohmann::json cls = nlohmann::json::object();
    for (const auto& [axis_name, axis] : axes) {
      const std::vector<ev::CornerResidual> chosen =
          axis < 0 ? c.residuals : ev::of_axis(c.residuals, static_cast<ev::CornerAxis>(axis));
      const ev::CalibrationReport cal = ev::calibration_report(chosen, o.bootstrap);
      const ev::CalibrationFigures& f = cal.figures;
      std::printf(
          "| %s | %s | %zu | %.3f (%.3f-%.3f) | %.3f (%.3f-%.3f) | %.3f (%.3f-%.3f) | %.4f (%.4f-%.4f) | "
          "%.3f (%.3f-%.3f) |\n",
          c.name.c_str(), axis_name, f.samples, f.gap, cal.gap.low, cal.gap.high, f.coverage_50, cal.coverage_50.low,
          cal.coverage_50.high, f.coverage_90, cal.coverage_90.low, cal.coverage_90.high, f.median_scale,
          cal.median_scale.low, cal.median_scale.high, f.mean_nll, cal.mean_nll.low, cal.mean_nll.high);
      cls[axis_name] = {{"samples", f.samples},
                        {"gap", interval_json(f.gap, cal.gap)},
                        {"coverage_50", interval_json(f.coverage_50, cal.coverage_50)},
                        {"coverage_90", interval_json(f.coverage_90, cal.coverage_90)},
                        {"median_scale", interval_json(f.median_scale, cal.median_scale)},
                        {"mean_nll", interval_json(f.mean_nll, cal.mean_nll)}};
    }
    r.summary["classes"][c.name]["calibration"] = cls;
  }
}

// Prints the per-class table and the mean AP; returns the JSON summary and the plots' curves.
// The table's cell of a share or an angle, "n/a" where nothing was matched.
std::string cell_of(double value, bool defined) {
  if (!defined) return "n/a";
  char cell[32];
  std::snprintf(cell, sizeof cell, "%.2f", value);
  return cell;
}

Report evaluate(const Options& o, const Sequence& s) {
  Report r;
  r.summary = {{"sweeps", s.names.size()}, {"truth", o.truth}, {"classes", nlohmann::json::object()}};
  const bool with_ceiling = o.truth == "label" && s.every_label_has_a_true_box;
  std::printf(
      "| class | IoU | ground truths | detections | AP (%%) |%s AOS (%%) | facing the right way (%%) | median heading "
      "error (deg) | calibration gap | matched corners |\n"
      "| --- | --- | --- | --- | --- |%s --- | --- | --- | --- | --- |\n",
      with_ceiling ? " true-box ceiling (%) |" : "", with_ceiling ? " --- |" : "");
  double ap_sum = 0, ceiling_sum = 0, aos_sum = 0;
  int ap_count = 0;
  for (std::size_t c = 0; c < s.classes.size(); ++c) {
    const double threshold = o.matching.iou_of(s.classes[c]);
    ev::PrecisionRecall pr;
    std::vector<ev::CornerResidual> residuals = lasernet::tools::matched_residuals(
        s, static_cast<std::int32_t>(c), threshold, o.matching.region, o.recall_points, &pr);
    if (pr.ground_truths == 0 && pr.precision.empty()) continue;
    std::vector<double> scores;
    for (const ev::CornerResidual& residual : residuals) scores.push_back(residual.standard_score());
    const ev::Calibration cal = ev::calibration(scores);
    const std::string gap = cal.samples ? std::to_string(cal.gap).substr(0, 6) : "n/a (no match)";
    if (cal.samples > 0) r.residuals.push_back({s.classes[c], std::move(residuals)});
    std::string ceiling_cell;
    double ceiling = 0;
    if (with_ceiling) {
      ceiling = ev::average_precision(s.true_boxes, s.gt, static_cast<std::int32_t>(c), threshold, o.matching.region,
                                      o.recall_points)
                    .average_precision;
      char cell[32];
      std::snprintf(cell, sizeof cell, " %.2f |", 100 * ceiling);
      ceiling_cell = cell;
    }
    const ev::HeadingAccuracy heading = ev::heading_accuracy(pr.heading_errors);
    const bool any_match = heading.matched > 0;
    std::printf("| %s | %.2f | %zu | %zu | %.2f |%s %.2f | %s | %s | %s | %zu |\n", s.classes[c].c_str(), threshold,
                pr.ground_truths, pr.true_positives + pr.false_positives, 100 * pr.average_precision,
                ceiling_cell.c_str(), 100 * pr.average_orientation_similarity,
                cell_of(100 * heading.right_share, any_match).c_str(),
                cell_of(heading.median_error_deg, any_match).c_str(), gap.c_str(), cal.samples);
    r.summary["classes"][s.classes[c]] = {
        {"iou_threshold", threshold},
        {"ground_truths", pr.ground_truths},
        {"true_positives", pr.true_positives},
        {"false_positives", pr.false_positives},
        {"average_precision", pr.average_precision},
        {"average_orientation_similarity", pr.average_orientation_similarity},
        {"heading_right_share", any_match ? nlohmann::json(heading.right_share) : nlohmann::json()},
        {"median_heading_error_deg", any_match ? nlohmann::json(heading.median_error_deg) : nlohmann::json()},
        {"calibration_gap", cal.samples ? nlohmann::json(cal.gap) : nlohmann::json()},
        {"calibration_curve",
         cal.samples ? nlohmann::json{{"expected", cal.expected}, {"observed", cal.observed}} : nlohmann::json()},
        {"calibration_samples", cal.samples}};
    if (with_ceiling) r.summary["classes"][s.classes[c]]["true_box_ceiling"] = ceiling;
    if (pr.ground_truths > 0) {
      ap_sum += pr.average_precision;
      aos_sum += pr.average_orientation_similarity;
      ceiling_sum += ceiling;
      ++ap_count;
    }
    if (cal.samples > 0) r.calibration_curves.push_back({s.classes[c], cal.expected, cal.observed, false});
    r.pr_curves.push_back({s.classes[c], pr.recall, pr.precision, false});
  }
  const double mean_ap = ap_count ? ap_sum / ap_count : 0.0;
  const double mean_aos = ap_count ? aos_sum / ap_count : 0.0;
  r.summary["mean_average_precision"] = mean_ap;
  r.summary["mean_average_orientation_similarity"] = mean_aos;
  std::printf("mean AP %.2f %% (AOS %.2f %%) over %d classes, %zu sweeps, truth = %s", 100 * mean_ap, 100 * mean_aos,
              ap_count, s.names.size(), o.truth.c_str());
  if (with_ceiling) {
    const double mean_ceiling = ap_count ? ceiling_sum / ap_count : 0.0;
    r.summary["mean_true_box_ceiling"] = mean_ceiling;
    std::printf(" (true-box ceiling %.2f %%)", 100 * mean_ceiling);
  }
  std::printf("\n");
  report_calibration(o, r);
  return r;
}

void write_plots(const Options& o, const Sequence& s, Report& r) {
  std::filesystem::create_directories(o.plots);
  const ev::Series perfect{"perfect calibration", {0, 1}, {0, 1}, true};
  r.calibration_curves.push_back(perfect);
  const std::string against = o.truth == "true" ? "true boxes" : "labels";
  ev::write_line_plot(o.plots + "/calibration.svg", "Calibration of corner distributions against " + against,
                      "expected CDF", "observed CDF", r.calibration_curves, 0, 1, 0, 1);
  std::string class_plots;
  for (const ClassResiduals& c : r.residuals) {
    std::vector<ev::Series> curves;
    for (const auto& [name, axis] : {std::pair{"along the heading", ev::CornerAxis::kAlong},
                                     std::pair{"across the heading", ev::CornerAxis::kAcross}}) {
      std::vector<double> scores;
      for (const ev::CornerResidual& residual : ev::of_axis(c.residuals, axis))
        scores.push_back(residual.standard_score());
      const ev::Calibration cal = ev::calibration(scores);
      char label[96];
      std::snprintf(label, sizeof label, "%s (gap %.3f)", name, cal.gap);
      curves.push_back({label, cal.expected, cal.observed, false});
    }
    curves.push_back(perfect);
    const std::string file = "calibration_" + c.name + ".svg";
    ev::write_line_plot(o.plots + "/" + file, "Reliability of " + c.name + " corners against " + against,
                        "expected CDF", "observed CDF", curves, 0, 1, 0, 1);
    class_plots += ", " + file;
  }
  ev::write_line_plot(o.plots + "/precision_recall.svg", "Precision-recall (BEV)", "recall", "precision", r.pr_curves,
                      0, 1, 0, 1);
  // A bird's-eye view of the first sweep: its points (when the sweep file is there), truth, detections.
  std::vector<std::array<float, 2>> points;
  const std::string sweep_path = o.labels_dir + "/sweeps/" + s.names[0] + ".bin";
  const bool have_sweep = std::filesystem::exists(sweep_path);
  // Read once: the bird's-eye SVG and the viewer page draw the same points.
  std::vector<lasernet::detector::Point> sweep_points;
  if (have_sweep) sweep_points = lasernet::detector::read_kitti_bin(sweep_path);
  for (const auto& p : sweep_points)
    if (p.z > -1.5f) points.push_back({p.x, p.y});
  std::vector<ev::BevBox> boxes;
  for (const auto& g : s.gt)
    if (g.frame == 0) boxes.push_back({lasernet::detector::box_corners(g.box), {}, true, s.classes[g.cls]});
  for (std::size_t d = 0; d < s.dets.size(); ++d)
    if (s.dets[d].frame == 0 && s.dets[d].score >= 0.3f)
      boxes.push_back({s.det_corners[d], s.det_scales[d], false, ""});
  ev::write_bev(o.plots + "/bev_" + s.names[0] + ".svg", "Sweep " + s.names[0] + ": truth (green), detections (red)",
                points, boxes, o.matching.region.max_range);
  std::string page;
#ifdef LASERNET_EVAL_VIEWER
  // The first sweep in the browser viewer, beside its bird's-eye SVG, where the sweep file is there.
  if (have_sweep) {
    lasernet::tools::ViewerSweep sweep;
    sweep.name = s.names[0];
    sweep.points = std::move(sweep_points);
    lasernet::tools::project_strip(sweep, lasernet::tools::default_strip_projection());
    const std::string detections = o.detections_dir + "/" + s.names[0] + ".json";
    sweep.detections = lasernet::tools::boxes_from_detection_json(lasernet::model_io::read_text_file(detections),
                                                                  detections, sweep.calibrated);
    lasernet::tools::read_sequence_labels(o.labels_dir + "/labels/" + s.names[0] + ".json", sweep);
    lasernet::tools::ViewerPageOptions page_options;
    page_options.title = "lasernet-eval: sweep " + s.names[0] + " of " + o.labels_dir;
    page = "sweep_" + s.names[0] + ".html";
    lasernet::tools::write_text_file(o.plots + "/" + page, lasernet::tools::viewer_page_html({sweep}, page_options));
    page = ", " + page + " (the browser viewer)";
  }
#endif
  std::printf("plots in %s: calibration.svg%s, precision_recall.svg, bev_%s.svg%s\n", o.plots.c_str(),
              class_plots.c_str(), s.names[0].c_str(), page.c_str());
}

}  // namespace

int main(int argc, char** argv) {
  Options options;
  try {
    if (!parse_options(argc, argv, options)) return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "lasernet-eval: %s\n%s", e.what(), kUsage);
    return 2;
  }
  try {
    const Sequence sequence = load_sequence(options.labels_dir, options.detections_dir, options.truth);
    Report report = evaluate(options, sequence);
    if (!options.json_out.empty()) lasernet::tools::write_text_file(options.json_out, report.summary.dump(2) + "\n");
    if (!options.plots.empty()) write_plots(options, sequence, report);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "lasernet-eval: error: %s\n", e.what());
    return 1;
  }
  return lasernet::tools::finish_stdout("lasernet-eval");
}
