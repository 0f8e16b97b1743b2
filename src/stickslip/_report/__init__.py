"""Reports: ``stickslip reproduce`` (the paper's Sec. II and III as HTML, JSON and figures)."""

__all__: list[str] = []
