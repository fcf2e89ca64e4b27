"""A libsdv call on a Python thread, with its progress and a cancel flag (no bpy here).

ctypes releases the GIL for the length of a foreign call, so Blender's main thread keeps
drawing while libsdv works; it reads `progress.overall` on a timer and sets `progress.cancel`
on Esc. The thread never touches bpy: the work functions take plain data and return plain
data, and the main thread turns the result into Blender data.
"""

import threading

from . import sdv_lib


class Job:
    """`work(progress)` on a daemon thread; `result` or `error` once `done`."""

    def __init__(self, work):
        self.progress = sdv_lib.Progress()
        self.result = None
        self.error = None
        self._work = work
        self._thread = threading.Thread(target=self._run, name="sdv job", daemon=True)

    def _run(self):
        try:
            self.result = self._work(self.progress)
        except BaseException as e:  # noqa: BLE001  (handed to the main thread)
            self.error = e

    def start(self):
        self._thread.start()
        return self

    @property
    def done(self):
        return not self._thread.is_alive()

    def cancel(self):
        self.progress.cancel = True

    def wait(self, timeout=None):
        self._thread.join(timeout)
        return self.done
