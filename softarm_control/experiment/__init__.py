"""The paper's experiments without ROS: procedure, scoring, plots, progress."""

# The public modules (their own __all__ name what each offers).
__all__ = ['bridge_comparison', 'camera_scoring', 'cerebellar', 'plots', 'procedure',
           'progress', 'scoring']
