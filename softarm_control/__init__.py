"""softarm_control: visuo-motor control of pneumatic muscle arms (algorithms and nodes)."""

# The public modules (their own __all__ name what each offers).
__all__ = ['bags', 'bench', 'cli', 'drive', 'experiment',
           'launch', 'learning', 'nodes', 'params', 'ros',
           'view', 'vision']
