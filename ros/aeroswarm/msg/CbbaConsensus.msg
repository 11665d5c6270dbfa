# aeroswarm/msg/CbbaConsensus (/swarm/cbba): one robot's view of the task auction, as the
# consensus phase of CBBA (Choi, Brunet and How, 2009) sends it to its neighbours.
# header.stamp is the send time: CBBA's timestamp of direct contact.
std_msgs/Header header
# The sender's index.
int32 robot
# Where the sender is (m, map frame, ENU): receivers beyond radio range ignore the message.
geometry_msgs/Point position
# Per task, in task_id order: the winning bid and the winner as the sender believes (-1: nobody).
float64[] winning_bids
int32[] winners
# Per robot: the time of the sender's latest information from it.
builtin_interfaces/Time[] timestamps
