"""The real arm: the servo bridge, its serial link, and the Arm API over it."""

# The public modules (their own __all__ name what each offers).
__all__ = ['bridge', 'bridged_arm', 'serial_link']
