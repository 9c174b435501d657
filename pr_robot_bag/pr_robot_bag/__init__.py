"""Recording: rosbag2-compatible MCAP writer and readers (no ROS), recorder node pr_record."""
