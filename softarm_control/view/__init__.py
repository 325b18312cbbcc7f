"""The live view of the graph (Foxglove WebSocket): conversions and the reach tracker."""
