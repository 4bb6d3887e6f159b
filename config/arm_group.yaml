# One group node hosting several muscles in one process (issue 7), ROS 2 nested parameters:
#   muscle-ros group --ros-args -r __ns:=/arm -r __node:=muscles --params-file config/arm_group.yaml
#   ros2 run muscle_ros muscle_group --ros-args -r __ns:=/arm -r __node:=muscles --params-file ...
# Topics (relative, here under /arm): muscles/state, muscles/origin_force, muscles/surface_points,
# muscles/applied_input out; muscles/external_force, muscles/activation,
# muscles/insertion_displacement in (std_msgs/msg/Float64MultiArray, one entry per muscle in the
# order of `muscles`).  Group-level keys are the single node's loop settings; a key under a muscle
# (form, solver, drive, max_internal_force, force_limit, displacement_limit, stale_timeout_s)
# overrides the group value for that muscle.
/arm/muscles:
  ros__parameters:
    rate_hz: 1000.0
    muscles: [biceps, triceps, brachialis, deltoid]
    solver: des                  # default for every muscle
    drive: force
    max_internal_force: 20.0
    stale_timeout_s: 0.1
    per_muscle_topics: false     # true: also /arm/<muscle>/<single-node topic> for each muscle
    biceps:     {form: M1_I_A1}
    triceps:    {form: M3_I_B2, max_internal_force: 30.0}
    brachialis: {form: M2_II_A1, solver: ide, drive: displacement}
    deltoid:    {form: M1_II_C3, solver: ide}
