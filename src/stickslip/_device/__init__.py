"""The device: bodies, friction laws, the device itself and the body simulation under the
actuators' tip motion.
"""
