"""The learning core: the sensory-motor map, the cerebellar stage, practice, reaching, babbling."""

# The public modules (their own __all__ name what each offers).
__all__ = ['babbling', 'cerebellum', 'movement', 'pairing', 'practice',
           'reaching', 'sofm', 'task_memory', 'wrist_geometry']
