"""Headless rendering (EGL by default) and episode video export.

Importing `tdrl_mj` (which every module here does first) makes EGL the default when there is
no display (`gl.ensure_headless_default`); `video` holds the recorder-to-mp4 pipeline and
`cli_video` the `tdrl-mj video` command.
"""
