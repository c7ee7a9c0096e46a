"""Headless rendering (EGL by default) and episode video export."""
