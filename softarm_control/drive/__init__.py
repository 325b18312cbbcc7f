"""The real arm: the servo bridge, its serial link, and the Arm API over it."""
