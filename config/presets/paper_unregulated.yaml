# Preset paper_unregulated: the paper's 'Espresso' navigation with its feedback off (Table 4;
# static, no GPS): pure strapdown integration, no righting, no zero-velocity updates, GPS not
# fused. Temperature compensation stays on, as in the paper's unregulated test.
# Use: ins replay IN.mcap -o OUT.mcap --preset paper_unregulated
#      ins bringup --preset paper_unregulated
#      strapdown_node --ros-args --params-file config/presets/paper_unregulated.yaml
/**:
  ros__parameters:
    righting: false
    righting_gate: accel
    zupt: false
    gps_aiding: false
    level_tolerance_deg: 90.0
