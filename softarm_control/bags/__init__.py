"""rosbag2 bags: storage, playback, the default topics, babbling to a bag."""
