"""Headless rendering (EGL by default) and episode video export.

Importing this package before anything imports mujoco makes EGL the default when there is
no display (`gl.ensure_headless_default`); `video` holds the recorder-to-mp4 pipeline and
`cli_video` the `tdrl-mj video` command.
"""

from tdrl_mj.render.gl import ensure_headless_default

ensure_headless_default()
