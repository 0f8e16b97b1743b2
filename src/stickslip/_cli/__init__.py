"""The ``stickslip`` command line."""

__all__: list[str] = []
