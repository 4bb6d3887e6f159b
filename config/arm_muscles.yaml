# One muscle node per section (standard ROS 2 params file).
#   muscle-ros launch config/arm_muscles.yaml            # one process per muscle
#   ros2 launch muscle_ros muscles.launch.py             # the same plan, full ROS 2 install
#   muscle-ros node --ros-args -r __node:=biceps -r __ns:=/arm --params-file config/arm_muscles.yaml
# /** holds what every muscle shares; a section key is [/namespace/]node_name.
# With topic_scope: private the topics live under the node name, e.g.
# /arm/biceps/activation, /arm/biceps/contractile_force.
/**:
  ros__parameters:
    rate_hz: 1000.0
    topic_scope: private
    max_internal_force: 20.0
    stale_timeout_s: 0.1
/arm/biceps:
  ros__parameters:
    form: M1_I_A1
    solver: des
    drive: force
/arm/triceps:
  ros__parameters:
    form: M3_I_B2
    solver: des
    drive: force
    max_internal_force: 30.0
/arm/brachialis:
  ros__parameters:
    form: M2_II_A1
    solver: ide
    drive: displacement
/arm/deltoid:
  ros__parameters:
    form: M1_II_C3
    solver: ide
    drive: force
