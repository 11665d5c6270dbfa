# aeroswarm/msg/RelativeMeasurement: one robot's measurement of another (inside an
# aeroswarm/msg/RelativeMeasurements on /robot_i/relative).
# RANGE_BEARING: z = [range (m), bearing (rad, counter-clockwise from the observer's forward
# axis, REP 103 base_link)]; RELATIVE_POSITION: z = [forward, left] (m), the target's position
# in the observer's frame.
uint8 RANGE_BEARING=0
uint8 RELATIVE_POSITION=1
uint8 kind
# The robot seen: its index (/robot_<target>).
int32 target
float64[2] z
# Noise covariance of z, row-major 2x2.
float64[4] covariance
