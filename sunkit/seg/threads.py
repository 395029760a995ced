"""Intra-op threads of the inference backends (torch and ONNX Runtime), set for a block of code.

:func:`intra_op_threads` sets the number for a block (a pipelined run uses one thread per stage);
an ONNX Runtime session made inside takes it (:func:`default_intra_op_threads`), and so does torch,
at once when it is loaded and else when a torch model loads it (:func:`sync_torch_threads`). This
module never imports torch: it acts on torch only when torch is already loaded.
"""

from __future__ import annotations

import contextlib
import os
import sys
import threading
from collections.abc import Iterator

__all__ = ["default_intra_op_threads", "intra_op_threads", "sync_torch_threads"]

#: The :func:`intra_op_threads` blocks that set a number, innermost last, each with the torch thread
#: count to restore when torch was loaded (before the block, or inside it by a torch model).
_THREAD_BLOCKS: list[dict[str, int | None]] = []
_LOCK = threading.Lock()  # the pipeline's threads read the number while the main thread's block is set


def default_intra_op_threads() -> int:
    """Intra-op threads a model loaded now takes: the innermost :func:`intra_op_threads` number; else
    torch's, when torch is loaded; else ``OMP_NUM_THREADS``, else the cores this process may use."""
    with _LOCK:
        if _THREAD_BLOCKS:
            return int(_THREAD_BLOCKS[-1]["n"])
    torch = sys.modules.get("torch")
    if torch is not None:
        return int(torch.get_num_threads())
    env = os.environ.get("OMP_NUM_THREADS", "")
    if env.isdigit() and int(env) > 0:
        return int(env)
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def sync_torch_threads() -> None:
    """Give torch (just loaded by a torch model) the number of the :func:`intra_op_threads` block in
    force, to be restored when the block ends; nothing outside a block."""
    torch = sys.modules.get("torch")
    with _LOCK:
        if _THREAD_BLOCKS and torch is not None:
            block = _THREAD_BLOCKS[-1]
            if block["torch_before"] is None:
                block["torch_before"] = int(torch.get_num_threads())
            torch.set_num_threads(int(block["n"]))


@contextlib.contextmanager
def intra_op_threads(n: int | None) -> Iterator[int]:
    """Intra-op threads set to ``n`` inside the block (None: unchanged), restored after; yields the
    number in force. An ONNX Runtime model loaded inside takes it (:func:`default_intra_op_threads`),
    and so does torch: at once when it is loaded, else when a torch model loads it."""
    if n is None:  # nothing set: only the number in force
        yield default_intra_op_threads()
        return
    torch = sys.modules.get("torch")
    block: dict[str, int | None] = {"n": int(n), "torch_before": None}
    with _LOCK:
        if torch is not None:
            block["torch_before"] = int(torch.get_num_threads())
            torch.set_num_threads(int(n))
        _THREAD_BLOCKS.append(block)
    try:
        yield int(n)
    finally:
        with _LOCK:
            del _THREAD_BLOCKS[next(i for i, b in enumerate(_THREAD_BLOCKS) if b is block)]
            torch = sys.modules.get("torch")
            if block["torch_before"] is not None and torch is not None:
                torch.set_num_threads(int(block["torch_before"]))
