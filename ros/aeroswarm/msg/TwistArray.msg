# Every drone's velocity command in one message (aeroswarm's swarm-topic mode, /swarm/cmd_vel).
# twists[i] is drone i's; the header's stamp is that of the /swarm/poses message it answers.
std_msgs/Header header
geometry_msgs/Twist[] twists
