"""The hand camera off-screen: the renderer factory and the render worker thread (MuJoCo, no ROS).

``make_renderer`` builds MuJoCo's off-screen renderer with a clear error when GL is unusable;
``CameraThread`` renders a ``Simulation``'s camera on a worker thread, overlapped with the physics.
"""

from __future__ import annotations

import os
import threading
import time
from typing import TYPE_CHECKING

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from hiro_sim.errors import ModelLoadError  # noqa: E402

if TYPE_CHECKING:
    from hiro_sim.simulation import Simulation


def make_renderer(model: mujoco.MjModel, size: tuple[int, int]) -> mujoco.Renderer:
    """An off-screen renderer of ``size`` (rows, cols); ModelLoadError if GL is unusable."""
    try:
        return mujoco.Renderer(model, height=size[0], width=size[1])
    except Exception as err:  # noqa: BLE001 - GL back-ends raise assorted errors
        raise ModelLoadError(
            f"cannot create an off-screen renderer with MUJOCO_GL="
            f"{os.environ.get('MUJOCO_GL')!r}: {err} (try MUJOCO_GL=osmesa)"
        ) from err


class CameraThread:
    """The hand camera rendered on a worker thread, overlapped with the physics.

    ``submit(tag)`` snapshots the scene in the caller's thread (``mjv_updateScene``, ~0.05 ms),
    so the image shows the simulation exactly as it was at that call; the worker renders it
    and reads the pixels (MuJoCo releases the GIL there, so stepping goes on meanwhile).
    ``poll()`` returns the finished frames in submission order as ``(image, tag, render_s)``.
    At most one frame is in flight: ``submit`` first waits for the previous one.  The images
    are the ones ``Simulation.render`` gives (same renderer, same scene).  The renderer (its GL
    context) lives on the worker thread and is rebuilt there when the simulation loads
    another model.
    """

    def __init__(self, sim: Simulation) -> None:
        self._sim = sim
        self._cv = threading.Condition()
        self._job: tuple[str, object] | None = None
        self._busy = False
        self._closing = False
        self._error: BaseException | None = None
        self._done: list[tuple[np.ndarray, object, float]] = []
        self._renderer: mujoco.Renderer | None = None
        self._model: mujoco.MjModel | None = None
        self._thread = threading.Thread(target=self._run, name="hiro_sim-camera", daemon=True)
        self._thread.start()

    # --------------------------------------------------------------- caller's side
    def _post(self, job: tuple[str, object]) -> None:
        """Hand ``job`` to the worker (caller holds the lock and the worker is idle)."""
        self._job, self._busy = job, True
        self._cv.notify_all()

    def _wait_idle(self) -> None:
        """Wait (lock held) until no job is in flight; re-raise the worker's error."""
        while self._busy:
            self._cv.wait()
        if self._error is not None:
            err, self._error = self._error, None
            raise err

    def submit(self, tag: object = None) -> None:
        """Capture the scene now and render it in the background."""
        sim = self._sim
        with self._cv:
            if self._closing:
                raise RuntimeError("CameraThread is closed")
            self._wait_idle()
            if self._model is not sim.model:
                self._post(("build", sim.model))
                self._wait_idle()
            assert self._renderer is not None
            self._renderer.update_scene(sim.data, camera=sim.camera_id)
            self._post(("render", tag))

    def poll(self, wait: bool = False) -> list[tuple[np.ndarray, object, float]]:
        """Finished frames, oldest first (``wait``: also the one in flight)."""
        with self._cv:
            if wait:
                self._wait_idle()
            elif self._error is not None:
                err, self._error = self._error, None
                raise err
            frames, self._done = self._done, []
            return frames

    def close(self) -> None:
        """Stop the worker (it frees the renderer on its own thread); idempotent."""
        with self._cv:
            self._closing = True
            self._cv.notify_all()
        self._thread.join(timeout=10.0)

    # ----------------------------------------------------------------- worker side
    def _run(self) -> None:
        try:
            while True:
                with self._cv:
                    while self._job is None and not self._closing:
                        self._cv.wait()
                    if self._job is None:  # closing and nothing left to do
                        return
                    kind, arg = self._job
                    self._job = None
                frame = None
                error: BaseException | None = None
                try:
                    if kind == "build":
                        if self._renderer is not None:
                            self._renderer.close()
                            self._renderer = None
                        self._renderer = make_renderer(arg, self._sim.camera_size)  # type: ignore[arg-type]
                        self._model = arg  # type: ignore[assignment]
                    else:
                        assert self._renderer is not None
                        t0 = time.perf_counter()
                        image = self._renderer.render()
                        frame = (image, arg, time.perf_counter() - t0)
                except BaseException as err:  # noqa: BLE001 - handed to the caller's thread
                    error = err
                with self._cv:
                    if frame is not None:
                        self._done.append(frame)
                    if error is not None:
                        self._error = error
                        self._model = None
                    self._busy = False
                    self._cv.notify_all()
        finally:
            if self._renderer is not None:
                self._renderer.close()
                self._renderer = None
