"""The live view of the graph (Foxglove WebSocket): conversions and the reach tracker."""

# The public modules (their own __all__ name what each offers).
__all__ = ['foxglove_view', 'layout', 'reach_tracker']
