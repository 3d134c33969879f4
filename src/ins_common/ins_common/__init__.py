"""Shared pure helpers (typed samples, config loading, errors) and thin rclpy helpers (parameters, QoS, diagnostics, node runner) for the INS packages."""
