"""CAN gateway for hardware-in-the-loop: drive profiles (ODrive CANSimple,
CiA 402, DBC map), the real-time loop, the safety chain and emulated drives."""
