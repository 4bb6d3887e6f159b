# The closed-loop elbow demo (muscle-ros demo --closed-loop): a 1-DOF elbow plant
# (muscle_ros.model.plant.ElbowPlant) driven by an antagonist biceps/triceps pair of
# joint-space muscle nodes.  Angles in rad from the horizontal forearm (flexion positive).
plant: {inertia: 0.005, mass: 0.15, com_length: 0.1, damping: 0.02, gravity: 9.81, substeps: 4}
initial_angle: 0.0
rate_hz: 1000.0                  # plant and muscle nodes
controller_rate_hz: 100.0
# the plant waits when the muscles' joint torque is older than this (a loaded machine):
# a delay of ~20-30 ms makes this loop unstable (offline: the plant with the torque delayed)
torque_max_age_ms: 10.0
muscles:
  # joint_ref: both muscles are stretched at q = 0 (x_0 = r*(q - joint_ref) < 0), so both pull
  biceps:  {form: M1_I_A1, moment_arm: 0.04,  joint_ref: 0.5}
  triceps: {form: M1_I_A1, moment_arm: -0.04, joint_ref: -0.5}
controller:
  cocontraction: 0.3             # a of both muscles at zero error
  kp: 4.0                        # activation per rad of angle error
  ki: 8.0                        # activation per rad·s of integrated error
  kd: 0.2                        # activation per rad/s
  # target angle [rad] from t [s] on
  targets: [[0.0, 0.0], [1.0, 0.06], [3.0, -0.06], [5.0, 0.02]]
duration_s: 6.0
