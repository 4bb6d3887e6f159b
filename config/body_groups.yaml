# A body split over several group processes (issue 16): one section per group node, each a
# `muscles` list with the muscles' keys nested under their names (as config/arm_group.yaml).
#   muscle-ros launch config/body_groups.yaml --pin     # one process per group, each on its own core
# Each group has its own aggregated topics under its namespace: /body/arm/muscles/state,
# /body/leg/muscles/state, ... (inputs /body/<part>/muscles/activation etc., one entry per
# muscle in the order of its `muscles`).  Keys under /** are shared by every group.
/**:
  ros__parameters:
    rate_hz: 1000.0
    stale_timeout_s: 0.1
/body/arm/muscles:
  ros__parameters:
    muscles: [biceps, triceps, brachialis, deltoid]
    max_internal_force: 20.0
    biceps:     {form: M1_I_A1}
    triceps:    {form: M3_I_B2, max_internal_force: 30.0}
    brachialis: {form: M2_II_A1, solver: ide}
    deltoid:    {form: M1_II_C3}
/body/leg/muscles:
  ros__parameters:
    muscles: [rectus_femoris, vastus_lateralis, soleus]
    max_internal_force: 40.0
    rectus_femoris:   {form: M2_I_B1}
    vastus_lateralis: {form: M2_I_B2, solver: ide}
    soleus:           {form: M3_II_A1, drive: displacement}
