"""The ``stickslip`` command line."""
