#ifndef LASERNET_H
#define LASERNET_H

/* The C interface of lasernet-cpu: a LaserNet detector behind an opaque handle.
 *
 * Errors: every call returns a lasernet_status; the message of the last failed call on a handle
 * is lasernet_last_error(handle), and of a failed create, lasernet_last_create_error() (per
 * thread). No C++ exception ever crosses this interface.
 *
 * Threads: a detector is not thread-safe; use one per thread (they share nothing). Calls on
 * different detectors may run concurrently. The network's OpenMP thread count is an option.
 *
 * Memory: everything a detector needs is allocated by create; lasernet_detect allocates nothing.
 * lasernet_detections() returns library-owned results valid until the next lasernet_detect or
 * lasernet_detector_destroy on that handle; lasernet_copy_detections copies into caller memory. */

#include <stddef.h>
#include <stdint.h>

#include "lasernet/version.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef enum lasernet_status {
  LASERNET_OK = 0,
  LASERNET_ERROR_INVALID_ARGUMENT = 1, /* a null pointer, a bad stride or offset, threads < 1 */
  LASERNET_ERROR_FORMAT = 2,           /* the weight file or configuration is unreadable or corrupt */
  LASERNET_ERROR_TOO_MANY_POINTS = 3,  /* the sweep exceeds the detector's max_points */
  LASERNET_ERROR_OUT_OF_MEMORY = 4,
  LASERNET_ERROR_INTERNAL = 5
} lasernet_status;

typedef struct lasernet_detector lasernet_detector;

/* What the network computes in. BF16 (bf16 activations and weights, fp32 accumulation) about
 * halves its latency on a CPU with AVX512-BF16 (AArch64: FEAT_BF16); INT8 (since 0.4: u8 activations, s8 weights, s32
 * accumulation, with the activation scales that lasernet-quantize records in the model file)
 * takes about a quarter of FP32's time on a CPU with AVX512-VNNI (AArch64: FEAT_DotProd). create refuses either where
 * it cannot run (the CPU lacks the feature, or an INT8 model file has no scales), with LASERNET_ERROR_INVALID_ARGUMENT
 * and a message naming the reason, so a caller may retry FP32. */
typedef enum lasernet_precision {
  LASERNET_PRECISION_FP32 = 0,
  LASERNET_PRECISION_BF16 = 1,
  LASERNET_PRECISION_INT8 = 2
} lasernet_precision;

/* Fill it with lasernet_default_options, then change what you need.
 *
 * Growth: fields are only ever appended, and struct_size says how many the caller knows of. A
 * struct_size of 0 (what an initialiser written for 0.2, which had only threads and max_points,
 * leaves there) reads the struct as 0.2's: precision FP32. So source written for 0.2 compiles and
 * behaves as before; an object file compiled against 0.2's header must be recompiled, since the
 * struct it passes is smaller than this one. */
typedef struct lasernet_options {
  int threads;       /* OpenMP threads for the network, >= 1 (default 1) */
  size_t max_points; /* largest sweep accepted, 1 to 268435456; the point buffer (16 bytes a point)
                        is allocated for it at create (default 1000000) */
  /* Since 0.3. */
  size_t struct_size; /* sizeof(lasernet_options), set by lasernet_default_options */
  int32_t precision;  /* a lasernet_precision value, default LASERNET_PRECISION_FP32; an int32_t, not
                         the enum, so its size is fixed and any value a caller stores is refused
                         by name rather than undefined */
} lasernet_options;

/* A caller-owned point array: `count` records `stride` bytes apart, each holding float32 x, y, z and
 * intensity at the given byte offsets. A ROS sensor_msgs/PointCloud2 buffer is passed as it is
 * (point_step as stride, the fields' offsets).
 *
 * The caller guarantees that `count * stride` bytes from `data` are readable: the struct carries no
 * buffer length, so that cannot be checked. What is checked, with no computation allowed to
 * overflow: data is not null when count > 0, every offset leaves room for a float inside one
 * record (offset + 4 <= stride), and count * stride neither overflows nor runs past the end of the
 * address space. Violations return LASERNET_ERROR_INVALID_ARGUMENT naming the field; nothing is read. */
typedef struct lasernet_point_cloud {
  const void* data;
  size_t count;
  size_t stride;
  size_t x_offset, y_offset, z_offset, intensity_offset;
} lasernet_point_cloud;

typedef struct lasernet_detection {
  int32_t class_index; /* into lasernet_class_name() */
  float score;
  float center_x, center_y, heading, length, width; /* sensor frame, metres and radians */
  float corners[8];                                 /* x0 y0 .. x3 y3: front-left, front-right, rear-right, rear-left */
  float corner_scales[8]; /* corner c's Laplace scales along (2c) and across (2c + 1) its heading */
  int32_t pixels;         /* range-image pixels fused into it */
  /* Since 0.5: row-major 5 x 5 covariance of (center_x, center_y, heading, length, width), metres
   * and radians squared, as the corner distributions imply (docs/uncertainty.md). The struct grew:
   * code built against 0.4's header must be rebuilt before it indexes lasernet_detections(). */
  float covariance[25];
  /* Since 0.6 (the struct grew again: rebuild code built against 0.5's header): the probability
   * that the heading points to the object's front and not its back, and the id of the track the
   * detection belongs to, both set by lasernet_orient_by_motion (0.5 and -1 until it runs). */
  float direction_probability;
  int64_t track;
} lasernet_detection;

typedef struct lasernet_stage_times {
  double projection_ms, network_ms, decoding_ms, clustering_ms, nms_ms;
} lasernet_stage_times;

/* LASERNET_VERSION_NUMBER of the library actually linked, and its version string. */
int lasernet_version(void);
const char* lasernet_version_string(void);

void lasernet_default_options(lasernet_options* options);
lasernet_status lasernet_detector_create(const char* weight_file_path, const lasernet_options* options,
                                         lasernet_detector** out);
/* The weight file's bytes are copied; the buffer may be freed after the call. */
lasernet_status lasernet_detector_create_from_memory(const void* weight_file, size_t size,
                                                     const lasernet_options* options, lasernet_detector** out);
void lasernet_detector_destroy(lasernet_detector* detector); /* null is allowed */
const char* lasernet_last_create_error(void);
const char* lasernet_last_error(const lasernet_detector* detector);

lasernet_status lasernet_detect(lasernet_detector* detector, const lasernet_point_cloud* points);
const lasernet_detection* lasernet_detections(const lasernet_detector* detector, size_t* count);
/* Copies up to `capacity` detections; *count receives how many there are in all. */
lasernet_status lasernet_copy_detections(const lasernet_detector* detector, lasernet_detection* out, size_t capacity,
                                         size_t* count);
/* Since 0.5: the detection's pose covariance in the layout of ROS's geometry_msgs/PoseWithCovariance,
 * 36 doubles row-major over (x, y, z, roll, pitch, yaw); z, roll and pitch, which a bird's-eye-view
 * box does not estimate, get variance 1e6 and no correlation. LASERNET_ERROR_INVALID_ARGUMENT for a
 * null argument. */
lasernet_status lasernet_pose_covariance(const lasernet_detection* detection, double* out);
/* Since 0.6: which way each box faces, from how it moves across sweeps. A box regressed from one
 * sweep is right only up to a half turn (a quarter turn for pedestrians); a motion tracker in a fixed
 * frame (the sensor's pose from odometry) follows the detections from sweep to sweep and, once a
 * track's motion is significant under the boxes' covariances, turns its boxes to face along it
 * (docs/uncertainty.md, "Direction"). One per sequence of sweeps; not thread-safe, like a detector.
 * create takes the detector only for its class names (pedestrians get quarter turns); the detector
 * may be destroyed first. */
typedef struct lasernet_motion_direction lasernet_motion_direction;
lasernet_status lasernet_motion_direction_create(const lasernet_detector* detector, lasernet_motion_direction** out);
void lasernet_motion_direction_destroy(lasernet_motion_direction* motion); /* null is allowed */
/* Orients the detector's detections of its last lasernet_detect in place (lasernet_detections sees
 * them turned, with direction_probability and track set), given the sensor's pose in a fixed frame
 * at that sweep (metres, radians: x, y, yaw) and the sweep's time in seconds, increasing from call
 * to call (a time before the last starts the tracks over). Once per lasernet_detect: a second call
 * for the same sweep is LASERNET_ERROR_INVALID_ARGUMENT, as are non-finite values. *turned (may be
 * null) receives how many boxes were turned. Errors are lasernet_last_error(detector)'s. Allocates
 * only while a sweep holds more detections or tracks than any before. */
lasernet_status lasernet_orient_by_motion(lasernet_motion_direction* motion, lasernet_detector* detector,
                                          double sensor_x, double sensor_y, double sensor_yaw, double time_seconds,
                                          size_t* turned);
size_t lasernet_class_count(const lasernet_detector* detector);
const char* lasernet_class_name(const lasernet_detector* detector, int32_t class_index); /* null if out of range */
lasernet_status lasernet_stage_times_of(const lasernet_detector* detector, lasernet_stage_times* times);

#ifdef __cplusplus
}
#endif

#endif
