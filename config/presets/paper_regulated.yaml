# Preset paper_regulated: the paper's 'Espresso' navigation with its feedback on (Table 5; static,
# no GPS): righting gated only by | |f| - g | and |ω| (paper §6.3), no zero-velocity updates,
# GPS not fused. (config/presets/paper.yaml is the same preset under its old name.)
# Use: ins replay IN.mcap -o OUT.mcap --preset paper_regulated
#      ins bringup --preset paper_regulated
#      strapdown_node --ros-args --params-file config/presets/paper_regulated.yaml
/**:
  ros__parameters:
    righting_gate: accel
    zupt: false
    gps_aiding: false
    level_tolerance_deg: 90.0
