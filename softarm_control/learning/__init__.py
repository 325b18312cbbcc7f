"""The learning core: the sensory-motor map, the cerebellar stage, practice, reaching, babbling."""
