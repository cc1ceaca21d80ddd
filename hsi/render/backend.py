"""OpenGL backend selection for `hsi.render.renderer` (offscreen, headless): `select_backend`.

PyOpenGL binds its platform (EGL, OSMesa, GLX) once, when OpenGL is first imported, from
PYOPENGL_PLATFORM; a process cannot switch afterwards. So:
1. if OpenGL is already imported, the platform it is bound to is the only choice;
2. else if PYOPENGL_PLATFORM is set, it is honoured (no fallback: the user asked for it);
3. else each of `BACKENDS` (EGL, then OSMesa) is probed in a subprocess that renders a box; the
   first that works is set in PYOPENGL_PLATFORM before pyrender is imported here.
The choice and the reason (with each failure) is kept in `Backend` and printed by `hsi render`;
if nothing works, `RenderBackendError` lists every backend tried with its error. Nothing in this
module imports pyrender or OpenGL at import time.
"""

from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import dataclass
from typing import Any

BACKENDS = ("egl", "osmesa")
_BACKEND: Backend | None = None


class RenderBackendError(RuntimeError):
    """No OpenGL backend works for offscreen rendering; the message lists each one tried."""


@dataclass(frozen=True)
class Backend:
    """The OpenGL platform in use: `name` (egl / osmesa / ...), `renderer` (GL_RENDERER),
    `reason` (why this one; failures of those tried before it)."""

    name: str
    renderer: str
    reason: str


_PROBE = """
import sys
try:
    import numpy as np, pyrender, trimesh
    r = pyrender.OffscreenRenderer(16, 16)
    s = pyrender.Scene()
    s.add(pyrender.Mesh.from_trimesh(trimesh.creation.box()))
    pose = np.eye(4); pose[2, 3] = 3.0
    s.add(pyrender.PerspectiveCamera(yfov=1.0), pose=pose)
    _, depth = r.render(s)
    assert depth.max() > 0, "the probe rendered nothing"
    from OpenGL import GL
    print(GL.glGetString(GL.GL_RENDERER).decode())
    r.delete()
except Exception as err:
    print("PROBE-ERROR", type(err).__name__ + ":", " ".join(str(err).split())[:300],
          file=sys.stderr)
    sys.exit(1)
"""


def probe_backend(name: str, timeout: float = 60.0) -> tuple[bool, str]:
    """Render a box with PYOPENGL_PLATFORM=`name` in a fresh Python; (True, GL_RENDERER) or
    (False, the error's last line)."""
    env = dict(os.environ, PYOPENGL_PLATFORM=name)
    try:
        proc = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True,
                              text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return False, f"timed out after {timeout:g} s"
    if proc.returncode == 0:
        return True, (proc.stdout.strip().splitlines() or ["?"])[-1]
    if proc.returncode < 0:
        return False, f"crashed with signal {-proc.returncode}"
    lines = [ln.strip() for ln in proc.stderr.splitlines() if ln.strip()]
    errors = [ln.removeprefix("PROBE-ERROR ") for ln in lines if ln.startswith("PROBE-ERROR ")]
    return False, (errors or lines or [f"exit status {proc.returncode}"])[-1]


def _bound_platform() -> str:
    import OpenGL.platform

    name = type(OpenGL.platform.PLATFORM).__name__.lower()
    return next((k for k in ("osmesa", "egl", "glx", "wgl", "darwin") if k in name), name)


def _offscreen(width: int, height: int) -> Any:
    import pyrender

    return pyrender.OffscreenRenderer(width, height)


def select_backend(preference: str = "auto") -> Backend:
    """Choose (once per process) and initialise the OpenGL platform; see the module docstring.
    `preference` is "auto" or one of `BACKENDS`."""
    global _BACKEND
    if _BACKEND is not None:
        if preference not in ("auto", _BACKEND.name):
            raise RenderBackendError(f"backend {preference} was asked for, but this process "
                                     f"already renders with {_BACKEND.name} (PyOpenGL cannot "
                                     f"switch platforms); start a new process")
        return _BACKEND
    env = os.environ.get("PYOPENGL_PLATFORM")
    if "OpenGL" in sys.modules:
        candidates, why = [_bound_platform()], "OpenGL was imported before hsi.render chose"
    elif env:
        candidates, why = [env], f"PYOPENGL_PLATFORM={env} is set"
    elif preference != "auto":
        candidates, why = [preference], f"backend={preference} was asked for"
    else:
        candidates, why = list(BACKENDS), ""
    if preference != "auto" and candidates != [preference]:
        raise RenderBackendError(f"backend {preference} was asked for, but {why} "
                                 f"(platform {candidates[0]})")
    tried: dict[str, str] = {}
    for name in candidates:
        if len(candidates) > 1:  # the process may still pick another one: probe outside it
            ok, info = probe_backend(name)
            if not ok:
                tried[name] = info
                continue
        os.environ["PYOPENGL_PLATFORM"] = name  # read by PyOpenGL at import and by pyrender
        try:
            r = _offscreen(8, 8)
            from OpenGL import GL

            renderer = GL.glGetString(GL.GL_RENDERER).decode()
            r.delete()
        except Exception as err:  # noqa: BLE001 - any failure here means "this backend fails"
            tried[name] = f"{type(err).__name__}: {err}"
            break  # OpenGL is now bound to this platform: nothing else can be tried here
        failed = "; ".join(f"{k} failed: {v}" for k, v in tried.items())
        reason = why or ("first choice" if not tried else failed)
        _BACKEND = Backend(name, renderer, reason)
        return _BACKEND
    lines = "\n".join(f"  {k}: {v}" for k, v in tried.items())
    hint = (f"{why}; unset it or choose another platform" if why else
            "install Mesa's EGL (libegl1) or OSMesa (libosmesa6), as tools/setup.sh does, or "
            "set PYOPENGL_PLATFORM to a platform that works")
    raise RenderBackendError(f"no working OpenGL backend for offscreen rendering; tried:\n"
                             f"{lines}\n{hint}")
