# aeroswarm/msg/SwarmTask: one task offered to, or won by, a robot of the swarm (/swarm/task).
# Positions are in the map frame (ENU, metres; REP 103).
std_msgs/Header header
uint32 task_id
geometry_msgs/Point position
float64 reward
# The winning robot's index, or -1 while the task is open.
int32 winner
# The winning bid (CBBA's marginal score), 0 while open.
float64 bid
# The round of the consensus this message reflects.
uint32 round
