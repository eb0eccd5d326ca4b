# A TurtleBot-like robot under distarch: its ROS 2 topics as the device set `ros2`, two
# user goals (visit two places, the paper's experiment A), a person's joystick and Nav2,
# all competing for the motor under the paper's rule. See docs/ros2.md.
#
#   pip install "distarch[ros2]"
#   distarch check deploy/ros2/turtlebot.yaml
#   ROS_DOMAIN_ID=30 distarch run deploy/ros2/turtlebot.yaml     # on the robot's network
name: turtlebot
cycle:
  mode: realtime           # a real robot's time does not wait for anyone
  period: 0.1              # 10 Hz: every cycle reads the newest odom/scan, runs the auctions
  deadline: 0.5            # each phase waits at most half a period for its hosts
  max_missed: 3            # a host silent for 3 cycles in a row is declared gone
  command_max_age: 0.3     # watchdog: no command applied for 0.3 s -> zero Twist
  startup_timeout: 60      # hosts have a minute to find each other
  max_cycles: 6000         # 10 minutes at most
  until: goals_met
hosts:
  - name: robot            # on the robot: its devices, the motor's auction, the clock
    devices:
      type: ros2
      params:
        node_name: distarch
        namespace: ""                  # e.g. /tb3_0 for a namespaced robot
        odom: {topic: odom, qos: {reliability: best_effort, depth: 5}}
        scan: {topic: scan, qos: {reliability: best_effort, depth: 5}}
        laser_fov_deg: 180             # the 360 deg scan cut to the paper's 180 deg ahead
        cmd_vel: {topic: cmd_vel, qos: {reliability: reliable, depth: 10}}
        stamped: false                 # true for TwistStamped (Jazzy's diff_drive_controller)
        odom_frame: odom
        base_frame: base_footprint
        inputs:
          joy: {topic: cmd_vel_joy}    # teleop_twist_joy remapped here (not to cmd_vel)
          nav2: {topic: cmd_vel_nav}   # Nav2's controller_server remapped here
        status: {topic: distarch/status}
        reading_max_age: 0.5           # odometry older than this: no reading, the motor stops
        ready_timeout: 30
        max_speed: 0.22                # TurtleBot3 Burger's limits
        max_turn_rate: 2.84
    mutexes: [motor]
  - name: nav              # anywhere on the network (the robot or a laptop)
    goals:
      - name: visit_blue
        factory: {type: visit_target, params: {target: blue, x: 1.5, y: 1.0, speed: 0.2,
                                                wander_speed: 0.15}}
      - name: visit_red
        factory: {type: visit_target, params: {target: red, x: 3.0, y: -1.0, speed: 0.2,
                                               wander_speed: 0.15}}
      # The person's joystick: while it speaks (a message in the last 0.5 s) it bids a
      # fixed level of 0.95, above what a go-to reaches far from its target: the person
      # wins while they steer, and the goals take over again when they let go.
      - name: teleop
        factory: {type: ros2_velocity, params: {input: joy, timeout: 0.5, level: 0.95}}
      # Nav2's controller (remapped to cmd_vel_nav): it bids as a behavior 1 m from its
      # goal would, by the paper's equation against the go-tos' distances (the status
      # topic and `distarch why` show every level).
      - name: nav2
        factory: {type: ros2_velocity,
                  params: {input: nav2, timeout: 0.5,
                           distances: {distance_m: 1.0, time_to_start_s: 0.0}}}
