# One object lasernet-cpu found in a sweep, in the cloud's frame (docs/uncertainty.md says what the
# distributions mean).
string label          # the model's class name (vehicle, bike, pedestrian for the shipped model)
int32 class_index     # its index in the model's classes
float32 score         # the fused pixels' mean class probability
# The box's centre (z 0, the sensor's height: a bird's-eye view states no height) and heading as
# the yaw of the orientation; the 6 x 6 covariance of (x, y, z, roll, pitch, yaw), row-major, with
# z, roll and pitch unknown (variance 1e6 and no correlation).
geometry_msgs/PoseWithCovariance pose
float32 length
float32 width
# The corners' means (z 0): front-left, front-right, rear-right, rear-left.
geometry_msgs/Point32[4] corners
# Corner c's Laplace scales along (2c) and across (2c + 1) the heading, metres.
float32[8] corner_scales
# Row-major 5 x 5 covariance of (x, y, heading, length, width), metres and radians squared.
float32[25] box_covariance
int32 pixels          # range-image pixels fused into it
