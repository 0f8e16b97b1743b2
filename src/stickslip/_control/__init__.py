"""Control on the real device: inversion-based iterative control."""
