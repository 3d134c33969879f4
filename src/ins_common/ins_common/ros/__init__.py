"""Thin rclpy helpers shared by the nodes (the only part of ins_common that imports rclpy)."""
