"""The MAVLink shell: UDP transport, codec, plant telemetry, ground-station port (SPEC 2.2, 4)."""
