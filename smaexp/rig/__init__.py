"""A live rig: the line protocol (``protocol``), the serial plant (``serial_plant``), the fake
rig (``fake``, served on a pseudo-terminal by ``serve``). The protocol is documented in
``docs/rig-protocol.md``; reference firmware is in ``firmware/``."""
