# The muscle node's topic contract (SPEC §6) as data.  The node builds its
# publishers and subscriptions from this file; tests/ros/test_contract.py checks
# that SPEC §6, this file and a running node agree.
#
# Topic names are relative (SPEC §6): node biceps in namespace /arm uses
# /arm/contractile_force.  With the node parameter topic_scope:=private they
# resolve under the node name instead (~/name: /arm/biceps/contractile_force),
# so several muscles can share one namespace; the launcher refuses a plan whose
# muscles' topics would collide.  /diagnostics is always absolute.  Units are SI (REP-103).  Signs: displacements x_j are
# positive towards the origin; P_zew > 0 pulls the insertion away from the
# origin (lengthens the muscle); P_kurcz is the force the insertion receives,
# so a tensed muscle has P_kurcz < 0 (P_kurcz = -P_zew in force drive).
#
# QoS: inputs are BEST_EFFORT readers, so both reliable and best-effort
# publishers match them (a reliable reader would refuse best-effort
# controllers); outputs are RELIABLE writers, so both kinds of subscribers
# match them.  KEEP_LAST with the given depth, VOLATILE durability.
version: 1
qos:
  input:  {reliability: best_effort, history: keep_last, depth: 10, durability: volatile}
  output: {reliability: reliable, history: keep_last, depth: 10, durability: volatile}
topics:
  - name: external_force
    direction: in
    type: std_msgs/msg/Float64
    qos: input
    fields:
      data: {meaning: "external force P_zew at the insertion (used in force drive, ignored in displacement drive)", unit: N}
  - name: activation
    direction: in
    type: std_msgs/msg/Float64
    qos: input
    fields:
      data: {meaning: "activation a; values outside [0, 1] are clamped", unit: "1", range: [0.0, 1.0]}
  - name: insertion_displacement
    direction: in
    type: std_msgs/msg/Float64
    qos: input
    fields:
      data: {meaning: "imposed insertion displacement x_0 (displacement drive, ignored in force drive); applied at its receive time (de-jittered) + input_delay, linearly interpolated between samples; with input_delay 0 at the end of the next step", unit: m}
  - name: insertion_displacement_stamped
    direction: in
    type: geometry_msgs/msg/PointStamped
    qos: input
    fields:
      header.stamp: {meaning: "the time the command is for (ROS clock); applied at stamp + input_delay, linearly interpolated between samples (hold_insertion_displacement); an unset (zero) stamp means the receive time", unit: s}
      point.x: {meaning: "imposed insertion displacement x_0 (displacement drive); the same input as insertion_displacement", unit: m}
  - name: excitation
    direction: in
    type: std_msgs/msg/Float64
    qos: input
    fields:
      data: {meaning: "excitation u driving the activation dynamics (activation_dynamics first_order; rejected and counted with none, as activation is with first_order); values outside [0, 1] are clamped; timed as every input (receive time, de-jittered, + input_delay, hold_excitation)", unit: "1", range: [0.0, 1.0]}
  - name: emg
    direction: in
    type: std_msgs/msg/Float64MultiArray
    qos: input
    fields:
      data: {meaning: "one block of raw EMG samples of the muscle's channel at emg_rate_hz, the last sample at the message's time (receive time, de-jittered); high-pass emg_highpass_hz, full-wave rectified, low-pass emg_lowpass_hz envelope / emg_max, clipped to [0, 1] = the excitation, applied emg_delay_s (+ input_delay) after each sample (excitation_source emg with activation_dynamics first_order; refused and counted otherwise); a lost block (sequence gap) or a NaN/Inf sample restarts the filters from rest, counted", unit: "the amplifier's (emg_max's)"}
  - name: /joint_states
    direction: in
    type: sensor_msgs/msg/JointState
    qos: input
    when: joint_space
    fields:
      header.stamp: {meaning: "the time of the angles (ROS clock); applied at stamp + input_delay, interpolated as hold_insertion_displacement; zero = the receive time", unit: s}
      name: {meaning: "joint names; the node uses the entry named by its parameter joint (missing: rejected, counted)"}
      position: {meaning: "joint angle q; x_0 = integral of the moment arm r from joint_ref to q (OpenSim convention r = -dL/dq)", unit: rad}
  - name: contractile_force
    direction: out
    type: geometry_msgs/msg/WrenchStamped
    qos: output
    fields:
      header.stamp: {meaning: "the tick's time (ROS clock)", unit: s}
      wrench.force.x: {meaning: "P_kurcz, the contractile force at the insertion (-P_zew in force drive)", unit: N}
  - name: origin_force
    direction: out
    type: geometry_msgs/msg/WrenchStamped
    qos: output
    fields:
      header.stamp: {meaning: "the tick's time (ROS clock)", unit: s}
      wrench.force.x: {meaning: "F_origin = K_{n-1} x_{n-1} + L_{n-1} v_{n-1}, the force on the fixed origin", unit: N}
  - name: surface_points
    direction: out
    type: sensor_msgs/msg/JointState
    qos: output
    fields:
      header.stamp: {meaning: "the tick's time (ROS clock)", unit: s}
      name: {meaning: "x0 .. x{n-1}, point 0 = insertion"}
      position: {meaning: "displacement x_j of point j", unit: m}
      velocity: {meaning: "velocity of point j", unit: m/s}
      effort: {meaning: "force transmitted by element j, K_j(x_j - x_{j+1}) + L_j(v_j - v_{j+1}) - P_j", unit: N}
  - name: lengths
    direction: out
    type: sensor_msgs/msg/JointState
    qos: output
    when: geometry
    fields:
      header.stamp: {meaning: "the tick's time (ROS clock)", unit: s}
      name: {meaning: "musculotendon, belly, tendon (tendon = both tendon ends together); only for a chain with geometry metadata (every preset form; a custom chain without metadata has no lengths topic)"}
      position: {meaning: "length of the part: musculotendon L_mt - x_0, belly L_b + x_{n-1} - x_1 (elements 1..n-2), tendon L_t + x_1 - x_0 - x_{n-1} (elements 0 and n-1); rest lengths from the chain's geometry (the study's: L_mt 0.328 m, L_b 0.211986 m)", unit: m}
      velocity: {meaning: "lengthening speed of the part (> 0 = lengthening)", unit: m/s}
      effort: {meaning: "force the part carries, < 0 = tension as every force of this contract: musculotendon P_kurcz (the insertion force), belly the mean element force of elements 1..n-2, tendon the mean of elements 0 and n-1; all equal P_kurcz in a static state", unit: N}
  - name: applied_input
    direction: out
    type: sensor_msgs/msg/JointState
    qos: output
    joint_names: [external_force, activation, insertion_displacement, drive, step, excitation]
    fields:
      header.stamp: {meaning: "the tick's time (ROS clock)", unit: s}
      name: {meaning: "external_force, activation, insertion_displacement, drive, step, excitation"}
      position: {meaning: "the values the step used: P_zew [N], a (clamped; with activation_dynamics first_order the activation the dynamics gave) [1], x_0 command [m], drive (0 = force, 1 = displacement), model step index since start or the last reset (1 = first step from rest), the excitation u the dynamics used [1] (0 with activation_dynamics none; bags from before it have the first five only)"}
  - name: joint_torques
    direction: out
    type: sensor_msgs/msg/JointState
    qos: output
    when: joint_space
    fields:
      header.stamp: {meaning: "the tick's time (ROS clock)", unit: s}
      name: {meaning: "the joints of the node's muscles"}
      position: {meaning: "the joint angle q the tick used", unit: rad}
      effort: {meaning: "joint torque: sum over the node's muscles on the joint of r(q) * F_t, F_t = -P_kurcz (for a single muscle: its moment)", unit: N*m}
  - name: /diagnostics
    direction: out
    type: diagnostic_msgs/msg/DiagnosticArray
    qos: output
    rate_hz: 1.0
    fields:
      status: {meaning: "one DiagnosticStatus per muscle node: name '<node fqn>: muscle', hardware_id = form; keys rate_hz_achieved, period_jitter_p99_ms, step_time_p99_us, overruns, skipped_ticks, rejected_inputs, clamped_inputs, stale_inputs, <input>.skewed, clock, solver, form, drive, record, activation_dynamics, <input>.rejected (also the input the activation dynamics mode refuses), emg.blocks, emg.samples, emg.lost_blocks, emg.bad_samples, emg.rejected_blocks, emg.refused_blocks, emg.wrong_length; and events as statuses '<node fqn>: event' (hardware_id and key kind = reset | parameters | clock_jump_back; keys request_time_ns, apply_time_ns and the event's own: the changed parameters; from_ns, to_ns, jump_s for a /clock jump)"}
services:
  - name: ~/reset
    type: std_srvs/srv/Trigger
    meaning: "return the muscle to rest (zero state, model time 0); inputs are kept"
# The group node (issue 7: many muscles in one process, `muscle-ros group`).  Same QoS
# profiles; names relative to the group node's namespace (or its name with topic_scope:
# private).  Array inputs follow ros2_control's forward_command_controller: `data` in the
# configured order of the `muscles` parameter, `layout` ignored, a message whose length is
# not the muscle count is dropped whole.  The role of each topic is its last name segment.
# With per_muscle_topics: true the node also serves the single-muscle topics above under
# `<muscle>/` (outputs and inputs; applied_input/surface_points exactly as a single node).
group:
  topics:
    - name: muscles/external_force
      direction: in
      type: std_msgs/msg/Float64MultiArray
      qos: input
      fields:
        data: {meaning: "P_zew per muscle in the order of 'muscles' (force drive; ignored in displacement drive); length must equal the muscle count", unit: N}
    - name: muscles/activation
      direction: in
      type: std_msgs/msg/Float64MultiArray
      qos: input
      fields:
        data: {meaning: "activation a per muscle; entries outside [0, 1] are clamped", unit: "1", range: [0.0, 1.0]}
    - name: muscles/insertion_displacement
      direction: in
      type: std_msgs/msg/Float64MultiArray
      qos: input
      fields:
        data: {meaning: "imposed x_0 per muscle at the end of the next step (displacement drive; ignored in force drive and for joint-space muscles)", unit: m}
    - name: muscles/excitation
      direction: in
      type: std_msgs/msg/Float64MultiArray
      qos: input
      fields:
        data: {meaning: "excitation u per muscle (muscles with activation_dynamics first_order; an entry for a muscle with none is rejected and counted); entries outside [0, 1] are clamped", unit: "1", range: [0.0, 1.0]}
    - name: muscles/emg
      direction: in
      type: std_msgs/msg/Float64MultiArray
      qos: input
      fields:
        data: {meaning: "one block of raw EMG per muscle, muscle-major in the order of 'muscles': data[i*B + j] = muscle i, sample j (B = len(data)/m samples at emg_rate_hz, the last at the message's time; layout not needed); per muscle as emg of a single node (its emg_max); a muscle that does not take EMG ignores its channel (counted)", unit: "the amplifier's (emg_max's)"}
    - name: /joint_states
      direction: in
      type: sensor_msgs/msg/JointState
      qos: input
      when: joint_space
      fields:
        header.stamp: {meaning: "the time of the angles (ROS clock); applied at stamp + input_delay, interpolated as hold_insertion_displacement (one jitter buffer per joint); zero = from the next tick", unit: s}
        name: {meaning: "joint names; each joint-space muscle uses the entry named by <muscle>.joint (missing: rejected for that joint, counted per muscle, last good angle held)"}
        position: {meaning: "joint angle q; x_0 = integral of <muscle>.moment_arm from <muscle>.joint_ref to q (OpenSim convention r = -dL/dq)", unit: rad}
    - name: muscles/state
      direction: out
      type: sensor_msgs/msg/JointState
      qos: output
      fields:
        header.stamp: {meaning: "the tick's time (ROS clock)", unit: s}
        name: {meaning: "the muscle names in configured order"}
        position: {meaning: "x_0, insertion displacement", unit: m}
        velocity: {meaning: "insertion velocity", unit: m/s}
        effort: {meaning: "P_kurcz, contractile force at the insertion", unit: N}
    - name: muscles/origin_force
      direction: out
      type: sensor_msgs/msg/JointState
      qos: output
      fields:
        header.stamp: {meaning: "the tick's time (ROS clock)", unit: s}
        name: {meaning: "the muscle names in configured order"}
        effort: {meaning: "F_origin, the force on the fixed origin", unit: N}
    - name: muscles/surface_points
      direction: out
      type: sensor_msgs/msg/JointState
      qos: output
      fields:
        header.stamp: {meaning: "the tick's time (ROS clock)", unit: s}
        name: {meaning: "<muscle>/x<j>, muscle-major, point 0 = insertion"}
        position: {meaning: "displacement x_j of point j", unit: m}
        velocity: {meaning: "velocity of point j", unit: m/s}
        effort: {meaning: "force transmitted by element j (as surface_points of a single node)", unit: N}
    - name: muscles/lengths
      direction: out
      type: sensor_msgs/msg/JointState
      qos: output
      when: geometry
      fields:
        header.stamp: {meaning: "the tick's time (ROS clock)", unit: s}
        name: {meaning: "<muscle>/musculotendon, <muscle>/belly, <muscle>/tendon, muscle-major, for the muscles whose chain has geometry (in configured order; a muscle without geometry metadata is left out)"}
        position: {meaning: "length of the part, as lengths of a single node", unit: m}
        velocity: {meaning: "lengthening speed of the part", unit: m/s}
        effort: {meaning: "force the part carries (< 0 = tension), as lengths of a single node", unit: N}
    - name: muscles/applied_input
      direction: out
      type: sensor_msgs/msg/JointState
      qos: output
      joint_names: [external_force, activation, insertion_displacement, drive, step, excitation]
      fields:
        header.stamp: {meaning: "the tick's time (ROS clock)", unit: s}
        name: {meaning: "<muscle>/<joint_name>, muscle-major (m x 6; bags from before excitation: m x 5)"}
        position: {meaning: "per muscle the values its step used, as applied_input of a single node"}
    - name: joint_torques
      direction: out
      type: sensor_msgs/msg/JointState
      qos: output
      when: joint_space
      fields:
        header.stamp: {meaning: "the tick's time (ROS clock)", unit: s}
        name: {meaning: "the joints of the group's joint-space muscles, in order of first appearance in 'muscles'"}
        position: {meaning: "the joint angle q the tick used", unit: rad}
        effort: {meaning: "joint torque: sum over the muscles on the joint of r(q) * F_t, F_t = -P_kurcz", unit: N*m}
    - name: muscles/moment
      direction: out
      type: sensor_msgs/msg/JointState
      qos: output
      when: joint_space
      fields:
        header.stamp: {meaning: "the tick's time (ROS clock)", unit: s}
        name: {meaning: "the joint-space muscles in configured order"}
        position: {meaning: "moment arm r(q) at the tick's angle", unit: m}
        effort: {meaning: "the muscle's moment about its joint, tau = r(q) * F_t, F_t = -P_kurcz", unit: N*m}
    - name: /diagnostics
      direction: out
      type: diagnostic_msgs/msg/DiagnosticArray
      qos: output
      rate_hz: 1.0
      fields:
        status: {meaning: "one status '<node fqn>: muscle group' (loop figures, totals) and one per muscle '<namespace>/<muscle>: muscle' (hardware_id = form; solver, form, drive, <input>.received/.rejected/.rejected_length/.clamped/.rejected_dynamics, activation_dynamics, model_faults, stale_inputs; the group status also the emg.* counters of muscles/emg); and events as statuses '<node fqn>: event' (hardware_id and key kind = reset | parameters | clock_jump_back; keys request_time_ns, apply_time_ns and the event's own: the changed parameters; from_ns, to_ns, jump_s for a /clock jump)"}
  services:
    - name: ~/reset
      type: std_srvs/srv/Trigger
      meaning: "return every muscle of the group to rest (zero state, model time 0); inputs are kept"
# Written to the node's bag only, not published on DDS (issue 20: who may command a muscle).
# With command_publishers set, a stranger's appearance on a command topic and its departure
# are one message each (level ERROR / INFO; name = the node's logger name; msg =
# "stranger_appeared|stranger_left: node=<fqn> topic=<topic> gid=<hex> ..."), stamped with
# the ROS time of the graph check that saw it.  Resolved as the node's outputs (relative).
recorded:
  - name: events
    type: rcl_interfaces/msg/Log
    meaning: "events of the run: strangers on the command topics appearing and leaving"
