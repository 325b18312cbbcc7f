# Servo-drive calibration of the SoftArm (format: softarm_core/drive_calibration.py).
# Encoders: optical, 12 bit, 4096 counts per joint revolution (1.53 mrad; the simulated SoftArm
# quantizes the same way). Valves: 100 drive units
# per kPa gauge (u16 -> 0..655 kPa). The emulated drive (softarm emulate-drive) uses the
# same file, so bridge and emulator agree by construction; replace it for a real arm.
version: 1
joints:
  - {name: shoulder_yaw,   counts_per_rev: 4096, zero_count: 0, direction: 1, units_per_kpa: 100.0, offset_units: 0}
  - {name: shoulder_pitch, counts_per_rev: 4096, zero_count: 0, direction: 1, units_per_kpa: 100.0, offset_units: 0}
  - {name: elbow,          counts_per_rev: 4096, zero_count: 0, direction: 1, units_per_kpa: 100.0, offset_units: 0}
  - {name: wrist_pitch,    counts_per_rev: 4096, zero_count: 0, direction: 1, units_per_kpa: 100.0, offset_units: 0}
  - {name: wrist_roll,     counts_per_rev: 4096, zero_count: 0, direction: 1, units_per_kpa: 100.0, offset_units: 0}
