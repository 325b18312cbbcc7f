"""rosbag2 bags: storage, playback, the default topics, babbling to a bag."""

# The public modules (their own __all__ name what each offers).
__all__ = ['babble_recording', 'playback', 'storage', 'topics']
