// lasernet-train-regression: the thin training path on a simulated sequence. The regression
// targets are the corner coordinates of every annotated label (relative to its true box's centre,
// as LaserNet regresses offsets from a point on the object); the truth is the true box's corners;
// the KL loss is told each label's scale from lasernet-label-uncertainty (or, with --oracle, the
// simulator's own annotation noise). Prints the training curve and the final state.
#include <cmath>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <string>

#include "argument_reader.h"
#include "checked_output.h"
#include "lasernet/detector/box.h"
#include "lasernet/training/noisy_regression.h"
#include "sequence_json.h"

namespace {

constexpr const char* kUsage =
    "usage: lasernet-train-regression --sequence DIR --loss nll|kl [--oracle] [--epochs N] [--learning-rate R]\n"
    "  DIR as lasernet-sim writes it, with DIR/label_uncertainty.json from lasernet-label-uncertainty\n"
    "  (unless --oracle, which gives the KL loss the simulator's annotation noise instead).\n";

}  // namespace

int main(int argc, char** argv) {
  std::string sequence, loss;
  bool oracle = false;
  lasernet::training::TrainingOptions options;
  options.epochs = 2000;
  options.learning_rate = 0.01;
  try {
    for (lasernet::tools::ArgumentReader arg(argc, argv, {"--oracle"}); arg.next();) {
      if (arg.help()) {
        std::fputs(kUsage, stdout);
        return 0;
      }
      if (arg.is("--oracle"))
        oracle = true;
      else if (arg.is("--sequence"))
        sequence = arg.value();
      else if (arg.is("--loss"))
        loss = arg.value();
      else if (arg.is("--epochs"))
        options.epochs = arg.as_int();
      else if (arg.is("--learning-rate"))
        options.learning_rate = arg.as_double();
      else
        arg.reject();
    }
    if (sequence.empty() || (loss != "nll" && loss != "kl"))
      throw std::invalid_argument("--sequence and --loss nll|kl are required");
    options.loss = loss == "nll" ? lasernet::training::BoxLoss::kNll : lasernet::training::BoxLoss::kKl;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "lasernet-train-regression: %s\n%s", e.what(), kUsage);
    return 2;
  }
  try {
    std::map<std::pair<int, std::int64_t>, double> heuristic;
    if (!oracle) {
      const std::string table = sequence + "/label_uncertainty.json";
      if (!std::filesystem::exists(table))
        throw std::runtime_error(table + ": missing (run lasernet-label-uncertainty, or pass --oracle)");
      const nlohmann::json rows = lasernet::tools::read_json_file(table);
      for (const auto& r : rows)
        heuristic[{r.at("sweep").get<int>(), r.at("track").get<std::int64_t>()}] = r.at("label_scale").get<double>();
    }
    std::vector<double> truth, labels, scales;
    for (const auto& entry : std::filesystem::directory_iterator(sequence + "/labels")) {
      const nlohmann::json sweep = lasernet::tools::read_json_file(entry.path().string());
      for (const auto& o : sweep.at("objects")) {
        const lasernet::detector::Box t = lasernet::tools::box_from_json(o.at("true_sensor")),
                                      a = lasernet::tools::box_from_json(o.at("label_sensor"));
        const auto tc = lasernet::detector::box_corners(t), ac = lasernet::detector::box_corners(a);
        const double b = oracle ? o.at("annotation_noise").get<double>()
                                : heuristic.at({sweep.at("sweep").get<int>(), o.at("track").get<std::int64_t>()});
        for (int k = 0; k < 8; ++k) {
          const double centre = k % 2 ? t.center_y : t.center_x;
          truth.push_back(tc[k] - centre);
          labels.push_back(ac[k] - centre);
          scales.push_back(b);
        }
      }
    }
    const lasernet::training::RegressionProblem problem{truth, labels, scales};
    const auto history = lasernet::training::train(problem, options);
    std::printf("%zu corner coordinates, loss %s, %d epochs, learning rate %g\n", truth.size(), loss.c_str(),
                options.epochs, options.learning_rate);
    std::printf("epoch  mean_b_hat  mean|dL/dmu|  mean|dL/ds|  |mu-label|  |mu-truth|  |b_hat-b|/b\n");
    for (std::size_t e = 0; e < history.size(); ++e) {
      if (e != 0 && e + 1 != history.size() && (e + 1) % (history.size() / 10 == 0 ? 1 : history.size() / 10) != 0)
        continue;
      const auto& s = history[e];
      std::printf("%5zu  %10.4f  %12.4f  %11.4f  %10.4f  %10.4f  %11.4f\n", e + 1, s.mean_scale, s.mean_abs_grad_mean,
                  s.mean_abs_grad_log_scale, s.mean_error_to_label, s.mean_error_to_truth, s.scale_vs_label_scale);
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "lasernet-train-regression: error: %s\n", e.what());
    return 1;
  }
  return lasernet::tools::finish_stdout("lasernet-train-regression");
}
