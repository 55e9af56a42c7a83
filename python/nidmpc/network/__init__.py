"""A fleet over MQTT in the Robotarium's formats: wire formats, the broker client, vizier's DATA
links, the robot-side agent and the emulator's tracker publisher (docs/network.md).

Importing this package needs ``paho-mqtt`` 2.x; the serial driver does not.
"""
