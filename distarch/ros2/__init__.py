"""distarch on a ROS 2 robot: the device set ``ros2`` and ROS 2 command sources.

Install with ``pip install "distarch[ros2]"`` (rclpy and the message packages as
wheels, with Fast DDS; any RMW that rclpy finds works, rmw_zenoh included: set
``RMW_IMPLEMENTATION`` as on the robot). Registered by entry point, as the simulator is:

* device set ``ros2`` (:class:`distarch.ros2.devices.Ros2`): readings from
  ``nav_msgs/msg/Odometry`` (``position2d``) and ``sensor_msgs/msg/LaserScan``
  (``laser``), velocity topics of other command sources (a joystick, Nav2) as readings
  of their own, commands to ``geometry_msgs/msg/Twist`` or ``TwistStamped`` (motor) and
  ``std_msgs/msg/Float64MultiArray`` (camera pan, gripper), each cycle's owners and
  margins as JSON on a ``std_msgs/msg/String`` status topic;
* goal factory ``ros2_velocity`` (:func:`distarch.ros2.behaviors.velocity_input`): a
  velocity topic entered into the motor's auction with the activation inputs the
  deployment gives it, stale after a timeout.

Nothing here imports rclpy until a device set is built (:mod:`distarch.ros2._node`
alone imports it), so a file naming ``ros2`` can be checked on a machine without ROS,
and the core and the default install never see it. See ``docs/ros2.md``.
"""
