"""Control on the real device: inversion-based iterative control."""

__all__: list[str] = []
