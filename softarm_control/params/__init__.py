"""Every node's parameters as a typed dataclass, one module per node."""

# The public modules (their own __all__ name what each offers).
__all__ = ['camera', 'cerebellar_corrector', 'common', 'experiment', 'servo_bridge',
           'sim', 'sofm_controller', 'target_detector', 'viewer']
