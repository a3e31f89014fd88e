# The objects of one sweep: the cloud's stamp and frame, and how long the detector took.
std_msgs/Header header
Object[] objects
float32 processing_ms  # the cloud's conversion and the detector, wall clock
