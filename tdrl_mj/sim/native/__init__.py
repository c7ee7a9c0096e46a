"""The compiled fast path: `fastpath.c`, built at first use against the installed mujoco.

Why: a primitive is ~55 physics steps, about 250 µs of MuJoCo, and the Python around it
(the controller checking the base between ~5 batches, the ray post-processing) cost another
~100 µs. The C port runs the same controller and sensing in one call each. The Python code
in `tdrl_mj.sim.primitives` and `tdrl_mj.sim.sensors` stays the reference: it is what runs
with a recorder (videos need every step) or actuator noise (Generator draws per batch), and
`tests/test_native.py` checks both paths end in bitwise-equal states with equal outcomes
and observations.

How it is built: ``cc -O2 -shared -fPIC -ffp-contract=off`` against the headers and the
``libmujoco.so`` inside the installed mujoco wheel (so the struct layouts always match), into
a cache folder (``$TDRL_MJ_CACHE_DIR``, else ``$XDG_CACHE_HOME/tdrl_mj``, else
``~/.cache/tdrl_mj``), named by the mujoco version and a hash of the source and flags, and
written atomically (several worker processes may build at once). Set ``TDRL_MJ_NATIVE=0``
to use the Python path; ``TDRL_MJ_NATIVE=1`` makes a failed build an error instead of a
warning and a fallback. Without a C compiler everything works, on the Python path.
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import os
import shutil
import subprocess
import tempfile
import warnings
from pathlib import Path

import mujoco
import numpy as np

from tdrl_mj.sim.errors import mujoco_failure

SOURCE = Path(__file__).with_name("fastpath.c")
FLAGS = ("-O2", "-shared", "-fPIC", "-std=c11", "-ffp-contract=off", "-fno-fast-math")
ENV_SWITCH = "TDRL_MJ_NATIVE"


class NativeBuildError(RuntimeError):
    """The fast path could not be compiled or loaded (the message says why and the fix)."""


def mode() -> str:
    """'off', 'required' or 'auto', from ``$TDRL_MJ_NATIVE`` (0 / 1 / unset)."""
    value = os.environ.get(ENV_SWITCH, "").strip().lower()
    if value in ("0", "false", "off", "no"):
        return "off"
    if value in ("1", "true", "on", "yes", "required"):
        return "required"
    if value in ("", "auto"):
        return "auto"
    raise ValueError(f"{ENV_SWITCH}={value!r}: use 0 (Python path), 1 (required) or unset")


def cache_dir() -> Path:
    if os.environ.get("TDRL_MJ_CACHE_DIR"):
        return Path(os.environ["TDRL_MJ_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "tdrl_mj"


def _mujoco_paths() -> tuple[Path, Path]:
    """The include folder and the libmujoco shared library of the installed wheel."""
    root = Path(mujoco.__file__).parent
    libraries = sorted(root.glob("libmujoco.so*"))
    include = root / "include"
    if not libraries or not (include / "mujoco" / "mujoco.h").exists():
        raise NativeBuildError(f"the mujoco package at {root} ships no headers or libmujoco.so "
                               f"(set {ENV_SWITCH}=0 to use the Python path)")
    return include, libraries[0]


def library_path() -> Path:
    """Where the built library for this mujoco and this source lives (built or not)."""
    digest = hashlib.sha256(SOURCE.read_bytes() + " ".join(FLAGS).encode()).hexdigest()[:12]
    return cache_dir() / f"fastpath-mujoco{mujoco.__version__}-{digest}.so"


def build() -> Path:
    """Compile `fastpath.c` unless the cached library exists; return its path."""
    target = library_path()
    if target.exists():
        return target
    compiler = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        raise NativeBuildError(f"no C compiler (cc/gcc) on PATH: install gcc, or set "
                               f"{ENV_SWITCH}=0 to use the Python path")
    include, library = _mujoco_paths()
    target.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=target.parent) as tmp:
        out = Path(tmp) / target.name
        command = [compiler, *FLAGS, f"-I{include}", str(SOURCE), "-o", str(out),
                   str(library), f"-Wl,-rpath,{library.parent}", "-lm"]
        try:
            result = subprocess.run(command, capture_output=True, text=True)
        except OSError as exc:
            raise NativeBuildError(f"cannot run the C compiler {compiler!r} ({exc}); install "
                                   f"gcc, or set {ENV_SWITCH}=0 to use the Python path") from exc
        if result.returncode != 0:
            raise NativeBuildError(f"compiling {SOURCE.name} failed ({result.stderr.strip()}); "
                                   f"set {ENV_SWITCH}=0 to use the Python path")
        os.replace(out, target)  # atomic: a concurrent build writes the same bytes
    return target


class _Params(ctypes.Structure):
    """`tdrl_params` in fastpath.c, field for field."""

    _fields_ = [
        ("batch", ctypes.c_int), ("elliptic", ctypes.c_int),
        ("base_q", ctypes.c_int), ("base_v", ctypes.c_int), ("base_u", ctypes.c_int),
        ("lift_q", ctypes.c_int), ("lift_v", ctypes.c_int), ("lift_u", ctypes.c_int),
        ("lift_a", ctypes.c_int),
        ("finger_q", ctypes.c_int * 2), ("finger_v", ctypes.c_int * 2),
        ("finger_u", ctypes.c_int * 2), ("finger_a", ctypes.c_int * 2),
        ("gold_q", ctypes.c_int), ("gold_geom", ctypes.c_int),
        ("finger_geom", ctypes.c_int * 2),
        ("wall_lo", ctypes.c_int), ("wall_hi", ctypes.c_int),
        ("settle_pos_tol", ctypes.c_double), ("settle_vel_tol", ctypes.c_double),
        ("stall_speed", ctypes.c_double), ("joint_settle_tol", ctypes.c_double),
        ("lift_down", ctypes.c_double), ("finger_closed", ctypes.c_double),
        ("grab_clearance", ctypes.c_double), ("gold_half_size", ctypes.c_double),
    ]


class _Sensor(ctypes.Structure):
    """`tdrl_sensor` in fastpath.c."""

    _fields_ = [
        ("site", ctypes.c_int), ("n", ctypes.c_int), ("nring", ctypes.c_int),
        ("nwalls", ctypes.c_int),
        ("min_ray", ctypes.c_double), ("tol", ctypes.c_double),
        ("ring_radius", ctypes.c_double),
        ("points", ctypes.c_void_p), ("band", ctypes.c_void_p), ("is_wall", ctypes.c_void_p),
        ("walls", ctypes.c_void_p), ("geomgroup", ctypes.c_void_p),
        ("vec", ctypes.c_void_p), ("dist", ctypes.c_void_p), ("geomid", ctypes.c_void_p),
    ]


_P = ctypes.c_void_p
_I = ctypes.POINTER(ctypes.c_int)
_D = ctypes.POINTER(ctypes.c_double)


@functools.cache
def _load(path: str) -> ctypes.CDLL:
    lib = ctypes.CDLL(path)
    lib.tdrl_move.argtypes = [_P, _P, _P] + [ctypes.c_double] * 6 + [ctypes.c_int, _I, _D]
    lib.tdrl_move.restype = ctypes.c_int
    lib.tdrl_grab.argtypes = [_P, _P, _P, ctypes.c_int, _I, _D]
    lib.tdrl_grab.restype = ctypes.c_int
    lib.tdrl_observe.argtypes = [_P, _P, _P, _P, _P]
    lib.tdrl_observe.restype = ctypes.c_int
    lib.tdrl_last_error.argtypes = []
    lib.tdrl_last_error.restype = ctypes.c_char_p
    lib.clear_of_all_walls.argtypes = [_P] + [ctypes.c_double] * 4
    lib.clear_of_all_walls.restype = ctypes.c_int
    return lib


_failed: list[str] = []
_loaded: list[ctypes.CDLL] = []
"""The library once loaded in this process (a list, so tests can reset it)."""


def _give_up(exc: Exception, how: str) -> None:
    """Raise in required mode; otherwise warn once and let the caller use Python."""
    if how == "required":
        if isinstance(exc, NativeBuildError):
            raise exc
        raise NativeBuildError(f"{exc}; set {ENV_SWITCH}=0 to use the Python path") from exc
    if not _failed:
        warnings.warn(f"tdrl_mj: compiled fast path unavailable, using the Python "
                      f"controller ({exc})", RuntimeWarning, stacklevel=3)
    _failed.append(str(exc))


def library(required: bool = False) -> ctypes.CDLL | None:
    """The loaded fast path, or None (``TDRL_MJ_NATIVE=0``, or a failed build in auto mode,
    which warns once). In required mode (``TDRL_MJ_NATIVE=1`` or `required`) a failure raises
    `NativeBuildError`."""
    how = "required" if required else mode()
    if how == "off" or (_failed and how == "auto"):
        return None
    if _loaded:  # every Physics asks: skip the path hashing and the file checks
        return _loaded[0]
    try:
        _loaded.append(_load(str(build())))
        return _loaded[0]
    except (NativeBuildError, OSError, AttributeError) as exc:
        _give_up(exc, how)
        return None


def bind(physics, required: bool = False) -> NativeController | None:
    """`NativeController` for `physics`, or None where `library` gives none or the binding
    fails (e.g. a mujoco without the pointer attributes used here): same rules."""
    lib = library(required)
    if lib is None:
        return None
    try:
        return NativeController(lib, physics)
    except (AttributeError, TypeError) as exc:
        _give_up(exc, "required" if required else mode())
        return None


def _pointer(array: np.ndarray) -> int:
    return array.ctypes.data


class NativeController:
    """The compiled primitives bound to one `Physics` (its model, data, ids and config)."""

    def __init__(self, lib: ctypes.CDLL, physics) -> None:
        ids, cfg = physics.ids, physics.config
        self._params = _Params(
            batch=cfg.batch_steps, elliptic=int(physics.elliptic_cone),
            base_q=ids.base_q, base_v=ids.base_v, base_u=ids.base_u,
            lift_q=ids.lift_q, lift_v=ids.lift_v, lift_u=ids.lift_u, lift_a=ids.lift_a,
            finger_q=(ctypes.c_int * 2)(*ids.finger_q), finger_v=(ctypes.c_int * 2)(*ids.finger_v),
            finger_u=(ctypes.c_int * 2)(*ids.finger_u), finger_a=(ctypes.c_int * 2)(*ids.finger_a),
            gold_q=ids.gold_q, gold_geom=ids.gold_geom,
            finger_geom=(ctypes.c_int * 2)(*ids.finger_geoms),
            wall_lo=ids.wall_geoms[0], wall_hi=ids.wall_geoms[1],
            settle_pos_tol=cfg.settle_pos_tol, settle_vel_tol=cfg.settle_vel_tol,
            stall_speed=cfg.stall_speed, joint_settle_tol=cfg.joint_settle_tol,
            lift_down=cfg.lift_down, finger_closed=cfg.finger_closed,
            grab_clearance=cfg.grab_clearance, gold_half_size=cfg.gold_half_size)
        self.lib = lib
        self._physics = physics  # keeps the model and data alive while bound
        self._m = ctypes.c_void_p(physics.model._address)
        self._d = ctypes.c_void_p(physics.data._address)
        self._p = ctypes.c_void_p(ctypes.addressof(self._params))
        self._steps, self._peak = ctypes.c_int(), ctypes.c_double()
        self._steps_ref, self._peak_ref = ctypes.pointer(self._steps), ctypes.pointer(self._peak)
        self._move, self._grab = lib.tdrl_move, lib.tdrl_grab

    def move(self, here: tuple[float, float], there: tuple[float, float],
             travel: tuple[float, float], budget: int) -> tuple[int, float]:
        """`primitives._move` without noise or recorder: (physics steps, peak force)."""
        if self._move(self._m, self._d, self._p, here[0], here[1], there[0], there[1],
                      travel[0], travel[1], budget, self._steps_ref, self._peak_ref) < 0:
            raise_mujoco_error(self.lib)
        return self._steps.value, self._peak.value

    def grab(self, budget: int) -> tuple[bool, int, float]:
        """`primitives._grab`: (held, physics steps, peak force)."""
        held = self._grab(self._m, self._d, self._p, budget, self._steps_ref, self._peak_ref)
        if held < 0:
            raise_mujoco_error(self.lib)
        return bool(held), self._steps.value, self._peak.value


def raise_mujoco_error(lib: ctypes.CDLL) -> None:
    """A MuJoCo error inside a compiled call, as the Python path reports one."""
    raise mujoco_failure(lib.tdrl_last_error().decode(errors="replace"))


class NativeSensor:
    """The compiled `SubgoalSensor.observe` (with its `mj_kinematics`) for one task."""

    def __init__(self, lib: ctypes.CDLL, sensor, physics) -> None:
        model = physics.model
        n, ring = len(sensor.subgoals), sensor.ring
        walls = np.flatnonzero(~np.isnan(sensor._wall_lo[:, 0]))
        band = np.full((model.ngeom, 4), np.nan)
        band[walls] = [sensor._corner_band[g] for g in walls.tolist()]
        is_wall = np.zeros(model.ngeom, dtype=np.int32)
        is_wall[walls] = 1
        self._arrays = {  # owned here, read by C through the pointers below
            "points": np.ascontiguousarray(sensor.points_xy, dtype=np.float64),
            "band": band,
            "is_wall": is_wall,
            "walls": np.array(sensor._wall_boxes, dtype=np.float64).reshape(-1, 4),
            "geomgroup": np.ascontiguousarray(sensor.geomgroup, dtype=np.uint8),
            "vec": sensor._all_vec, "dist": sensor._all_dist, "geomid": sensor._all_geomid,
        }
        a = self._arrays
        self._sensor = _Sensor(
            site=sensor.site_id, n=n, nring=0 if ring is None else len(ring.directions),
            nwalls=len(sensor._wall_boxes), min_ray=sensor.min_ray, tol=sensor._tol,
            ring_radius=0.0 if ring is None else ring.radius,
            **{name: _pointer(array) for name, array in a.items()})
        self._reference = sensor
        self._physics = physics
        self._visible = np.zeros(n, dtype=np.uint8)
        self._ranges = np.zeros(self._sensor.nring)
        self._args = (ctypes.c_void_p(model._address), ctypes.c_void_p(physics.data._address),
                      ctypes.c_void_p(ctypes.addressof(self._sensor)),
                      ctypes.c_void_p(_pointer(self._visible)),
                      ctypes.c_void_p(_pointer(self._ranges)))
        self._observe = lib.tdrl_observe
        self._lib = lib

    def clear_of_all_walls(self, origin: tuple[float, float], vec: tuple[float, float]) -> int:
        """The C graze rule for one segment: 1 clear, 0 blocked, 2 left to the reference."""
        return self._lib.clear_of_all_walls(self._args[2], *origin, *vec)

    def observe(self) -> tuple[np.ndarray, np.ndarray]:
        """(visible mask, ring readings) as `SubgoalSensor.observe` gives them."""
        undecided = self._observe(*self._args)
        if undecided < 0:
            raise_mujoco_error(self._lib)
        visible = self._visible.astype(bool)
        if undecided:  # a ray exactly along a face line: the reference walks it
            data, origin = self._physics.data, self._physics.data.site_xpos[
                self._reference.site_id]
            points = self._reference.points_xy
            for i in np.flatnonzero(self._visible == 2).tolist():
                vec = np.array([points[i, 0] - origin[0], points[i, 1] - origin[1], 0.0])
                visible[i] = self._reference._clear_ray_reference(data, origin, vec)
        return visible, self._ranges.copy()
