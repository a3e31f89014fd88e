#include "lasernet/detector/detector_config.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "../engine/engine_test_support.h"
#include "lasernet/model_io/format_error.h"

namespace lasernet::detector {
namespace {

using ::testing::HasSubstr;

std::string with(const std::string& pointer, const nlohmann::json& value) {
  nlohmann::json j = nlohmann::json::parse(engine::testing::one_block_config_json(8, 32, 4, 4, R"("projection": {})"));
  j[nlohmann::json::json_pointer(pointer)] = value;
  return j.dump();
}

std::string error_of(const std::string& json_text) {
  try {
    parse_detector_config(json_text, "m.json");
  } catch (const model_io::FormatError& e) {
    return e.what();
  }
  return "no error";
}

TEST(DetectorConfig, EveryObjectIsReadStrictly) {
  EXPECT_THAT(error_of(with("/postprocess/score_treshold", 0.3)),
              HasSubstr("m.json: model config field 'postprocess.score_treshold' is not a known field; did you mean "
                        "'score_threshold'?"));
  EXPECT_THAT(error_of(with("/postprocess/mean_shift/bandwith", 0.5)),
              HasSubstr("'postprocess.mean_shift.bandwith' is not a known field; did you mean 'bandwidth'?"));
  EXPECT_THAT(error_of(with("/postprocess/nms/iou", 0.5)), HasSubstr("'postprocess.nms.iou' is not a known field"));
  EXPECT_THAT(error_of(with("/projection/max_rang", 80)), HasSubstr("did you mean 'max_range'?"));
  EXPECT_THAT(error_of(with("/projection/elevation/uniform", nlohmann::json::array({2, -24}))),
              HasSubstr("did you mean 'uniform_deg'?"));
  EXPECT_THAT(error_of(with("/projection/normalization/intesity", nlohmann::json::array({0, 1}))),
              HasSubstr("did you mean 'intensity'?"));
  EXPECT_EQ(error_of(with("/postprocess/score_threshold", 0.3)), "no error");
}

TEST(DetectorConfig, NormalisationKeepsTheImageFinite) {
  // A scale of 1e-40 (subnormal as a float) or an offset of 1e300 (infinite as a float) used to be
  // accepted and fill the range image with infinities.
  for (const auto& pair : {nlohmann::json::array({0.0, 1e-40}), nlohmann::json::array({1e300, 1.0}),
                           nlohmann::json::array({0.0, 1e7}), nlohmann::json::array({0.0, 0.0})})
    EXPECT_THAT(error_of(with("/projection/normalization/range", pair)),
                HasSubstr("'projection.normalization.range' must be [offset, scale] with |offset| <= 1e6 and 1e-6 <= "
                          "|scale| <= 1e6"))
        << pair.dump();
  EXPECT_EQ(error_of(with("/projection/normalization/range", nlohmann::json::array({-20, -1e-6}))), "no error");
}

TEST(DetectorConfig, IntensityScaleAndElevationsAreRead) {
  EXPECT_EQ(parse_detector_config(with("/projection/intensity_scale", 255), "m").projection.intensity_scale, 255.0);
  EXPECT_EQ(parse_detector_config(with("/projection", nlohmann::json::object()), "m").projection.intensity_scale, 1.0);
  EXPECT_THAT(error_of(with("/projection/intensity_scale", 0)), HasSubstr("'projection.intensity_scale' must be in"));
  EXPECT_THAT(error_of(with("/projection/elevation/uniform_deg", nlohmann::json::array({100, -24}))),
              HasSubstr("must be [top, bottom] with 90 >= top > bottom >= -90"));
  nlohmann::json both = nlohmann::json::parse(with("/projection/elevation/table_rad", std::vector<double>(8, 0.0)));
  both["projection"]["elevation"]["table_deg"] = std::vector<double>(8, 0.0);
  EXPECT_THAT(error_of(both.dump()), HasSubstr("and table_deg are two tables for the same rows"));
  std::vector<double> table = {2, 1, 0, -1, -2, -3, -4, 95};
  EXPECT_THAT(error_of(with("/projection/elevation/table_deg", table)),
              HasSubstr("holds 95.0, not an elevation within +-90 degrees"));
}

TEST(DetectorConfig, MeanShiftSettingsArePerClassWithTheSectionAsDefault) {
  nlohmann::json j = nlohmann::json::parse(with(
      "/postprocess/mean_shift", {{"bin_size", 1.5}, {"bandwidth", 1.2}, {"iterations", 10}, {"merge_distance", 0.6}}));
  j["postprocess"]["mean_shift"]["classes"] = {{"pedestrian", {{"bin_size", 0.5}}}, {"bike", {{"iterations", 4}}}};
  const PostprocessConfig p = parse_detector_config(j.dump(), "m").postprocess;
  ASSERT_EQ(p.class_mean_shift.size(), 3u);
  // vehicle: no override, the section's settings.
  EXPECT_EQ(p.class_mean_shift[0].bin_size, 1.5);
  EXPECT_EQ(p.class_mean_shift[0].bandwidth, 1.2);
  EXPECT_EQ(p.class_mean_shift[0].iterations, 10);
  EXPECT_EQ(p.class_mean_shift[0].merge_distance, 0.6);
  // bike: one field overridden, the rest the section's.
  EXPECT_EQ(p.class_mean_shift[1].iterations, 4);
  EXPECT_EQ(p.class_mean_shift[1].bin_size, 1.5);
  EXPECT_EQ(p.class_mean_shift[1].bandwidth, 1.2);
  // pedestrian: a bin size alone brings the bandwidth and merge distance it implies, as in the section.
  EXPECT_EQ(p.class_mean_shift[2].bin_size, 0.5);
  EXPECT_EQ(p.class_mean_shift[2].bandwidth, 0.5);
  EXPECT_EQ(p.class_mean_shift[2].merge_distance, 0.25);
  EXPECT_EQ(p.class_mean_shift[2].iterations, 10);

  const PostprocessConfig plain = parse_detector_config(with("/postprocess/score_threshold", 0.3), "m").postprocess;
  ASSERT_EQ(plain.class_mean_shift.size(), 3u);
  for (const MeanShiftConfig& m : plain.class_mean_shift) {
    EXPECT_EQ(m.bin_size, 0.5);
    EXPECT_EQ(m.iterations, 3);
  }
}

TEST(DetectorConfig, MeanShiftClassesMustBeTheHeadsAndTheirFieldsKnown) {
  EXPECT_THAT(error_of(with("/postprocess/mean_shift/classes", {{"pedestrain", {{"bin_size", 0.5}}}})),
              HasSubstr("'postprocess.mean_shift.classes.pedestrain' is not a known field; did you mean 'pedestrian'? "
                        "(known here: vehicle, bike, pedestrian)"));
  EXPECT_THAT(error_of(with("/postprocess/mean_shift/classes", {{"bike", {{"classes", nlohmann::json::object()}}}})),
              HasSubstr("'postprocess.mean_shift.classes.bike.classes' is not a known field"));
  EXPECT_THAT(error_of(with("/postprocess/mean_shift/classes", {{"bike", {{"bin_size", 0.0}}}})),
              HasSubstr("'postprocess.mean_shift.classes.bike.bin_size' must be in [0.010000, 100.000000], found 0"));
  EXPECT_THAT(error_of(with("/postprocess/mean_shift/classes", {{"bike", 1.0}})),
              HasSubstr("'postprocess.mean_shift.classes.bike' must be an object"));
}

TEST(DetectorConfig, ScaleFusionAndCalibrationAreReadPerClass) {
  const DetectorConfig plain = parse_detector_config(with("/postprocess/nms/adaptive", true), "test");
  EXPECT_EQ(plain.postprocess.scale_fusion, ScaleFusion::kCorrelated);
  ASSERT_EQ(plain.postprocess.class_calibration.size(), 3u);
  for (const ClassCalibration& c : plain.postprocess.class_calibration) {
    EXPECT_EQ(c.along.apply(0.25), 0.25);
    EXPECT_EQ(c.across.apply(0.25), 0.25);
  }
  nlohmann::json j = nlohmann::json::parse(with("/postprocess/calibration", {{"bike", {{"along", {2.0, 0.1}}}}}));
  j["postprocess"]["fusion"] = {{"scale", "independent"}};
  const DetectorConfig c = parse_detector_config(j.dump(), "test");
  EXPECT_EQ(c.postprocess.scale_fusion, ScaleFusion::kIndependent);
  EXPECT_DOUBLE_EQ(c.postprocess.class_calibration[1].along.apply(0.2), std::sqrt(0.16 + 0.01));
  EXPECT_EQ(c.postprocess.class_calibration[1].across.apply(0.2), 0.2);
  EXPECT_EQ(c.postprocess.class_calibration[0].along.apply(0.2), 0.2);
  EXPECT_THAT(error_of(with("/postprocess/fusion", {{"scale", "mean"}})),
              HasSubstr("'postprocess.fusion.scale' must be \"correlated\" or \"independent\", found \"mean\""));
  EXPECT_THAT(error_of(with("/postprocess/calibration", {{"bus", {{"along", {1.0, 0.0}}}}})),
              HasSubstr("'postprocess.calibration.bus' is not a known field"));
  EXPECT_THAT(error_of(with("/postprocess/calibration", {{"bike", {{"along", {0.0, 0.0}}}}})),
              HasSubstr("'postprocess.calibration.bike.along' must be [k, c] with 0 < k <= 1000"));
  EXPECT_THAT(error_of(with("/postprocess/calibration", {{"bike", {{"sideways", {1.0, 0.0}}}}})),
              HasSubstr("'postprocess.calibration.bike.sideways' is not a known field"));
}

}  // namespace
}  // namespace lasernet::detector
