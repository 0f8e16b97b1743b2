"""Reports: ``stickslip reproduce`` (the paper's Sec. II and III as HTML, JSON and figures)."""
