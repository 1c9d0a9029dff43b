"""hiro_teach: record demonstrations to rosbag2 (crash-safe), inspect, recover and replay them."""

__version__ = "0.1.0"
