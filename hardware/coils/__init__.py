"""The Helmholtz coil driver: the Arduino over serial, its wire format, events and ports."""
