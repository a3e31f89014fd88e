// The lasernet Python module: numpy in, numpy out, over the library's Detector, readers, range
// image and network. Thin by design: every computation is the library's; this file converts
// arrays and errors.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "kitti_labels.h"
#include "lasernet/detector/detector.h"
#include "lasernet/detector/motion_direction.h"
#include "lasernet/detector/point_cloud_io.h"
#include "lasernet/detector/point_fields.h"
#include "lasernet/detector/postprocess.h"
#include "lasernet/detector/range_image.h"
#include "lasernet/engine/network.h"
#include "lasernet/model_io/format_error.h"
#include "lasernet/model_io/weight_file.h"
#include "lasernet/version.h"

namespace py = pybind11;
namespace det = lasernet::detector;

namespace {

using FloatArray = py::array_t<float, py::array::c_style>;

// Points as the detector reads them. A C-contiguous float32 (N, 4) array is read where it lies
// (`points` points into it); anything else the caller may hand over is converted into `storage`.
struct PointBuffer {
  const det::Point* points = nullptr;
  std::size_t count = 0;
  std::vector<det::Point> storage;
  py::object keep_alive;  // the array whose memory `points` is, while it is read
};

std::string text_of(py::handle object) { return py::str(object).cast<std::string>(); }

// A structured dtype's field type as the library names point fields; nullopt for any other.
std::optional<det::FieldType> field_type_of(const py::dtype& type) {
  const std::string order(1, type.attr("byteorder").cast<std::string>()[0]);
  if (order == ">" || (order == "=" && py::module_::import("sys").attr("byteorder").cast<std::string>() != "little"))
    return std::nullopt;  // the library reads little-endian fields
  const char kind = type.kind();
  const auto size = type.itemsize();
  if (kind == 'f' && size == 4) return det::FieldType::kFloat32;
  if (kind == 'f' && size == 8) return det::FieldType::kFloat64;
  if (kind == 'u' && size == 1) return det::FieldType::kUint8;
  if (kind == 'u' && size == 2) return det::FieldType::kUint16;
  if (kind == 'u' && size == 4) return det::FieldType::kUint32;
  if (kind == 'i' && size == 1) return det::FieldType::kInt8;
  if (kind == 'i' && size == 2) return det::FieldType::kInt16;
  if (kind == 'i' && size == 4) return det::FieldType::kInt32;
  return std::nullopt;
}

// A one-dimensional structured array's records through the library's PointCloud2-style field
// reading (detector/point_fields.h): the same names and types a ROS cloud has.
void convert_records(const py::array& array, PointBuffer& buffer) {
  if (array.ndim() != 1) throw py::value_error("points: a structured array must be one-dimensional");
  if (!(array.flags() & py::array::c_style))
    throw py::value_error("points: the structured array is not C-contiguous; pass numpy.ascontiguousarray(points)");
  std::vector<det::PointField> fields;
  const py::dict described = array.dtype().attr("fields");
  for (const auto& [name, value] : described) {
    const py::tuple field = py::reinterpret_borrow<py::tuple>(value);
    const py::dtype type = field[0].cast<py::dtype>();
    const auto kind = field_type_of(type);
    const std::string field_name = name.cast<std::string>();
    if (!kind) {
      // Fields the detector does not read may be of any type; one it reads must be readable.
      for (const char* used : {"x", "y", "z", "intensity", "i", "reflectivity"})
        if (field_name == used)
          throw py::value_error("points: field '" + field_name + "' is " + text_of(type) +
                                "; expected little-endian float32 or float64 (intensity also uint8 or uint16)");
      continue;
    }
    fields.push_back({field_name, field[1].cast<std::size_t>(), *kind});
  }
  try {
    const det::PointRecordLayout layout = det::layout_from_fields(fields, static_cast<std::size_t>(array.itemsize()));
    det::points_from_records(array.data(), static_cast<std::size_t>(array.shape(0)), layout, buffer.storage);
  } catch (const std::invalid_argument& e) {
    throw py::value_error(std::string("points: ") + e.what());
  }
  buffer.points = buffer.storage.data();
  buffer.count = buffer.storage.size();
}

void reject_non_finite(const PointBuffer& buffer) {
  for (std::size_t i = 0; i < buffer.count; ++i) {
    const det::Point& p = buffer.points[i];
    if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z) || !std::isfinite(p.intensity))
      throw py::value_error("points: row " + std::to_string(i) + " is not finite (" + std::to_string(p.x) + ", " +
                            std::to_string(p.y) + ", " + std::to_string(p.z) + ", " + std::to_string(p.intensity) +
                            "); drop such points first, or pass drop_nonfinite=True to have the detector drop them");
  }
}

PointBuffer point_buffer(const py::array& array, bool drop_nonfinite) {
  PointBuffer buffer;
  if (array.dtype().attr("fields").is_none()) {
    if (array.ndim() != 2 || array.shape(1) != 4)
      throw py::value_error(
          "points: expected an (N, 4) array of x, y, z, intensity, got shape " +
          text_of(py::tuple(py::cast(std::vector<py::ssize_t>(array.shape(), array.shape() + array.ndim())))));
    if (!array.dtype().is(py::dtype::of<float>()))
      throw py::value_error("points: expected float32, got " + text_of(array.dtype()) +
                            "; convert with points.astype(numpy.float32)");
    if (!(array.flags() & py::array::c_style))
      throw py::value_error("points: the array is not C-contiguous; pass numpy.ascontiguousarray(points)");
    buffer.points = static_cast<const det::Point*>(array.data());
    buffer.count = static_cast<std::size_t>(array.shape(0));
    buffer.keep_alive = array;
  } else {
    convert_records(array, buffer);
  }
  if (!drop_nonfinite) reject_non_finite(buffer);
  return buffer;
}

template <typename T>
py::array_t<T> array_of(std::vector<py::ssize_t> shape) {
  return py::array_t<T>(shape);
}

// One sweep's detections as arrays, one row per object.
struct Detections {
  py::array_t<std::int32_t> class_ids, pixels;
  std::vector<std::string> class_names;
  py::array_t<float> scores, centers, headings, lengths, widths, corners, corner_scales, covariances,
      direction_probabilities;
  py::array_t<std::int64_t> tracks;
  py::array_t<double> pose_covariances;
  py::dict times, points;
  std::size_t size = 0;

  py::dict at(py::ssize_t index) const {
    const auto n = static_cast<py::ssize_t>(size);
    if (index < 0) index += n;
    if (index < 0 || index >= n)
      throw py::index_error("detection " + std::to_string(index) + " of " + std::to_string(n));
    const auto i = static_cast<std::size_t>(index);
    const auto row = [&](const py::array_t<float>& a) { return py::array(a[py::int_(i)]).attr("copy")(); };
    py::dict d;
    d["class"] = class_names[i];
    d["class_id"] = class_ids.at(index);
    d["score"] = scores.at(index);
    d["center"] = row(centers);
    d["heading"] = headings.at(index);
    d["length"] = lengths.at(index);
    d["width"] = widths.at(index);
    d["corners"] = row(corners);
    d["corner_scales"] = row(corner_scales);
    d["covariance"] = row(covariances);
    d["pose_covariance"] = py::array(pose_covariances[py::int_(i)]).attr("copy")();
    d["pixels"] = pixels.at(index);
    d["direction_probability"] = direction_probabilities.at(index);
    d["track"] = tracks.at(index) >= 0 ? py::object(py::int_(tracks.at(index))) : py::object(py::none());
    return d;
  }
};

Detections detections_of(const det::Detector& detector, const std::vector<det::Detection>& found) {
  const auto n = static_cast<py::ssize_t>(found.size());
  Detections out;
  out.size = found.size();
  out.class_ids = array_of<std::int32_t>({n});
  out.pixels = array_of<std::int32_t>({n});
  out.scores = array_of<float>({n});
  out.centers = array_of<float>({n, 2});
  out.headings = array_of<float>({n});
  out.lengths = array_of<float>({n});
  out.widths = array_of<float>({n});
  out.corners = array_of<float>({n, 4, 2});
  out.corner_scales = array_of<float>({n, 4, 2});
  out.covariances = array_of<float>({n, 5, 5});
  out.pose_covariances = array_of<double>({n, 6, 6});
  out.direction_probabilities = array_of<float>({n});
  out.tracks = array_of<std::int64_t>({n});
  for (py::ssize_t i = 0; i < n; ++i) {
    const det::Detection& d = found[static_cast<std::size_t>(i)];
    out.class_ids.mutable_at(i) = d.cls;
    out.class_names.push_back(detector.class_name(d.cls));
    out.pixels.mutable_at(i) = d.points;
    out.scores.mutable_at(i) = d.score;
    out.centers.mutable_at(i, 0) = d.box.center_x;
    out.centers.mutable_at(i, 1) = d.box.center_y;
    out.headings.mutable_at(i) = d.box.heading;
    out.lengths.mutable_at(i) = d.box.length;
    out.widths.mutable_at(i) = d.box.width;
    std::memcpy(out.corners.mutable_data(i), d.corners.data(), sizeof d.corners);
    std::memcpy(out.corner_scales.mutable_data(i), d.corner_scales.data(), sizeof d.corner_scales);
    std::memcpy(out.covariances.mutable_data(i), d.covariance.data(), sizeof d.covariance);
    const std::array<double, 36> pose = det::pose_covariance(d, det::kUnknownPoseVariance);
    std::memcpy(out.pose_covariances.mutable_data(i), pose.data(), sizeof pose);
    out.direction_probabilities.mutable_at(i) = d.direction_probability;
    out.tracks.mutable_at(i) = d.track;
  }
  const det::StageTimes& t = detector.times();
  out.times["projection"] = t.projection;
  out.times["network"] = t.network;
  out.times["decoding"] = t.decoding;
  out.times["clustering"] = t.clustering;
  out.times["nms"] = t.nms;
  out.times["total"] = t.total();
  const det::ProjectionStats& s = detector.stats();
  out.points["total"] = s.points;
  out.points["projected"] = s.projected;
  out.points["cells_filled"] = s.cells_filled;
  out.points["dropped_not_finite"] = s.dropped_not_finite;
  out.points["dropped_range"] = s.dropped_range;
  out.points["dropped_outside_view"] = s.dropped_outside_view;
  return out;
}

class PyDetector {
 public:
  PyDetector(const std::string& model, int threads, const std::string& precision, std::size_t max_points,
             bool calibrated) {
    det::DetectorOptions options;
    options.threads = threads;
    options.precision = lasernet::engine::parse_precision(precision);
    options.max_points = max_points;
    options.calibrated = calibrated;
    detector_ = std::make_unique<det::Detector>(det::Detector::load(model, options));
    max_points_ = max_points;
    motion_ = det::MotionDirection(det::motion_direction_config(detector_->config().classes));
  }

  Detections detect(const py::array& points, bool drop_nonfinite, const py::object& pose, const py::object& time) {
    if (pose.is_none() != time.is_none())
      throw py::value_error("detect: pose and time go together (the sensor's (x, y, yaw) and the sweep's seconds)");
    det::SensorPose sensor;
    double seconds = 0;
    if (!pose.is_none()) {
      const auto values = pose.cast<std::vector<double>>();
      if (values.size() != 3)
        throw py::value_error("detect: pose is (x, y, yaw), found " + std::to_string(values.size()) + " values");
      seconds = time.cast<double>();
      if (!std::isfinite(values[0]) || !std::isfinite(values[1]) || !std::isfinite(values[2]) ||
          !std::isfinite(seconds))
        throw py::value_error("detect: pose and time must be finite");
      sensor = {values[0], values[1], values[2]};
    }
    PointBuffer buffer = point_buffer(points, drop_nonfinite);
    if (buffer.count > max_points_)
      throw py::value_error("points: the sweep has " + std::to_string(buffer.count) +
                            " points, more than this detector's max_points of " + std::to_string(max_points_));
    det::Status status;
    {
      py::gil_scoped_release unlocked;
      status = detector_->detect(buffer.points, buffer.count);
    }
    last_input_ = reinterpret_cast<std::uintptr_t>(buffer.points);
    if (!status.ok) throw std::runtime_error(status.message);
    if (pose.is_none()) return detections_of(*detector_, detector_->detections());
    oriented_.assign(detector_->detections().begin(), detector_->detections().end());
    motion_.apply(oriented_, sensor, seconds);
    return detections_of(*detector_, oriented_);
  }

  void reset_motion() { motion_.reset(); }

  const det::DetectorConfig& config() const { return detector_->config(); }
  std::uintptr_t last_input_address() const { return last_input_; }

 private:
  std::unique_ptr<det::Detector> detector_;
  std::size_t max_points_ = 0;
  std::uintptr_t last_input_ = 0;
  det::MotionDirection motion_;
  std::vector<det::Detection> oriented_;
};

FloatArray points_array(const std::vector<det::Point>& points) {
  FloatArray out({static_cast<py::ssize_t>(points.size()), py::ssize_t{4}});
  if (!points.empty()) std::memcpy(out.mutable_data(), points.data(), points.size() * sizeof(det::Point));
  return out;
}

class PyRangeImage {
 public:
  explicit PyRangeImage(const det::ProjectionConfig& config) : image_(config) {}

  // (image [5, rows, columns], cell_points [rows, columns]) of a sweep.
  py::tuple project(const py::array& points) {
    PointBuffer buffer = point_buffer(points, true);
    image_.project(buffer.points, buffer.count);
    const auto rows = static_cast<py::ssize_t>(image_.config().rows);
    const auto columns = static_cast<py::ssize_t>(image_.config().columns);
    FloatArray image({py::ssize_t{5}, rows, columns});
    std::memcpy(image.mutable_data(), image_.image(), sizeof(float) * static_cast<std::size_t>(5 * rows * columns));
    py::array_t<std::int32_t> cells({rows, columns});
    std::memcpy(cells.mutable_data(), image_.cell_points(),
                sizeof(std::int32_t) * static_cast<std::size_t>(rows * columns));
    return py::make_tuple(image, cells);
  }

  std::pair<std::int64_t, std::int64_t> shape() const { return {image_.config().rows, image_.config().columns}; }

 private:
  det::RangeImage image_;
};

class PyNetwork {
 public:
  PyNetwork(const std::string& model, int threads, const std::string& precision) : threads_(threads) {
    lasernet::engine::GraphOptions options;
    options.precision = lasernet::engine::parse_precision(precision);
    network_ = std::make_unique<lasernet::engine::Network>(lasernet::engine::Network::load(model, options));
    network_->prepare(network_->config().input_height, network_->config().input_width, threads);
  }

  FloatArray run(const py::array& image) {
    const py::ssize_t c = network_->input_channels(), h = network_->height(), w = network_->width();
    if (!image.dtype().is(py::dtype::of<float>()) || image.ndim() != 3 || image.shape(0) != c || image.shape(1) != h ||
        image.shape(2) != w || !(image.flags() & py::array::c_style))
      throw py::value_error("image: expected a C-contiguous float32 array of shape (" + std::to_string(c) + ", " +
                            std::to_string(h) + ", " + std::to_string(w) + ")");
    FloatArray head({static_cast<py::ssize_t>(network_->output_channels()), h, w});
    const float* in = static_cast<const float*>(image.data());
    float* out = head.mutable_data();
    {
      py::gil_scoped_release unlocked;
      network_->run(in, out, threads_);
    }
    return head;
  }

  std::string config_json() const { return network_->config().json; }

 private:
  std::unique_ptr<lasernet::engine::Network> network_;
  int threads_;
};

}  // namespace

PYBIND11_MODULE(lasernet, m) {
  m.doc() = "LaserNet LiDAR detection on the CPU, with a Laplace distribution over every box's corners.";
  m.attr("__version__") = LASERNET_VERSION_STRING;
  // The library's errors keep their message: a bad file or configuration (FormatError) is a
  // ValueError here, as pybind11 makes std::invalid_argument (a bad option) one; running out of
  // memory (ResourceError, whose message names the file and the bytes) a MemoryError; the rest are
  // RuntimeErrors.
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const lasernet::model_io::FormatError& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
    } catch (const lasernet::model_io::ResourceError& e) {
      PyErr_SetString(PyExc_MemoryError, e.what());
    }
  });

  py::class_<Detections>(m, "Detections", "One sweep's detections, one row per object in every array.")
      .def_readonly("class_ids", &Detections::class_ids, "int32 (n,): index into the model's classes")
      .def_readonly("class_names", &Detections::class_names, "list of n class names")
      .def_readonly("scores", &Detections::scores, "float32 (n,)")
      .def_readonly("centers", &Detections::centers, "float32 (n, 2): x, y in the sensor frame, metres")
      .def_readonly("headings", &Detections::headings, "float32 (n,): radians, counter-clockwise from +x")
      .def_readonly("lengths", &Detections::lengths, "float32 (n,)")
      .def_readonly("widths", &Detections::widths, "float32 (n,)")
      .def_readonly("corners", &Detections::corners,
                    "float32 (n, 4, 2): front-left, front-right, rear-right, rear-left corner means")
      .def_readonly("corner_scales", &Detections::corner_scales,
                    "float32 (n, 4, 2): each corner's Laplace scales along and across the heading")
      .def_readonly("covariances", &Detections::covariances,
                    "float32 (n, 5, 5): covariance of (x, y, heading, length, width)")
      .def_readonly("pose_covariances", &Detections::pose_covariances,
                    "float64 (n, 6, 6): ROS PoseWithCovariance layout (x, y, z, roll, pitch, yaw)")
      .def_readonly("pixels", &Detections::pixels, "int32 (n,): range-image pixels fused into each")
      .def_readonly("direction_probabilities", &Detections::direction_probabilities,
                    "float32 (n,): probability that each heading points to the front, not the back (0.5 "
                    "unless detect() was given the sensor's pose and the sweep's time)")
      .def_readonly("tracks", &Detections::tracks, "int64 (n,): each detection's track id, -1 without a pose")
      .def_readonly("times", &Detections::times, "milliseconds of each stage")
      .def_readonly("points", &Detections::points, "the sweep's point counts, as lasernet-detect's JSON gives them")
      .def("__len__", [](const Detections& d) { return d.size; })
      .def("__getitem__", &Detections::at, py::arg("index"), "detection `index` as a dict")
      .def(
          "to_dicts",
          [](const Detections& d) {
            py::list out;
            for (std::size_t i = 0; i < d.size; ++i) out.append(d.at(static_cast<py::ssize_t>(i)));
            return out;
          },
          "every detection as a dict, in score order")
      .def(
          "to_kitti",
          [](const Detections& d, double sensor_height) {
            std::vector<std::string> lines;
            for (std::size_t i = 0; i < d.size; ++i) {
              const auto k = static_cast<py::ssize_t>(i);
              const det::Box box{d.centers.at(k, 0), d.centers.at(k, 1), d.headings.at(k), d.lengths.at(k),
                                 d.widths.at(k)};
              lines.push_back(
                  lasernet::tools::kitti_label_line(d.class_names[i], d.scores.at(k), box, sensor_height, nullptr));
            }
            return lines;
          },
          py::arg("sensor_height") = 1.73,
          "KITTI label lines (lasernet-detect --format kitti without --calib): nominal axes, no 2-D box");

  py::class_<PyDetector>(m, "Detector",
                         "A loaded model that turns sweeps into detections. Not thread-safe: one per thread; "
                         "detect() releases the GIL while it runs.")
      .def(py::init<const std::string&, int, const std::string&, std::size_t, bool>(), py::arg("model"),
           py::arg("threads") = 2, py::arg("precision") = "fp32", py::arg("max_points") = det::kDefaultMaxPoints,
           py::arg("calibrated") = true,
           "model: a .lnw file; precision: fp32, bf16 or int8; calibrated: apply the model's "
           "postprocess.calibration")
      .def("detect", &PyDetector::detect, py::arg("points"), py::arg("drop_nonfinite") = false,
           py::arg("pose") = py::none(), py::arg("time") = py::none(),
           "points: a C-contiguous float32 (N, 4) array of x, y, z, intensity (read in place), or a "
           "structured array with fields x, y, z (float32/64) and intensity, i or reflectivity (float32/64, "
           "or uint8/uint16 scaled to [0, 1]). Non-finite points raise ValueError unless drop_nonfinite. "
           "pose (the sensor's x, y, yaw in a fixed frame) and time (the sweep's seconds, increasing): "
           "the detections are followed across calls and each box faces the way its track moves, with "
           "its track id and direction probability (lasernet_orient_by_motion in the C API)")
      .def("reset_motion", &PyDetector::reset_motion, "forget the tracks of detect(pose=...): a new sequence")
      .def_property_readonly(
          "classes", [](const PyDetector& d) { return d.config().classes; }, "the model's class names")
      .def_property_readonly(
          "last_input_address", &PyDetector::last_input_address,
          "address of the point buffer the last detect() read (equal to a float32 input's own data pointer)");

  py::class_<PyRangeImage>(m, "RangeImage", "The model's projection of a sweep into its range image.")
      .def(py::init([](const std::string& model) {
             const auto weights = lasernet::model_io::WeightFile::open(model);
             return PyRangeImage(det::parse_detector_config(weights.config().json, model).projection);
           }),
           py::arg("model"))
      .def("project", &PyRangeImage::project, py::arg("points"),
           "(image float32 (5, rows, columns), cell_points int32 (rows, columns), -1 where empty)")
      .def_property_readonly("shape", &PyRangeImage::shape, "(rows, columns)");

  py::class_<PyNetwork>(m, "Network", "The network alone: a range image in, the raw head out.")
      .def(py::init<const std::string&, int, const std::string&>(), py::arg("model"), py::arg("threads") = 2,
           py::arg("precision") = "fp32")
      .def("run", &PyNetwork::run, py::arg("image"),
           "head float32 (channels, rows, columns) of a (5, rows, columns) image")
      .def_property_readonly("config_json", &PyNetwork::config_json, "the model's configuration");

  m.def(
      "read_kitti_bin", [](const std::string& path) { return points_array(det::read_kitti_bin(path)); },
      py::arg("path"), "a KITTI .bin sweep as float32 (N, 4)");
  m.def(
      "read_pcd",
      [](const std::string& path, double intensity_scale) {
        det::PointCloudOptions options;
        options.float_intensity_scale = intensity_scale;
        return points_array(det::read_pcd(path, options).points);
      },
      py::arg("path"), py::arg("intensity_scale") = 1.0, "a PCD sweep as float32 (N, 4)");
}
