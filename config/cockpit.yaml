# cockpit (package ins_cockpit, `ins cockpit`): the live web page of the paper's 'Cockpit'
# (artificial horizon, compass, track, GPS, diagnostics, the strapdown node's service buttons).
# ROS 2 parameter-file layout; the wildcard key applies to the node under any name/namespace.
# Every value here is the single copy of the default; the address and port are command-line
# options of `ins cockpit` (--host, --port), not parameters.
/**:
  ros__parameters:
    # Rate of the page's live updates over the WebSocket, Hz, [1, 60]. Each tick takes the
    # newest message of every topic (the rest are skipped, never integrated), so the cost does
    # not grow with the topics' rates; stamp-to-page latency is at most about one period.
    update_rate_hz: 30.0
    # Spacing of the stored track points (fused ins/odom and sim/truth), s, [0.05, 10].
    track_period_s: 0.2
    # Points kept per track (fused, GPS fixes, truth); older ones are dropped, [10, 100000].
    track_max_points: 3000
    # How long a service call from the page may wait for the strapdown node's answer, s,
    # [1, 300]. ins/initialize answers only once its window (init_duration_s) is done.
    service_timeout_s: 30.0
    # Calls of one service from the page closer together than this are refused (HTTP 429,
    # shown on the page), s, [0, 60]; and only one call per service is in flight at a time.
    service_min_interval_s: 1.0
    # KEEP_LAST depth of the cockpit's best-effort subscriptions to gps/fix and /diagnostics,
    # where every message counts (messages, [1, 1000]); the high-rate topics keep only the
    # newest message (depth 1). Best-effort never slows a publisher.
    queue_depth: 20
