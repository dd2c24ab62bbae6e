"""Offset-free MPC (placeholder while the controller is written)."""
