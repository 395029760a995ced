"""The batch measurement runner behind ``sunkit measure``: robust, resumable, parallel.

A phenotyping campaign is thousands of captures; one unreadable file must not cost the rest and a
killed run must not start over. :func:`run_measure` therefore

1. reads the manifest (:func:`sunkit.io.read_samples` with ``strict=False``); a manifest that is
   unusable as a whole (missing, unreadable, a required column missing) raises
   :class:`~sunkit.errors.ManifestError`; a bad *row* only fails that row;
2. hashes every input file (SHA-256, streamed) and gives each capture a *fingerprint*: its plant,
   view, paths, file hashes, mask source, weights hash, measurement configuration, the sunkit
   version and a hash of the measuring code (:func:`code_fingerprint`);
3. measures each capture (serially, or on Dask workers) and records the result **as soon as it is
   known** in ``OUT/.shards/<fingerprint>.json``, written atomically (temporary file, ``fsync``,
   :func:`os.replace`), so a ``kill -9`` loses at most the captures in flight;
4. builds ``OUT/views.csv`` and ``OUT/plants.csv`` from the shards, in manifest order, with fixed
   float formatting (``%.10g``); the same inputs always give the same bytes, whether the run was
   serial, parallel, or resumed after a kill;
5. writes ``OUT/provenance.json`` (:mod:`sunkit.provenance`) at the start (``finished_at`` null) and
   again at the end.

With ``resume=True`` a capture whose shard exists *and* whose fingerprint still matches (same files,
same bytes, same parameters, same code) is not measured again; anything changed is measured afresh.
Without ``resume`` the shards of an earlier run are discarded first. Shards stay in ``OUT/.shards``
after a run (plain JSON, no pickle), so a later ``--resume`` over a grown manifest measures only the
new captures. Two runs must not write into one folder at the same time.

Row failures
------------
A row fails (``status`` ``failed``, the reason in ``error``) and the run goes on when the manifest
row is invalid (unknown view, blank plant_id or path, a duplicate ``(plant_id, view)``: the *later*
row fails), when a file is missing, unreadable or truncated, when the capture breaks the data contract
(colour/depth size mismatch, 8-bit depth, intrinsics missing a key or with a non-positive focal length),
when a label file is malformed (garbage or out-of-range coordinates) or empty, or when the depth image
is all zero; the error text then starts with the exception's class name (``CaptureError: ...``). When
the geometry cannot measure, :func:`sunkit.measure.measure_view` returns the row as failed with its
own reason. An exception of a type sunkit does not document (a bug) still fails only its row; its text
starts with ``unexpected <Type>`` and the traceback is logged at DEBUG and kept in the shard (key
``traceback``). A Dask worker that dies (a segfault in a native library) fails the captures it held
with ``worker failure (KilledWorker ...)``; these get no shard, so ``--resume`` measures them again.

Plants
------
``plants.csv`` has one row per plant, fused from its views, with ``n_views``, ``status`` (``ok``,
``partial`` or ``failed``) and ``error``; :mod:`sunkit.batch.tables` says what a partial plant keeps.

Parallel runs
-------------
``workers > 1`` starts a Dask ``LocalCluster`` of ``workers`` processes with one thread each, started
with ``spawn`` (never ``fork``: a forked Open3D/OpenMP runtime can deadlock), and with
``OMP_NUM_THREADS=1`` so workers do not oversubscribe the cores. In every mode (serial included) BLAS
runs single-threaded while a capture is measured (``threadpoolctl``): a multi-threaded BLAS reduction
may round differently, and the tables must not depend on how the run was spread. ``scheduler="tcp://host:8786"``
connects to an existing Dask cluster instead; its workers must see the input paths and have sunkit
installed. Shards are written by the calling process as results arrive, so workers need no write
access to ``OUT``. Scripts that call :func:`run_measure` with workers must guard their top level with
``if __name__ == "__main__":`` (spawned processes re-import the main module).

Modules
-------
:mod:`~sunkit.batch.capture` measures one capture, :mod:`~sunkit.batch.shards` keeps the shards,
fingerprints and resume plan, :mod:`~sunkit.batch.executors` runs the tasks (serially or on Dask),
:mod:`~sunkit.batch.tables` builds and formats the tables and :mod:`~sunkit.batch.run` holds
:func:`run_measure`; :mod:`~sunkit.batch.segment` holds :func:`segment_samples` (``sunkit segment``),
which runs on the same shards. The shard and executor machinery is not measurement-specific.
"""

from sunkit.batch.capture import DEFAULT_MASKS, MASK_SOURCES, masks_from_labels, measure_capture
from sunkit.batch.run import code_fingerprint, run_measure
from sunkit.batch.segment import segment_samples
from sunkit.batch.shards import read_shards
from sunkit.batch.tables import FUSE_MODES, PLANT_COLUMNS, VIEW_COLUMNS, format_table

__all__ = [
    "DEFAULT_MASKS",
    "MASK_SOURCES",
    "FUSE_MODES",
    "PLANT_COLUMNS",
    "VIEW_COLUMNS",
    "code_fingerprint",
    "format_table",
    "masks_from_labels",
    "measure_capture",
    "read_shards",
    "run_measure",
    "segment_samples",
]
