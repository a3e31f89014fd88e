// lasernet_ros_node: LaserNet on a ROS 1 bus. Subscribes `points` (sensor_msgs/PointCloud2), and
// for every cloud publishes, in its stamp and frame, `objects` (lasernet_ros/ObjectArray: boxes
// with their corners' Laplace scales and pose covariances), `markers` (visualization_msgs/
// MarkerArray for RViz) and `processing_time` (std_msgs/Float32, milliseconds). Parameters, private:
//   ~model (required)   the .lnw model file
//   ~threads            the network's threads (default 1)
//   ~precision          fp32, bf16 or int8 (default fp32)
//   ~score_threshold    the least score a published object has (default: the model's)
//   ~intensity_scale    what a float32 or float64 intensity is divided by (default: the model's,
//                       normally 1; 255 for drivers that publish 0-255 floats); integer fields
//                       are divided by their type's maximum
// A cloud that cannot be read (a field missing or of an unreadable type, point_step smaller than
// its fields, data shorter than height x row_step) is logged with the reason and skipped; NaN points
// are dropped (and, in an unorganized cloud, said in the log).
#include <ros/ros.h>
#include <sensor_msgs/PointCloud2.h>
#include <std_msgs/Float32.h>
#include <visualization_msgs/MarkerArray.h>

#include <chrono>
#include <exception>
#include <memory>
#include <string>
#include <vector>

#include "lasernet/detector/detector.h"
#include "lasernet/detector/point_fields.h"
#include "lasernet_ros/ObjectArray.h"
#include "ros_messages.h"

namespace {

class Node {
 public:
  Node(ros::NodeHandle& node, std::unique_ptr<lasernet::detector::Detector> detector, double intensity_scale)
      : detector_(std::move(detector)),
        intensity_scale_(intensity_scale),
        objects_(node.advertise<lasernet_ros::ObjectArray>("objects", 4)),
        markers_(node.advertise<visualization_msgs::MarkerArray>("markers", 4)),
        processing_time_(node.advertise<std_msgs::Float32>("processing_time", 4)),
        clouds_(node.subscribe("points", 2, &Node::on_cloud, this)) {}

 private:
  void on_cloud(const sensor_msgs::PointCloud2::ConstPtr& cloud) {
    const auto start = std::chrono::steady_clock::now();
    lasernet::detector::CloudPoints points;
    try {
      points = lasernet::ros_node::points_of(*cloud, intensity_scale_, storage_);
    } catch (const std::exception& e) {
      ROS_WARN("lasernet: skipped the cloud of %u.%09u (frame '%s'): %s", cloud->header.stamp.sec,
               cloud->header.stamp.nsec, cloud->header.frame_id.c_str(), e.what());
      return;
    }
    const lasernet::detector::Status status = detector_->detect(points.data, points.count);
    if (!status.ok) {
      ROS_WARN("lasernet: skipped the cloud of %u.%09u: %s", cloud->header.stamp.sec, cloud->header.stamp.nsec,
               status.message.c_str());
      return;
    }
    const float ms = std::chrono::duration<float, std::milli>(std::chrono::steady_clock::now() - start).count();
    objects_.publish(lasernet::ros_node::object_array(*detector_, cloud->header, ms));
    markers_.publish(lasernet::ros_node::markers(*detector_, cloud->header));
    std_msgs::Float32 time;
    time.data = ms;
    processing_time_.publish(time);
    // An organized cloud marks its missed returns NaN; an unorganized one should hold none, so
    // those the detector dropped are said (at most every 10 s).
    const std::size_t not_finite = detector_->stats().dropped_not_finite;
    if (cloud->height <= 1 && not_finite > 0)
      ROS_WARN_THROTTLE(10.0, "lasernet: the cloud of %u.%09u has %zu NaN or infinite points of %zu; they were dropped",
                        cloud->header.stamp.sec, cloud->header.stamp.nsec, not_finite, points.count);
    const lasernet::detector::StageTimes& t = detector_->times();
    // Every sweep's stage times at debug level, and at info level every 10 s, which a 10 Hz
    // stream would otherwise flood.
    ROS_DEBUG(
        "lasernet: %zu objects in %.2f ms (projection %.2f, network %.2f, decoding %.2f, clustering %.2f, nms %.2f)",
        detector_->detections().size(), ms, t.projection, t.network, t.decoding, t.clustering, t.nms);
    ROS_INFO_THROTTLE(10.0,
                      "lasernet: %zu objects in %.2f ms (projection %.2f, network %.2f, decoding %.2f, clustering "
                      "%.2f, nms %.2f)",
                      detector_->detections().size(), ms, t.projection, t.network, t.decoding, t.clustering, t.nms);
  }

  std::unique_ptr<lasernet::detector::Detector> detector_;
  double intensity_scale_;
  std::vector<lasernet::detector::Point> storage_;  // a converted cloud's points
  ros::Publisher objects_, markers_, processing_time_;
  ros::Subscriber clouds_;
};

}  // namespace

int main(int argc, char** argv) {
  ros::init(argc, argv, "lasernet");
  ros::NodeHandle node, parameters("~");
  std::string model, precision = "fp32";
  int threads = 1;
  double score_threshold = -1.0, intensity_scale = 0.0;
  if (!parameters.getParam("model", model)) {
    ROS_FATAL("lasernet: the ~model parameter (a .lnw file) is required");
    return 2;
  }
  parameters.param("threads", threads, 1);
  parameters.param<std::string>("precision", precision, "fp32");
  parameters.param("score_threshold", score_threshold, -1.0);
  parameters.param("intensity_scale", intensity_scale, 0.0);
  lasernet::detector::DetectorOptions options;
  options.threads = threads;
  try {
    options.precision = lasernet::engine::parse_precision(precision);
  } catch (const std::exception& e) {
    ROS_FATAL("lasernet: ~precision: %s", e.what());
    return 2;
  }
  options.min_detection_score = score_threshold;
  std::unique_ptr<lasernet::detector::Detector> detector;
  const lasernet::detector::Status opened = lasernet::detector::Detector::open(model, options, detector);
  if (!opened.ok) {
    ROS_FATAL("lasernet: %s", opened.message.c_str());
    return 1;
  }
  const double scale = intensity_scale > 0.0 ? intensity_scale : detector->config().projection.intensity_scale;
  ROS_INFO("lasernet: %s loaded (%s, %d thread(s)); listening on %s", model.c_str(), precision.c_str(), threads,
           node.resolveName("points").c_str());
  Node running(node, std::move(detector), scale);
  ros::spin();
  return 0;
}
