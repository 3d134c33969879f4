"""rosbag2-compatible MCAP recording, playback, inspection and recovery for the INS graph."""
