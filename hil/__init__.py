"""CAN gateway for hardware-in-the-loop: the controller FMUs drive real CAN motor
controllers in real time, with the plant instance replaced by the gateway
(docs/hardware.md; design notes: docs/hil-can.md).

Modules, one job each:
  config        gateway TOML -> validated dataclasses (located errors, CAN-id overlaps)
  config_types  those dataclasses (GatewayConfig, AxisConfig, ...), read by the profiles
  transport     open_bus (explicit kwargs, never can.rc), FaultyBus (fault injection)
  can_compat    the python-can specifics (BACKENDS lookup, whole-line slcan), tested against python-can
  _slcan.c      the per-cycle SLCAN line parse / format and strain-signal decoding in C (Python: the reference)
  protocol_unix pyserial's ``unix:///path`` port (the emulated rig's adapter in the Unix domain)
  signal_codec  little-endian DBC signals without cantools per frame
  odrive_codec  ODrive CANSimple DBC (hil/dbc) + struct fast paths
  cia402_od     built-in minimal CiA 301/402 object dictionary
  profiles/     DriveProfile ABC + registry; odrive (CANSimple), cia402 (canopen), dbc (generic);
                each owns its config section, ids, rules and per-bus duties
  safety        conditioning chain (NaN, clamp, slew), modes, fault classes
  gateway       the cycle: poll (RX, health) / write (safety, TX); state machine
  rt, loop      absolute-deadline pacing, histograms, the shared cycle runner
  busload       the rate checks: bus load per bus, feedback periods, watchdogs
  machine_check what the kernel will grant [realtime] (SCHED_FIFO, memory lock, CPUs, idle)
  slave         the gateway as an orchestrator Slave (replaces "plant")
  run, cmd_hil  `cfmmr hil SCENARIO --gateway GW.toml` (setup on one ExitStack)
  progress      live line on a terminal, plain lines on a pipe
  interrupts    SIGINT/SIGTERM -> safe stop, exit 130/143
  buslog        CAN log (ASC/BLF) from a second handle, a context manager
  replay        decode a CAN log (ASC/BLF) with the live decoders
  scripted      constant-torque source for commissioning / the kill test
  emulator/     drive core + ODrive / CiA 402 / DBC faces, plants, rig, harness, SLCAN hub
"""
