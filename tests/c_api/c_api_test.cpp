#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <vector>

#include "../detector/synthetic_sweep.h"
#include "../engine/engine_test_support.h"
#include "../kernels/test_support.h"
#include "lasernet/detector/detector.h"
#include "lasernet/detector/motion_direction.h"
#include "lasernet/detector/postprocess.h"
#include "lasernet/lasernet.h"

namespace {

using ::testing::HasSubstr;

std::vector<std::uint8_t> model_bytes(const char* postprocess = R"("postprocess": {"score_threshold": 0.2})") {
  const std::string config = lasernet::engine::testing::one_block_config_json(32, 128, 8, 8, postprocess);
  const auto weights = lasernet::engine::testing::random_weights(config);
  std::vector<lasernet::model_io::TensorToWrite> tensors;
  for (const auto& t : weights.tensors()) tensors.push_back({t.name, t.shape, t.data});
  return lasernet::model_io::serialize_weight_file(config, tensors);
}

struct Handle {
  lasernet_detector* d = nullptr;
  ~Handle() { lasernet_detector_destroy(d); }
};

// The detections of the synthetic 800-point sweep through a detector made with `options`.
std::vector<lasernet_detection> detect_synthetic_sweep(const std::vector<std::uint8_t>& bytes,
                                                       const lasernet_options& options) {
  Handle h;
  EXPECT_EQ(lasernet_detector_create_from_memory(bytes.data(), bytes.size(), &options, &h.d), LASERNET_OK)
      << lasernet_last_create_error();
  if (h.d == nullptr) return {};
  const auto sweep = lasernet::detector::testing::synthetic_sweep(800);
  const lasernet_point_cloud packed = {sweep.data(), sweep.size(), 16, 0, 4, 8, 12};
  EXPECT_EQ(lasernet_detect(h.d, &packed), LASERNET_OK) << lasernet_last_error(h.d);
  size_t n = 0;
  const lasernet_detection* d = lasernet_detections(h.d, &n);
  return d == nullptr ? std::vector<lasernet_detection>{} : std::vector<lasernet_detection>(d, d + n);
}

TEST(CApi, VersionMatchesTheHeaders) {
  EXPECT_EQ(lasernet_version(), LASERNET_VERSION_NUMBER);
  EXPECT_STREQ(lasernet_version_string(), LASERNET_VERSION_STRING);
}

TEST(CApi, StridedRecordsGiveTheSameDetectionsAsPackedOnes) {
  const auto bytes = model_bytes();
  lasernet_options options;
  lasernet_default_options(&options);
  options.threads = 2;
  Handle h;
  ASSERT_EQ(lasernet_detector_create_from_memory(bytes.data(), bytes.size(), &options, &h.d), LASERNET_OK)
      << lasernet_last_create_error();
  const auto sweep = lasernet::detector::testing::synthetic_sweep(800);
  const lasernet_point_cloud packed = {sweep.data(), sweep.size(), 16, 0, 4, 8, 12};
  ASSERT_EQ(lasernet_detect(h.d, &packed), LASERNET_OK) << lasernet_last_error(h.d);
  size_t n = 0;
  const lasernet_detection* first = lasernet_detections(h.d, &n);
  ASSERT_GT(n, 0u);
  const std::vector<lasernet_detection> expected(first, first + n);
  // A PointCloud2-like layout: 32-byte records, intensity first, then a ring field, then x y z.
  std::vector<unsigned char> cloud(sweep.size() * 32, 0);
  for (std::size_t i = 0; i < sweep.size(); ++i) {
    std::memcpy(&cloud[32 * i + 0], &sweep[i].intensity, 4);
    std::memcpy(&cloud[32 * i + 16], &sweep[i].x, 4);
    std::memcpy(&cloud[32 * i + 20], &sweep[i].y, 4);
    std::memcpy(&cloud[32 * i + 24], &sweep[i].z, 4);
  }
  const lasernet_point_cloud strided = {cloud.data(), sweep.size(), 32, 16, 20, 24, 0};
  ASSERT_EQ(lasernet_detect(h.d, &strided), LASERNET_OK);
  std::vector<lasernet_detection> copy(n + 5);
  size_t total = 0;
  ASSERT_EQ(lasernet_copy_detections(h.d, copy.data(), 2, &total), LASERNET_OK);
  EXPECT_EQ(total, n);
  EXPECT_EQ(std::memcmp(copy.data(), expected.data(), 2 * sizeof(lasernet_detection)), 0);
  ASSERT_EQ(lasernet_copy_detections(h.d, copy.data(), copy.size(), &total), LASERNET_OK);
  EXPECT_EQ(std::memcmp(copy.data(), expected.data(), n * sizeof(lasernet_detection)), 0);
  const char* names[3] = {"vehicle", "bike", "pedestrian"};
  EXPECT_STREQ(lasernet_class_name(h.d, expected[0].class_index), names[expected[0].class_index]);
  EXPECT_EQ(lasernet_class_name(h.d, 3), nullptr);
  EXPECT_EQ(lasernet_class_count(h.d), 3u);
  lasernet_stage_times times;
  ASSERT_EQ(lasernet_stage_times_of(h.d, &times), LASERNET_OK);
  EXPECT_GT(times.network_ms, 0.0);
}

TEST(CApi, CalibratedScalesAndCovariancesReachTheCaller) {
  // The same weights (random_weights is seeded by the configuration's shapes, which postprocess
  // does not change) without and with a calibration of every class; NMS without the adaptive
  // threshold, so that the wider scales cannot change which boxes survive.
  const auto plain = model_bytes(R"("postprocess": {"score_threshold": 0.2, "nms": {"adaptive": false}})");
  const auto calibrated = model_bytes(R"("postprocess": {"score_threshold": 0.2, "nms": {"adaptive": false},
      "calibration": {"vehicle": {"along": [2.0, 0.1], "across": [0.5, 0.0]},
                      "bike": {"along": [2.0, 0.1], "across": [0.5, 0.0]},
                      "pedestrian": {"along": [2.0, 0.1], "across": [0.5, 0.0]}}})");
  lasernet_options options;
  lasernet_default_options(&options);
  const std::vector<lasernet_detection> a = detect_synthetic_sweep(plain, options);
  const std::vector<lasernet_detection> b = detect_synthetic_sweep(calibrated, options);
  ASSERT_GT(a.size(), 0u);
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(std::memcmp(a[i].corners, b[i].corners, sizeof a[i].corners), 0) << i;
    for (int c = 0; c < 4; ++c) {
      const double raw = a[i].corner_scales[2 * c];
      EXPECT_EQ(a[i].corner_scales[2 * c + 1], a[i].corner_scales[2 * c]);  // uncalibrated: one scale
      // float scales through a double map: rounding of one float.
      EXPECT_NEAR(b[i].corner_scales[2 * c], std::sqrt(4 * raw * raw + 0.01), 1e-6 * (1 + 2 * raw)) << i;
      EXPECT_NEAR(b[i].corner_scales[2 * c + 1], 0.5 * raw, 1e-6 * raw) << i;
    }
    // The covariance is the one its corners and scales imply (BoxCovariance tests that derivation).
    lasernet::detector::Corners corners;
    std::array<float, 8> scales;
    std::memcpy(corners.data(), b[i].corners, sizeof b[i].corners);
    std::memcpy(scales.data(), b[i].corner_scales, sizeof b[i].corner_scales);
    const std::array<float, 25> expected = lasernet::detector::box_covariance(corners, scales);
    EXPECT_EQ(std::memcmp(b[i].covariance, expected.data(), sizeof b[i].covariance), 0) << i;
  }
  double pose[36];
  ASSERT_EQ(lasernet_pose_covariance(&b[0], pose), LASERNET_OK);
  EXPECT_EQ(pose[0], b[0].covariance[0]);                  // x x
  EXPECT_EQ(pose[1], b[0].covariance[1]);                  // x y
  EXPECT_EQ(pose[5], b[0].covariance[2]);                  // x yaw
  EXPECT_EQ(pose[5 * 6 + 5], b[0].covariance[2 * 5 + 2]);  // yaw yaw
  EXPECT_EQ(pose[2 * 6 + 2], 1e6);                         // z: not estimated
  EXPECT_EQ(pose[2 * 6 + 0], 0.0);
  EXPECT_EQ(lasernet_pose_covariance(nullptr, pose), LASERNET_ERROR_INVALID_ARGUMENT);
  EXPECT_EQ(lasernet_pose_covariance(&b[0], nullptr), LASERNET_ERROR_INVALID_ARGUMENT);
}

TEST(CApi, EveryMisuseIsAStatusWithAMessage) {
  Handle h;
  EXPECT_EQ(lasernet_detector_create("/nonexistent.lnw", nullptr, &h.d), LASERNET_ERROR_FORMAT);
  EXPECT_THAT(lasernet_last_create_error(), HasSubstr("/nonexistent.lnw: cannot open"));
  EXPECT_EQ(h.d, nullptr);
  EXPECT_EQ(lasernet_detector_create(nullptr, nullptr, &h.d), LASERNET_ERROR_INVALID_ARGUMENT);
  const unsigned char junk[100] = {1, 2, 3};
  EXPECT_EQ(lasernet_detector_create_from_memory(junk, sizeof(junk), nullptr, &h.d), LASERNET_ERROR_FORMAT);
  EXPECT_THAT(lasernet_last_create_error(), HasSubstr("not a lasernet weight file"));
  const auto bytes = model_bytes();
  lasernet_options options;
  lasernet_default_options(&options);
  options.threads = 0;
  EXPECT_EQ(lasernet_detector_create_from_memory(bytes.data(), bytes.size(), &options, &h.d),
            LASERNET_ERROR_INVALID_ARGUMENT);
  EXPECT_THAT(lasernet_last_create_error(), HasSubstr("threads must be at least 1"));
  options.threads = 1000000;
  EXPECT_EQ(lasernet_detector_create_from_memory(bytes.data(), bytes.size(), &options, &h.d),
            LASERNET_ERROR_INVALID_ARGUMENT);
  EXPECT_THAT(lasernet_last_create_error(), HasSubstr("threads must be 1 to 256, got 1000000"));
  options.threads = 1;
  // Used to be LASERNET_ERROR_INTERNAL "vector::_M_default_append" from sizing the point buffer.
  options.max_points = SIZE_MAX;
  EXPECT_EQ(lasernet_detector_create_from_memory(bytes.data(), bytes.size(), &options, &h.d),
            LASERNET_ERROR_INVALID_ARGUMENT);
  EXPECT_THAT(lasernet_last_create_error(), HasSubstr("max_points must be 1 to 268435456, got 18446744073709551615"));
  options.max_points = 100;
  ASSERT_EQ(lasernet_detector_create_from_memory(bytes.data(), bytes.size(), &options, &h.d), LASERNET_OK);
  std::vector<float> points(4 * 101, 1.0f);
  lasernet_point_cloud cloud = {points.data(), 101, 16, 0, 4, 8, 12};
  EXPECT_EQ(lasernet_detect(h.d, &cloud), LASERNET_ERROR_TOO_MANY_POINTS);
  EXPECT_THAT(lasernet_last_error(h.d), HasSubstr("101 points, more than max_points = 100"));
  cloud.count = 100;
  cloud.stride = 12;
  EXPECT_EQ(lasernet_detect(h.d, &cloud), LASERNET_ERROR_INVALID_ARGUMENT);
  EXPECT_THAT(lasernet_last_error(h.d),
              HasSubstr("intensity_offset 12 leaves no room for a float in a 12-byte record"));
  // Offsets and strides whose sums or products wrap used to pass the check and read outside the
  // buffer (SIGSEGV); each is now refused with nothing read.
  cloud.stride = 16;
  cloud.x_offset = SIZE_MAX - 3;
  EXPECT_EQ(lasernet_detect(h.d, &cloud), LASERNET_ERROR_INVALID_ARGUMENT);
  EXPECT_THAT(lasernet_last_error(h.d), HasSubstr("x_offset 18446744073709551612 leaves no room for a float"));
  cloud.x_offset = 0;
  cloud.stride = SIZE_MAX;
  EXPECT_EQ(lasernet_detect(h.d, &cloud), LASERNET_ERROR_INVALID_ARGUMENT);
  EXPECT_THAT(lasernet_last_error(h.d), HasSubstr("do not fit in the address space"));
  cloud.stride = SIZE_MAX / 64;
  EXPECT_EQ(lasernet_detect(h.d, &cloud), LASERNET_ERROR_INVALID_ARGUMENT);
  EXPECT_THAT(lasernet_last_error(h.d), HasSubstr("do not fit in the address space"));
  cloud.stride = 16;
  EXPECT_EQ(lasernet_detect(h.d, nullptr), LASERNET_ERROR_INVALID_ARGUMENT);
  EXPECT_EQ(lasernet_detect(nullptr, &cloud), LASERNET_ERROR_INVALID_ARGUMENT);
  cloud.count = 0;
  cloud.data = nullptr;
  EXPECT_EQ(lasernet_detect(h.d, &cloud), LASERNET_OK);
  size_t n = 7;
  EXPECT_EQ(lasernet_detections(h.d, &n), nullptr);
  EXPECT_EQ(n, 0u);
  EXPECT_EQ(lasernet_copy_detections(h.d, nullptr, 0, &n), LASERNET_OK);
  EXPECT_EQ(lasernet_copy_detections(h.d, nullptr, 1, &n), LASERNET_ERROR_INVALID_ARGUMENT);
  // The failed call says why (the message used to stay empty).
  EXPECT_THAT(lasernet_last_error(h.d), HasSubstr("lasernet_copy_detections: out is null but capacity is 1"));
  EXPECT_EQ(lasernet_copy_detections(h.d, nullptr, 5, &n), LASERNET_ERROR_INVALID_ARGUMENT);
  EXPECT_THAT(lasernet_last_error(h.d), HasSubstr("capacity is 5"));
  EXPECT_EQ(lasernet_stage_times_of(h.d, nullptr), LASERNET_ERROR_INVALID_ARGUMENT);
  EXPECT_THAT(lasernet_last_error(h.d), HasSubstr("times is null"));
  lasernet_detector_destroy(nullptr);
}

// The same sweep eight times from a sensor driving along +x at 3 m/s, oriented through the C API
// and, independently of it, by the library's MotionDirection on the C++ detector's detections of
// the same model: every field of every detection equal (MotionDirection's own tests check what it
// decides). Before the first orientation the fields read 0.5 and -1; once per sweep; bad
// arguments named.
TEST(CApi, OrientByMotionIsTheLibrarysMotionDirection) {
  const auto bytes = model_bytes();
  Handle h;
  ASSERT_EQ(lasernet_detector_create_from_memory(bytes.data(), bytes.size(), nullptr, &h.d), LASERNET_OK)
      << lasernet_last_create_error();
  lasernet_motion_direction* motion = nullptr;
  ASSERT_EQ(lasernet_motion_direction_create(h.d, &motion), LASERNET_OK) << lasernet_last_create_error();
  lasernet::detector::Detector reference = lasernet::detector::Detector::from_weights(
      lasernet::model_io::WeightFile::from_bytes(bytes.data(), bytes.size(), "model"), {});
  lasernet::detector::MotionDirectionConfig config;
  config.quarter_turn_classes = lasernet::detector::quarter_turn_classes_named(reference.config().classes);
  lasernet::detector::MotionDirection library(config);

  const auto sweep = lasernet::detector::testing::synthetic_sweep(800);
  const lasernet_point_cloud packed = {sweep.data(), sweep.size(), 16, 0, 4, 8, 12};
  std::size_t turned_in_all = 0, decided = 0;
  for (int k = 0; k < 8; ++k) {
    ASSERT_EQ(lasernet_detect(h.d, &packed), LASERNET_OK) << lasernet_last_error(h.d);
    size_t n = 0;
    const lasernet_detection* d = lasernet_detections(h.d, &n);
    ASSERT_GT(n, 0u);
    EXPECT_EQ(d[0].direction_probability, 0.5f);
    EXPECT_EQ(d[0].track, -1);
    size_t turned = 99;
    ASSERT_EQ(lasernet_orient_by_motion(motion, h.d, 0.3 * k, 0.0, 0.0, 0.1 * k, &turned), LASERNET_OK)
        << lasernet_last_error(h.d);
    d = lasernet_detections(h.d, &n);

    ASSERT_TRUE(reference.detect(sweep.data(), sweep.size()).ok);
    std::vector<lasernet::detector::Detection> expected = reference.detections();
    EXPECT_EQ(turned, library.apply(expected, {0.3 * k, 0.0, 0.0}, 0.1 * k)) << k;
    ASSERT_EQ(n, expected.size()) << k;
    for (size_t i = 0; i < n; ++i) {
      const lasernet::detector::Detection& e = expected[i];
      EXPECT_EQ(d[i].track, e.track) << k << " " << i;
      EXPECT_EQ(d[i].direction_probability, e.direction_probability) << k << " " << i;
      EXPECT_EQ(d[i].heading, e.box.heading) << k << " " << i;
      EXPECT_EQ(d[i].length, e.box.length) << k << " " << i;
      EXPECT_EQ(std::memcmp(d[i].corners, e.corners.data(), sizeof d[i].corners), 0) << k << " " << i;
      EXPECT_EQ(std::memcmp(d[i].corner_scales, e.corner_scales.data(), sizeof d[i].corner_scales), 0);
      EXPECT_EQ(std::memcmp(d[i].covariance, e.covariance.data(), sizeof d[i].covariance), 0);
      decided += d[i].direction_probability > 0.5f;
    }
    turned_in_all += turned;
    if (k > 0) {
      EXPECT_EQ(lasernet_orient_by_motion(motion, h.d, 0.3 * k, 0.0, 0.0, 0.1 * k, nullptr),
                LASERNET_ERROR_INVALID_ARGUMENT);
      EXPECT_THAT(lasernet_last_error(h.d), HasSubstr("already oriented"));
    }
  }
  // The comparison covers turned boxes: the sensor's 2.1 m over the sequence moves every object
  // in the fixed frame.
  EXPECT_GT(decided, 0u);
  EXPECT_GT(turned_in_all, 0u);
  ASSERT_EQ(lasernet_detect(h.d, &packed), LASERNET_OK);
  EXPECT_EQ(lasernet_orient_by_motion(motion, h.d, NAN, 0.0, 0.0, 0.9, nullptr), LASERNET_ERROR_INVALID_ARGUMENT);
  EXPECT_THAT(lasernet_last_error(h.d), HasSubstr("must be finite, found x nan"));
  EXPECT_EQ(lasernet_orient_by_motion(nullptr, h.d, 0, 0, 0, 0.9, nullptr), LASERNET_ERROR_INVALID_ARGUMENT);
  EXPECT_THAT(lasernet_last_error(h.d), HasSubstr("motion is null"));
  EXPECT_EQ(lasernet_orient_by_motion(motion, nullptr, 0, 0, 0, 0.9, nullptr), LASERNET_ERROR_INVALID_ARGUMENT);
  lasernet_motion_direction* none = nullptr;
  EXPECT_EQ(lasernet_motion_direction_create(nullptr, &none), LASERNET_ERROR_INVALID_ARGUMENT);
  EXPECT_THAT(lasernet_last_create_error(), HasSubstr("detector and out must not be null"));
  lasernet_motion_direction_destroy(motion);
  lasernet_motion_direction_destroy(nullptr);
}

// Source written for 0.2 initialised the two fields it had positionally; the appended ones are
// then zero, and struct_size 0 reads the struct as 0.2's.
TEST(CApi, OptionsWrittenFor02KeepWorking) {
  const auto bytes = model_bytes();
  // Written as 0.2's callers wrote it; the warning about the fields it leaves out is the point.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"
  const lasernet_options old_style = {2, 1000};
#pragma GCC diagnostic pop
  Handle h;
  ASSERT_EQ(lasernet_detector_create_from_memory(bytes.data(), bytes.size(), &old_style, &h.d), LASERNET_OK)
      << lasernet_last_create_error();
  lasernet_options defaults;
  lasernet_default_options(&defaults);
  EXPECT_EQ(defaults.struct_size, sizeof(lasernet_options));
  EXPECT_EQ(defaults.precision, LASERNET_PRECISION_FP32);
}

TEST(CApi, PrecisionAndStructSizeAreValidated) {
  const auto bytes = model_bytes();
  lasernet_options options;
  lasernet_default_options(&options);
  Handle h;
  options.precision = 7;
  EXPECT_EQ(lasernet_detector_create_from_memory(bytes.data(), bytes.size(), &options, &h.d),
            LASERNET_ERROR_INVALID_ARGUMENT);
  EXPECT_THAT(lasernet_last_create_error(), HasSubstr("lasernet_options.precision is 7"));
  EXPECT_THAT(lasernet_last_create_error(), HasSubstr("or LASERNET_PRECISION_INT8 (2)"));
  options.precision = LASERNET_PRECISION_FP32;
  options.struct_size = 4;
  EXPECT_EQ(lasernet_detector_create_from_memory(bytes.data(), bytes.size(), &options, &h.d),
            LASERNET_ERROR_INVALID_ARGUMENT);
  EXPECT_THAT(lasernet_last_create_error(), HasSubstr("lasernet_options.struct_size is 4"));
  EXPECT_EQ(h.d, nullptr);
}

// Where the CPU cannot run bf16 the create fails by name, so a host may fall back to FP32.
TEST(CApi, Bf16IsRefusedByNameWithoutItsDotProductAndDetectsWithIt) {
  const auto bytes = model_bytes();
  lasernet_options options;
  lasernet_default_options(&options);
  options.precision = LASERNET_PRECISION_BF16;
  {
    lasernet::test::ScopedFeatureMask mask(lasernet::kernels::kBf16DotFeature);
    Handle h;
    EXPECT_EQ(lasernet_detector_create_from_memory(bytes.data(), bytes.size(), &options, &h.d),
              LASERNET_ERROR_INVALID_ARGUMENT);
    EXPECT_THAT(lasernet_last_create_error(), HasSubstr(lasernet::test::needs(lasernet::test::bf16_implementation(),
                                                                              lasernet::kernels::kBf16DotFeature)));
  }
  if (!lasernet::test::bf16_runs()) GTEST_SKIP() << "this CPU lacks bf16 dot products";
  // The option reaches the network: the same sweep gives detections, not all equal to fp32's
  // (bf16 moves the head's output by ~1%), most of them within 0.5 m of an fp32 one of their
  // class (the detection-level agreement is measured on real sweeps by method.bf16_accuracy).
  const std::vector<lasernet_detection> low = detect_synthetic_sweep(bytes, options);
  options.precision = LASERNET_PRECISION_FP32;
  const std::vector<lasernet_detection> reference = detect_synthetic_sweep(bytes, options);
  ASSERT_GT(reference.size(), 0u);
  ASSERT_GT(low.size(), 0u);
  bool any_differs = low.size() != reference.size();
  std::size_t near = 0;
  for (std::size_t i = 0; i < low.size(); ++i) {
    if (i < reference.size()) any_differs = any_differs || std::memcmp(&low[i], &reference[i], sizeof low[i]) != 0;
    for (const lasernet_detection& r : reference)
      if (r.class_index == low[i].class_index &&
          std::hypot(r.center_x - low[i].center_x, r.center_y - low[i].center_y) < 0.5f) {
        ++near;
        break;
      }
  }
  EXPECT_TRUE(any_differs) << "bf16 gave fp32's detections bit for bit: the precision was not applied";
  EXPECT_GE(near * 10, low.size() * 8) << near << " of " << low.size();
}

// INT8 is taken as a precision, and a model without activation scales is refused by name at
// create (lasernet-quantize writes them; method.int8_accuracy runs a calibrated model end to end).
TEST(CApi, Int8NeedsAModelWithActivationScales) {
  const auto bytes = model_bytes();
  lasernet_options options;
  lasernet_default_options(&options);
  options.precision = LASERNET_PRECISION_INT8;
  Handle h;
  EXPECT_EQ(lasernet_detector_create_from_memory(bytes.data(), bytes.size(), &options, &h.d),
            LASERNET_ERROR_INVALID_ARGUMENT);
  EXPECT_THAT(lasernet_last_create_error(), HasSubstr("precision int8"));
  EXPECT_THAT(lasernet_last_create_error(), HasSubstr("has no activation scales"));
}

}  // namespace
