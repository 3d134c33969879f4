# Preset: the paper's 'Espresso' navigation (static, no GPS): righting gated only by
# | |f| - g | and |ω| (paper §6.3), no zero-velocity updates, GPS not fused, the board always
# taken for level at initialisation.
# The same as paper_regulated.yaml (kept under its first name).
# Use: ins replay IN.mcap -o OUT.mcap --params config/presets/paper.yaml
#      strapdown_node --ros-args --params-file config/presets/paper.yaml
/**:
  ros__parameters:
    righting_gate: accel
    zupt: false
    gps_aiding: false
    level_tolerance_deg: 90.0
