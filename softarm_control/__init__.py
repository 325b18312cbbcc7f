"""softarm_control: visuo-motor control of pneumatic muscle arms (algorithms and nodes)."""
