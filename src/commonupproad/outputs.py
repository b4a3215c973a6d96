"""The output folder of a run as a transaction: all of a run's files appear together, or none do.

:class:`OutputTransaction` (used by ``plan``):

* refuses an input that is one of the files the run would replace (same file by inode, so symbolic and
  hard links count too);
* refuses a folder that holds another run's files unless ``overwrite`` is given, and a folder another run
  is writing into right now (an advisory lock on the folder);
* stages every file in a fresh folder ``partial-run-*`` inside the output folder, and on :meth:`commit`
  moves each into place with an atomic rename (the report last), then removes the previous run's files
  that this run did not produce, so old and new never mix;
* on :meth:`abort` (a failure, Ctrl-C or SIGTERM) removes the staging folder and leaves the previous
  contents untouched. Only a killed process leaves its ``partial-run-*`` folder behind.

:func:`write_text_atomic` writes one file through a temporary name and a rename.
"""
from __future__ import annotations

import atexit
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Iterable, Optional

from .errors import InputError, StateError

#: the record of the files a run wrote into its folder (hidden, written last)
MANIFEST = ".commonupproad-run.json"
#: the prefix of a run's staging folder
PARTIAL_PREFIX = "partial-run-"
#: the files a run of ``plan`` may write (a folder holding one of them holds another run's output)
PLAN_PRODUCTS = ("scenario_with_plan.xml", "solution.xml", "plan.gif", "plan.mp4", "report.json", "report.md",
                 "overview.png", "profile.png", "heatmap.png", "fan.gif", "model.xml", "model.q",
                 "strategy_safe.json", "strategy_safe.npz")
#: moved into place last: a report names only files that are already there
LAST = ("report.md", "report.json")

_ACTIVE: list["OutputTransaction"] = []


def write_text_atomic(path: str | Path, text: str, encoding: str = "utf-8") -> Path:
    """Write ``text`` to a temporary file beside ``path``, flush it to disk and rename it over ``path``."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding=encoding) as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with _suppress():
            os.unlink(tmp)
        raise
    return path


class _suppress:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return exc[0] is not None and issubclass(exc[0], OSError)


class OutputTransaction:
    """Stage a run's files inside ``out`` and move them into place together; see the module docstring."""

    def __init__(self, out: str | Path, inputs: Iterable[str | Path] = (), overwrite: bool = False,
                 products: Iterable[str] = PLAN_PRODUCTS):
        self.out = Path(out)
        self.inputs = tuple(Path(p) for p in inputs if p is not None)
        self.overwrite = overwrite
        self.products = tuple(products)
        self.staging: Optional[Path] = None
        self._lock_fd: Optional[int] = None

    # ------------------------------------------------------------------ begin
    def begin(self) -> Path:
        """Check the folder and the inputs, lock the folder, and return a fresh staging folder in it."""
        out = self.out
        try:
            if out.exists() and not out.is_dir():
                raise InputError(f"--out {out} exists and is not a directory")
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError(f"cannot write to --out {out}: {exc.strerror or exc}") from None
        self._check_inputs()
        self._lock()
        try:
            previous = self._previous_files()
            if previous and not self.overwrite:
                raise InputError(self._refusal(previous))
            try:
                self.staging = Path(tempfile.mkdtemp(dir=out, prefix=PARTIAL_PREFIX))
            except OSError as exc:
                raise InputError(f"cannot write to --out {out}: {exc.strerror or exc}") from None
        except BaseException:
            self._unlock()
            raise
        _ACTIVE.append(self)
        return self.staging

    def check(self) -> None:
        """Raise the InputError :meth:`begin` would raise for the folder (not a directory, another run's files
        without ``overwrite``, another run writing into it), without creating, locking or writing anything:
        for a caller that must write an input into the folder before the run begins."""
        out = self.out
        if not out.exists():
            return
        if not out.is_dir():
            raise InputError(f"--out {out} exists and is not a directory")
        self._lock()
        try:
            previous = self._previous_files()
            if previous and not self.overwrite:
                raise InputError(self._refusal(previous))
        finally:
            self._unlock()

    def _refusal(self, previous: set[str]) -> str:
        shown = ", ".join(sorted(previous)[:4]) + (", ..." if len(previous) > 4 else "")
        return (f"--out {self.out} holds the files of another run ({shown}); give --overwrite to replace them, "
                "or choose another folder")

    def _check_inputs(self) -> None:
        for src in self.inputs:
            for name in self.products + (MANIFEST,):
                target = self.out / name
                try:
                    same = target.exists() and src.exists() and os.path.samefile(src, target)
                except OSError:
                    same = False
                if same:
                    raise InputError(f"the input {src} is the output {target} of this run: plan would write "
                                     "over its own input; copy it elsewhere or choose another --out")

    def _lock(self) -> None:
        try:
            import fcntl
        except ImportError:  # pragma: no cover - not POSIX
            return
        fd = os.open(self.out, os.O_RDONLY)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            raise InputError(f"--out {self.out}: another run is writing into this folder right now") from None
        self._lock_fd = fd

    def _unlock(self) -> None:
        if self._lock_fd is not None:
            os.close(self._lock_fd)  # closing releases the lock
            self._lock_fd = None

    def _previous_files(self) -> set[str]:
        names = set()
        manifest = self.out / MANIFEST
        if manifest.is_file():
            try:
                names.update(str(n) for n in json.loads(manifest.read_text(encoding="utf-8")).get("files", []))
            except (OSError, ValueError, AttributeError):
                pass
        names.update(n for n in self.products if (self.out / n).exists())
        return {n for n in names if (self.out / n).exists() and "/" not in n and n not in (".", "..")}

    # ------------------------------------------------------------------ paths
    def final_path(self, path: str | Path) -> Path:
        """Where a file of the staging folder will be once the run is committed."""
        p = Path(path)
        if self.staging is not None and p.parent == self.staging:
            return self.out / p.name
        return p

    def final_paths(self, outputs: dict) -> dict:
        """``outputs`` (name -> path in the staging folder) with the paths the files will have."""
        return {k: str(self.final_path(v)) for k, v in outputs.items()}

    # ------------------------------------------------------------------ end
    def commit(self) -> list[Path]:
        """Move every staged file into place (atomic renames, the report last), drop the previous run's
        files this run did not write, record the run, remove the staging folder and release the lock."""
        if self.staging is None:
            raise StateError("commit() without begin()")
        staged = sorted((p for p in self.staging.iterdir() if p.is_file()),
                        key=lambda p: (p.name in LAST, LAST.index(p.name) if p.name in LAST else 0, p.name))
        previous = self._previous_files()
        written = []
        for p in staged:
            os.replace(p, self.out / p.name)
            written.append(self.out / p.name)
        names = {p.name for p in written}
        for stale in previous - names:
            with _suppress():
                (self.out / stale).unlink()
        write_text_atomic(self.out / MANIFEST, json.dumps({"files": sorted(names)}, indent=1) + "\n")
        self._finish()
        return written

    def abort(self) -> None:
        """Remove the staging folder; the folder's previous contents stay as they were."""
        self._finish()

    def _finish(self) -> None:
        if self.staging is not None:
            shutil.rmtree(self.staging, ignore_errors=True)
            self.staging = None
        self._unlock()
        if self in _ACTIVE:
            _ACTIVE.remove(self)

    def __enter__(self) -> "OutputTransaction":
        self.begin()
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if self.staging is not None:
            if exc_type is None:
                self.commit()
            else:
                self.abort()


def abort_all() -> None:
    """Abort every transaction still open (the command line calls this on errors and signals)."""
    for tx in list(_ACTIVE):
        tx.abort()


atexit.register(abort_all)
