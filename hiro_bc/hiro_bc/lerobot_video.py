"""One episode's camera frames -> an MP4 file, encoded on a thread of its own (pure).

PyAV releases the GIL while the codec works, so encoding on a second thread overlaps with
reading and decoding the bag on the caller's thread (``bench/bench_lerobot.py`` measures the
export against decoding alone).  Frames are numbered 0, 1, ... in a ``1/fps`` time base, so
frame ``i`` is presented at ``i / fps`` s: the ``timestamp`` LeRobot looks it up by.
"""

from __future__ import annotations

import os
import queue
import threading
from pathlib import Path
from types import TracebackType

import numpy as np

from hiro_bc import lerobot_format as F

_END = None
_QUEUE_FRAMES = 16  # frames in flight between the reader and the encoder (~2.4 MB at 160x320)


class VideoWriter:
    """``with VideoWriter(path, fps, (h, w), codec) as v: v.add(rgb)``; the file is complete on a clean
    exit; an exception inside the block stops the encoder and leaves a partial file (the caller
    writes into a temporary folder).  Errors of the encoder are raised from ``add`` or exit."""

    def __init__(self, path: Path, fps: int, size: tuple[int, int], codec: F.VideoCodec) -> None:
        self.path, self.fps, self.size, self.codec = Path(path), fps, size, codec
        self._queue: queue.Queue[np.ndarray | None] = queue.Queue(maxsize=_QUEUE_FRAMES)
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name=f"encode {self.path.name}", daemon=True)

    def __enter__(self) -> VideoWriter:
        os.environ.setdefault("SVT_LOG", "1")  # SVT-AV1 prints its configuration at info level
        self._thread.start()
        return self

    def add(self, rgb: np.ndarray) -> None:
        """Queue one ``(H, W, 3)`` uint8 RGB frame (blocks while the queue is full)."""
        while True:
            self._raise_encoder_error()
            try:
                self._queue.put(rgb, timeout=0.2)
                return
            except queue.Full:
                continue

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        if exc_type is not None:
            self._stop_quietly()
            return
        self._finish()

    # -- the encoder thread ----------------------------------------------------------------
    def _run(self) -> None:
        import av

        try:
            with av.open(str(self.path), "w") as container:
                stream = container.add_stream(self.codec.encoder, rate=self.fps, options=dict(self.codec.options))
                if not isinstance(stream, av.VideoStream):
                    raise TypeError(f"{self.codec.encoder} gave a {type(stream).__name__}")
                stream.pix_fmt = self.codec.pix_fmt
                stream.height, stream.width = self.size
                while (rgb := self._queue.get()) is not _END:
                    frame = av.VideoFrame.from_ndarray(rgb, format="rgb24")
                    container.mux(stream.encode(frame))
                container.mux(stream.encode(None))
        except BaseException as err:  # noqa: BLE001 - handed to the caller's thread
            self._error = err
            while self._queue.get() is not _END:  # unblock the reader until it stops
                pass

    def _finish(self) -> None:
        self._add_end()
        self._thread.join()
        self._raise_encoder_error()

    def _add_end(self) -> None:
        while self._thread.is_alive():
            try:
                self._queue.put(_END, timeout=0.2)
                return
            except queue.Full:
                continue

    def _stop_quietly(self) -> None:
        self._add_end()
        self._thread.join(timeout=30)

    def _raise_encoder_error(self) -> None:
        if self._error is not None:
            raise OSError(f"{self.path}: video encoding failed: {self._error}") from self._error
