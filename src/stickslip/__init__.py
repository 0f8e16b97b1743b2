"""stickslip (bootstrap)."""
