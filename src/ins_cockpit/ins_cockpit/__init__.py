"""The paper's 'Cockpit' (§5.3.1) as a live web page, and Foxglove live.

- :mod:`ins_cockpit.state`: what the page shows, built from the graph's messages (pure).
- :mod:`ins_cockpit.server`: the HTTP/WebSocket server (aiohttp, its own thread and loop).
- :mod:`ins_cockpit.cockpit_node`: the rclpy side (subscriptions, the strapdown services).
- :mod:`ins_cockpit.cli`: ``ins cockpit``.
- :mod:`ins_cockpit.foxglove_live`: ``ins foxglove`` (Foxglove SDK WebSocket server).
"""
