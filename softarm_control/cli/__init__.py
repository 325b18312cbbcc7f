"""`softarm`: offline work, one module per subcommand."""

# The public modules (their own __all__ name what each offers).
__all__ = ['bag_reindex', 'bench', 'calibrate', 'detect', 'emulate_drive',
           'experiment', 'main', 'render', 'shm_clean', 'train', 'wait_topics']
