# trackmpc ROS 2 node: an example parameter file (the standard ROS 2 layout).
#
#   trackmpc ros-node --params params.yaml
#
# A vehicle with an RTK receiver (sensor_msgs/NavSatFix), an IMU or INS that also gives the
# dual-antenna heading (sensor_msgs/Imu), sprocket encoders (sensor_msgs/JointState) and a
# planner that publishes the path to follow (nav_msgs/Path).  Every parameter, its description
# and range: docs/ros.md, or `ros2 param describe /trackmpc_node <name>`.  ROS parameters are
# typed: write floats with a decimal point.  "" switches an optional topic off.

/**:                                # both nodes (trackmpc ros-node and trackmpc ros-sim)
  ros__parameters:
    topics:
      odometry: /odometry/filtered  # nav_msgs/Odometry (pose_source: odometry)
      fix: /gnss/fix                # sensor_msgs/NavSatFix (pose_source: navsatfix)
      heading: /gnss/heading        # std_msgs/Float64, ENU yaw in rad (heading_source: topic)
      imu: /imu/data                # sensor_msgs/Imu: roll, pitch (and yaw: heading_source imu)
      joint_states: /joint_states   # sensor_msgs/JointState: track speeds ("" = no encoders)
      left_joint: left_track
      right_joint: right_track
      encoder_velocity_scale: 1.0   # m/s per JointState velocity unit (0.11 for rad/s)
      command_type: array           # array: Float64MultiArray on `command`; per_track: Float64
      command: /trackmpc/cmd        #   [v_sl, v_sr] in m/s
      left_command: /trackmpc/cmd/left
      right_command: /trackmpc/cmd/right
      twist: /cmd_vel               # geometry_msgs/TwistStamped for a differential base ("" = off)
      speed_limit: /trackmpc/speed_limit   # std_msgs/Float64 in: runtime speed limit (m/s, <= 0 lifts)
      predicted_path: /trackmpc/predicted_path
      reference_path: /trackmpc/reference_path
      diagnostics: /diagnostics
      map_frame: map                # REP 105
      base_frame: base_link
      datum_latitude_deg: 30.0      # local ENU origin (WGS-84): a point of your field
      datum_longitude_deg: 120.0
      datum_altitude_m: 10.0

trackmpc_node:
  ros__parameters:
    scenario: ""                    # "" = Table 1 vehicle, Table 2 limits; or a scenario file
    controller: improved            # any name of `trackmpc controllers`, or module:Class
    controller_params: "{deadline_s: 0.08}"
    reference_topic: /trackmpc/plan # nav_msgs/Path (stamped poses are followed in time)
    reference_speed_mps: 0.4        # for a Path without stamps
    speed_limit_mps: 0.0            # runtime limit on the track speeds from the start (0 = none)
    reference_transient_local: true # also receive a path latched before the node started
    reference_file: ""              # or a CSV of x, y[, z] waypoints in the map frame
    slip_prior: ""                  # a prior from `trackmpc identify LOG --out prior.yaml`
    pose_source: navsatfix          # or odometry (a localisation stack)
    heading_source: imu             # or topic
    attitude_source: imu
    rtk_fixed_max_sigma_m: 0.05     # GBAS fix with accuracy up to this: RTK fixed, else float
    input_timeout_s: 0.3            # older inputs are missing: the controller dead-reckons
    watchdog_timeout_s: 1.5         # missing longer: the node commands a controlled stop
    diagnostics_period_s: 0.5
    autostart: true                 # configure + activate at start
    mcap: ""                        # e.g. field-run.mcap: every control step, for Foxglove
