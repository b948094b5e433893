"""Many recordings at once: every take under a folder, each from import to report, as
Dask tasks (a LocalCluster by default, any scheduler otherwise) or one after another;
resumable, with a CSV and an HTML page over the takes.

* :mod:`~pfmocap.batch.takes` — finding the takes and the options that cascade to each
  (``batch.toml``).
* :mod:`~pfmocap.batch.work` — one take's chain, each step skipped where its output is
  whole.
* :mod:`~pfmocap.batch.runner` — the takes on Dask or in this process, their progress, and
  ``batch.csv`` / ``batch.html``.
"""

from pfmocap._faces import lazy_face

__all__, __getattr__, __dir__ = lazy_face(__name__, {
    "takes": ("Take", "find_takes", "read_batch_config"),
    "work": ("process_take",),
    "runner": ("BatchRun", "run_batch"),
})
