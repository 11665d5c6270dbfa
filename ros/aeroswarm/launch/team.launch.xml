<!-- A team of drones in its own namespace, started by a stock `ros2 launch`:
       ros2 launch aeroswarm team.launch.xml
     The simulator plays three drones; the controller takes formation commands on
     /team_a/cmd (remapped from formation_command) and sends cmd_vel at 20 Hz (a parameter).
     scripts/ros2-test.sh starts these nodes with the command lines launch_ros builds. -->
<launch>
  <node pkg="aeroswarm" exec="aeroswarm_node" name="vehicles" namespace="team_a"
        args="ros2 sim --drones 3"/>
  <node pkg="aeroswarm" exec="aeroswarm_node" name="team_control" namespace="team_a"
        args="ros2 control --drones 3 --run-for 120">
    <param name="rate" value="20.0"/>
    <param name="use_sim_time" value="true"/>
    <remap from="formation_command" to="cmd"/>
  </node>
</launch>
