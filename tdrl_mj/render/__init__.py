"""Headless rendering (EGL by default) and episode video export: a library on top of `world`
and `sim` that knows worlds, states and frames, never agents or experiments.

Importing `tdrl_mj` (which every module here does first) makes EGL the default when there is
no display (`gl.ensure_headless_default`); `video` holds the recorder-to-mp4 pipeline. The
jobs that drive an agent while filming live in `tdrl_mj.experiments` (`video`,
`bench_render`) and the `tdrl-mj video` command in `tdrl_mj.cli`.
"""
