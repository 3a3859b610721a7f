"""Where a search keeps what it found: the directory's names, and Optuna's storage of the
studies (one per controller, in ``study.sqlite``)."""

from __future__ import annotations

DEFINITION, STUDY, TRIALS, VALIDATION = "tune.json", "study.sqlite", "trials", "validation"
#: The user attribute of a trial holding what it was judged by (a dict of its objectives and counts).
JUDGED = "judged"
#: Most Pareto trials of a controller validated (by the recommendation rule's order), besides trial 0.
MAX_VALIDATED = 10


class TuneError(RuntimeError):
    """A search cannot start or go on as asked; the message says why and what to do."""


def optuna_module():
    """Optuna, or TuneError saying how to install it (it is the ``tune`` extra)."""
    try:
        import optuna
    except ImportError:
        raise TuneError("exosmc tune needs Optuna: pip install 'exosmc[tune]'") from None
    optuna.logging.set_verbosity(optuna.logging.WARNING)  # the progress line says what a trial did
    return optuna


def open_storage(url: str):
    """Optuna's RDB storage on the SQLite file of ``url``, in WAL mode with synchronous=NORMAL: a
    commit is not an fsync (each trial commits a dozen times), and a killed process still loses
    nothing committed (only the machine's crash could lose the last commits; the search resumes)."""
    optuna = optuna_module()
    from sqlalchemy import event

    storage = optuna.storages.RDBStorage(url)

    def pragmas(connection, _record):
        cursor = connection.cursor()
        cursor.execute("PRAGMA journal_mode=WAL")
        cursor.execute("PRAGMA synchronous=NORMAL")
        cursor.close()

    event.listen(storage.engine, "connect", pragmas)
    storage.engine.dispose()  # connections made before the listener: closed, the next ones get the pragmas
    return storage
