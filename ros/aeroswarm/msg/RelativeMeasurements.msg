# aeroswarm/msg/RelativeMeasurements (/robot_i/relative): everything robot i measured of its
# neighbours at one instant. Sent every step, empty when it saw nobody, so that a filter knows
# the step is complete. header.frame_id is the observer's frame (robot_i/base_link).
std_msgs/Header header
aeroswarm/RelativeMeasurement[] measurements
