"""The machine: the ISA, ``Program``, the backends and ``compile`` (only ``native`` touches the C module)."""
