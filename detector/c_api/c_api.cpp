#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <exception>
#include <new>
#include <string>
#include <vector>

#include "lasernet/detector/detector.h"
#include "lasernet/detector/motion_direction.h"
#include "lasernet/lasernet.h"
#include "lasernet/model_io/format_error.h"

struct lasernet_detector {
  lasernet::detector::Detector detector;
  std::vector<lasernet::detector::Point> points;
  std::vector<lasernet_detection> results;
  mutable std::string error;  // set by const calls too (lasernet_copy_detections)
  bool oriented = false;      // lasernet_orient_by_motion ran on this sweep's results
};

struct lasernet_motion_direction {
  lasernet::detector::MotionDirection motion;
  std::vector<lasernet::detector::Detection> sweep;  // the sweep being oriented, its storage reused
};

namespace {

thread_local std::string create_error;

lasernet_status fail(std::string& slot, lasernet_status status, const std::string& message) {
  slot = message;
  return status;
}

// Runs `body`, turning every exception into a status and a message.
template <typename Body>
lasernet_status guarded(std::string& slot, Body&& body) {
  try {
    return body();
  } catch (const lasernet::model_io::FormatError& e) {
    return fail(slot, LASERNET_ERROR_FORMAT, e.what());
  } catch (const std::invalid_argument& e) {
    return fail(slot, LASERNET_ERROR_INVALID_ARGUMENT, e.what());
  } catch (const std::bad_alloc&) {
    return fail(slot, LASERNET_ERROR_OUT_OF_MEMORY, "out of memory");
  } catch (const std::exception& e) {
    return fail(slot, LASERNET_ERROR_INTERNAL, e.what());
  } catch (...) {
    return fail(slot, LASERNET_ERROR_INTERNAL, "unknown error");
  }
}

lasernet::detector::DetectorOptions to_options(const lasernet_options* options) {
  lasernet_options o;
  lasernet_default_options(&o);
  if (options != nullptr) o = *options;
  if (o.threads < 1)
    throw std::invalid_argument("lasernet_options.threads must be at least 1, got " + std::to_string(o.threads));
  if (o.max_points == 0 || o.max_points > lasernet::detector::kMaxPointsLimit)
    throw std::invalid_argument("lasernet_options.max_points must be 1 to " +
                                std::to_string(lasernet::detector::kMaxPointsLimit) + ", got " +
                                std::to_string(o.max_points));
  lasernet::detector::DetectorOptions d;
  d.threads = o.threads;
  d.max_points = o.max_points;
  if (o.struct_size == 0) return d;  // written for 0.2: no precision field
  if (o.struct_size < offsetof(lasernet_options, precision) + sizeof o.precision)
    throw std::invalid_argument("lasernet_options.struct_size is " + std::to_string(o.struct_size) +
                                ": expected 0 (a 0.2 struct) or at least " +
                                std::to_string(offsetof(lasernet_options, precision) + sizeof o.precision));
  switch (o.precision) {
    case LASERNET_PRECISION_FP32:
      break;
    case LASERNET_PRECISION_BF16:
      d.precision = lasernet::engine::Precision::kBf16;
      break;
    case LASERNET_PRECISION_INT8:
      d.precision = lasernet::engine::Precision::kInt8;
      break;
    default:
      throw std::invalid_argument("lasernet_options.precision is " + std::to_string(o.precision) +
                                  ": expected LASERNET_PRECISION_FP32 (0), LASERNET_PRECISION_BF16 (1) or "
                                  "LASERNET_PRECISION_INT8 (2)");
  }
  return d;
}

// What is wrong with a point array's layout, or "" when every field of every record lies inside
// `count * stride` bytes from `data` with no size computation overflowing (the caller guarantees that
// many bytes are readable: the struct carries no buffer length to check against).
std::string point_layout_problem(const lasernet_point_cloud& cloud) {
  if (cloud.data == nullptr) return "points.data is null and points.count is " + std::to_string(cloud.count);
  const std::size_t offsets[4] = {cloud.x_offset, cloud.y_offset, cloud.z_offset, cloud.intensity_offset};
  const char* names[4] = {"x_offset", "y_offset", "z_offset", "intensity_offset"};
  for (int f = 0; f < 4; ++f)
    if (offsets[f] > cloud.stride || cloud.stride - offsets[f] < sizeof(float))
      return std::string("points.") + names[f] + " " + std::to_string(offsets[f]) +
             " leaves no room for a float in a " + std::to_string(cloud.stride) + "-byte record (points.stride)";
  std::size_t span = 0;
  if (__builtin_mul_overflow(cloud.count, cloud.stride, &span) || span > static_cast<std::size_t>(PTRDIFF_MAX))
    return std::to_string(cloud.count) + " records of " + std::to_string(cloud.stride) +
           " bytes (points.count x points.stride) do not fit in the address space";
  if (reinterpret_cast<std::uintptr_t>(cloud.data) > UINTPTR_MAX - span)
    return "points.data plus points.count x points.stride wraps around the address space";
  return "";
}

lasernet_detection to_c_detection(const lasernet::detector::Detection& det) {
  lasernet_detection out;
  out.class_index = det.cls;
  out.score = det.score;
  out.center_x = det.box.center_x;
  out.center_y = det.box.center_y;
  out.heading = det.box.heading;
  out.length = det.box.length;
  out.width = det.box.width;
  std::memcpy(out.corners, det.corners.data(), sizeof(out.corners));
  std::memcpy(out.corner_scales, det.corner_scales.data(), sizeof(out.corner_scales));
  out.pixels = det.points;
  std::memcpy(out.covariance, det.covariance.data(), sizeof(out.covariance));
  out.direction_probability = det.direction_probability;
  out.track = det.track;
  return out;
}

lasernet_status finish_create(lasernet::detector::Detector detector, std::size_t max_points, lasernet_detector** out) {
  auto* handle = new lasernet_detector{std::move(detector), {}, {}, {}, false};
  handle->points.resize(max_points);
  handle->results.reserve(static_cast<std::size_t>(handle->detector.config().postprocess.max_detections));
  *out = handle;
  return LASERNET_OK;
}

}  // namespace

extern "C" {

int lasernet_version(void) { return LASERNET_VERSION_NUMBER; }
const char* lasernet_version_string(void) { return LASERNET_VERSION_STRING; }

void lasernet_default_options(lasernet_options* options) {
  if (options == nullptr) return;
  options->threads = 1;
  options->max_points = lasernet::detector::kDefaultMaxPoints;
  options->struct_size = sizeof(lasernet_options);
  options->precision = LASERNET_PRECISION_FP32;
}

lasernet_status lasernet_detector_create(const char* path, const lasernet_options* options, lasernet_detector** out) {
  if (out != nullptr) *out = nullptr;
  return guarded(create_error, [&] {
    if (path == nullptr || out == nullptr)
      return fail(create_error, LASERNET_ERROR_INVALID_ARGUMENT,
                  "lasernet_detector_create: path and out must not be null");
    const auto o = to_options(options);
    return finish_create(lasernet::detector::Detector::load(path, o), o.max_points, out);
  });
}

lasernet_status lasernet_detector_create_from_memory(const void* data, size_t size, const lasernet_options* options,
                                                     lasernet_detector** out) {
  if (out != nullptr) *out = nullptr;
  return guarded(create_error, [&] {
    if ((data == nullptr && size > 0) || out == nullptr)
      return fail(create_error, LASERNET_ERROR_INVALID_ARGUMENT,
                  "lasernet_detector_create_from_memory: data and out must not be null");
    const auto o = to_options(options);
    auto weights =
        lasernet::model_io::WeightFile::from_bytes(static_cast<const std::uint8_t*>(data), size, "weight buffer");
    return finish_create(lasernet::detector::Detector::from_weights(std::move(weights), o), o.max_points, out);
  });
}

void lasernet_detector_destroy(lasernet_detector* detector) { delete detector; }

const char* lasernet_last_create_error(void) { return create_error.c_str(); }

const char* lasernet_last_error(const lasernet_detector* detector) {
  return detector == nullptr ? "null detector" : detector->error.c_str();
}

lasernet_status lasernet_detect(lasernet_detector* d, const lasernet_point_cloud* cloud) {
  if (d == nullptr) return LASERNET_ERROR_INVALID_ARGUMENT;
  d->results.clear();
  d->oriented = false;
  return guarded(d->error, [&] {
    if (cloud == nullptr) return fail(d->error, LASERNET_ERROR_INVALID_ARGUMENT, "lasernet_detect: points is null");
    if (cloud->count > d->points.size())
      return fail(d->error, LASERNET_ERROR_TOO_MANY_POINTS,
                  "lasernet_detect: the sweep has " + std::to_string(cloud->count) +
                      " points, more than max_points = " + std::to_string(d->points.size()));
    if (cloud->count > 0) {
      const std::string problem = point_layout_problem(*cloud);
      if (!problem.empty()) return fail(d->error, LASERNET_ERROR_INVALID_ARGUMENT, "lasernet_detect: " + problem);
    }
    const auto* base = static_cast<const unsigned char*>(cloud->data);
    for (std::size_t i = 0; i < cloud->count; ++i) {
      const unsigned char* record = base + i * cloud->stride;
      lasernet::detector::Point& p = d->points[i];
      std::memcpy(&p.x, record + cloud->x_offset, sizeof(float));
      std::memcpy(&p.y, record + cloud->y_offset, sizeof(float));
      std::memcpy(&p.z, record + cloud->z_offset, sizeof(float));
      std::memcpy(&p.intensity, record + cloud->intensity_offset, sizeof(float));
    }
    const lasernet::detector::Status status = d->detector.detect(d->points.data(), cloud->count);
    if (!status.ok) return fail(d->error, LASERNET_ERROR_INTERNAL, status.message);
    for (const auto& det : d->detector.detections()) d->results.push_back(to_c_detection(det));
    d->error.clear();
    return LASERNET_OK;
  });
}

lasernet_status lasernet_motion_direction_create(const lasernet_detector* detector, lasernet_motion_direction** out) {
  if (out != nullptr) *out = nullptr;
  return guarded(create_error, [&] {
    if (detector == nullptr || out == nullptr)
      return fail(create_error, LASERNET_ERROR_INVALID_ARGUMENT,
                  "lasernet_motion_direction_create: detector and out must not be null");
    auto* handle = new lasernet_motion_direction{
        lasernet::detector::MotionDirection(
            lasernet::detector::motion_direction_config(detector->detector.config().classes)),
        {}};
    handle->sweep.reserve(static_cast<std::size_t>(detector->detector.config().postprocess.max_detections));
    *out = handle;
    return LASERNET_OK;
  });
}

void lasernet_motion_direction_destroy(lasernet_motion_direction* motion) { delete motion; }

lasernet_status lasernet_orient_by_motion(lasernet_motion_direction* m, lasernet_detector* d, double sensor_x,
                                          double sensor_y, double sensor_yaw, double time_seconds, size_t* turned) {
  if (turned != nullptr) *turned = 0;
  if (d == nullptr) return LASERNET_ERROR_INVALID_ARGUMENT;
  return guarded(d->error, [&] {
    if (m == nullptr)
      return fail(d->error, LASERNET_ERROR_INVALID_ARGUMENT, "lasernet_orient_by_motion: motion is null");
    if (!std::isfinite(sensor_x) || !std::isfinite(sensor_y) || !std::isfinite(sensor_yaw) ||
        !std::isfinite(time_seconds))
      return fail(d->error, LASERNET_ERROR_INVALID_ARGUMENT,
                  "lasernet_orient_by_motion: the pose and time must be finite, found x " + std::to_string(sensor_x) +
                      ", y " + std::to_string(sensor_y) + ", yaw " + std::to_string(sensor_yaw) + ", time " +
                      std::to_string(time_seconds));
    if (d->oriented)
      return fail(d->error, LASERNET_ERROR_INVALID_ARGUMENT,
                  "lasernet_orient_by_motion: this sweep's detections are already oriented (once per "
                  "lasernet_detect)");
    const auto& detections = d->detector.detections();
    m->sweep.assign(detections.begin(), detections.end());
    const std::size_t n = m->motion.apply(m->sweep, {sensor_x, sensor_y, sensor_yaw}, time_seconds);
    d->results.clear();
    for (const auto& det : m->sweep) d->results.push_back(to_c_detection(det));
    d->oriented = true;
    if (turned != nullptr) *turned = n;
    d->error.clear();
    return LASERNET_OK;
  });
}

lasernet_status lasernet_pose_covariance(const lasernet_detection* detection, double* out) {
  if (detection == nullptr || out == nullptr) return LASERNET_ERROR_INVALID_ARGUMENT;
  lasernet::detector::Detection d;
  std::memcpy(d.covariance.data(), detection->covariance, sizeof(detection->covariance));
  const std::array<double, 36> pose = lasernet::detector::pose_covariance(d, lasernet::detector::kUnknownPoseVariance);
  std::memcpy(out, pose.data(), sizeof(double) * pose.size());
  return LASERNET_OK;
}

const lasernet_detection* lasernet_detections(const lasernet_detector* d, size_t* count) {
  if (count != nullptr) *count = d == nullptr ? 0 : d->results.size();
  return d == nullptr || d->results.empty() ? nullptr : d->results.data();
}

lasernet_status lasernet_copy_detections(const lasernet_detector* d, lasernet_detection* out, size_t capacity,
                                         size_t* count) {
  if (d == nullptr) return LASERNET_ERROR_INVALID_ARGUMENT;
  if (count == nullptr)
    return fail(d->error, LASERNET_ERROR_INVALID_ARGUMENT, "lasernet_copy_detections: count must not be null");
  if (out == nullptr && capacity > 0)
    return fail(d->error, LASERNET_ERROR_INVALID_ARGUMENT,
                "lasernet_copy_detections: out is null but capacity is " + std::to_string(capacity) +
                    " (pass capacity 0 to ask only for the count)");
  *count = d->results.size();
  const std::size_t n = std::min(capacity, d->results.size());
  if (n > 0) std::memcpy(out, d->results.data(), n * sizeof(lasernet_detection));
  return LASERNET_OK;
}

size_t lasernet_class_count(const lasernet_detector* d) {
  return d == nullptr ? 0 : d->detector.config().classes.size();
}

const char* lasernet_class_name(const lasernet_detector* d, int32_t cls) {
  if (d == nullptr || cls < 0 || static_cast<std::size_t>(cls) >= d->detector.config().classes.size()) return nullptr;
  return d->detector.class_name(cls).c_str();
}

lasernet_status lasernet_stage_times_of(const lasernet_detector* d, lasernet_stage_times* times) {
  if (d == nullptr) return LASERNET_ERROR_INVALID_ARGUMENT;
  if (times == nullptr)
    return fail(d->error, LASERNET_ERROR_INVALID_ARGUMENT, "lasernet_stage_times_of: times is null");
  const auto& t = d->detector.times();
  *times = {t.projection, t.network, t.decoding, t.clustering, t.nms};
  return LASERNET_OK;
}

}  // extern "C"
