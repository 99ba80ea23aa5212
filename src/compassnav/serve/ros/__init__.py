"""The ROS 2 side of serving: :mod:`.bridge` (the relay's robot as a ROS 2 node) and
:mod:`.sim_robot` (a simulated ROS 2 robot on the embedded simulator). The only modules
of compassnav that import rclpy (extra ``[ros]``)."""
