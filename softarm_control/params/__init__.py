"""Every node's parameters as a typed dataclass, one module per node."""
