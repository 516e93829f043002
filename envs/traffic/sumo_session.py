"""The libsumo life cycle: finding SUMO, one simulation per process, start / load / close.

libsumo runs SUMO inside the Python process. It holds exactly **one** simulation per process: a second
``libsumo.start`` silently replaces the first (time back to 0, no vehicles; REFERENCE.md section 6), and it is not
thread-safe. :class:`SumoSession` therefore keeps a process-wide guard and raises :class:`SumoInstanceError` when a
second session is started in the same process while the first is open. Parallel environments need one process per
environment: ``gymnasium.vector.AsyncVectorEnv`` or SB3's ``SubprocVecEnv`` (both work, see
``tests/test_sumo_env.py``); ``SyncVectorEnv`` / ``DummyVecEnv`` with more than one SUMO env do not.

The guard is keyed by the process id, so a child forked from a process that holds a session starts its own (the
parent's simulation memory is copied by ``fork`` and is replaced cleanly by the child's ``start``).

Binary discovery (:func:`find_sumo`): an explicit ``sumo_home`` / ``sumo_binary`` wins, then the ``eclipse-sumo``
wheel (``sumo.SUMO_HOME``), then the ``SUMO_HOME`` environment variable; anything missing raises
:class:`SumoNotFoundError` naming what was tried.
"""

from __future__ import annotations

import contextlib
import io
import os
import shutil
from collections.abc import Sequence
from dataclasses import dataclass
from types import ModuleType

__all__ = [
    "SumoInstanceError",
    "SumoNotFoundError",
    "SumoPaths",
    "SumoSession",
    "find_sumo",
    "import_libsumo",
]


class SumoNotFoundError(FileNotFoundError):
    """SUMO (the ``sumo`` / ``netconvert`` binaries or libsumo) could not be found."""


class SumoInstanceError(RuntimeError):
    """A second libsumo simulation was requested in a process that already runs one."""


@dataclass(frozen=True)
class SumoPaths:
    """Where SUMO lives.

    :param sumo_home: the SUMO installation root (contains ``bin/`` and ``data/``)
    :param sumo_binary: the ``sumo`` executable (libsumo only uses it as ``argv[0]``, netconvert sits beside it)
    :param netconvert: the ``netconvert`` executable used to build networks
    """

    sumo_home: str
    sumo_binary: str
    netconvert: str


def _exe(folder: str, name: str) -> str | None:
    for cand in (os.path.join(folder, name), os.path.join(folder, name + ".exe")):
        if os.path.isfile(cand) and os.access(cand, os.X_OK):
            return cand
    return None


def find_sumo(sumo_home: str | None = None, sumo_binary: str | None = None) -> SumoPaths:
    """Locate SUMO's installation and binaries.

    :param sumo_home: explicit SUMO root; ``None`` = the eclipse-sumo wheel, then ``$SUMO_HOME``
    :param sumo_binary: explicit path of the ``sumo`` executable; ``None`` = ``<sumo_home>/bin/sumo``
    :return: the resolved paths
    :raises SumoNotFoundError: if no installation, ``sumo`` or ``netconvert`` binary is found (names what was tried)
    """
    tried: list[str] = []
    homes: list[str] = []
    if sumo_home is not None:
        homes.append(str(sumo_home))
        tried.append(f"config sumo_home={sumo_home!r}")
    else:
        try:
            import sumo as _sumo_wheel  # the eclipse-sumo wheel

            if hasattr(_sumo_wheel, "SUMO_HOME"):
                homes.append(str(_sumo_wheel.SUMO_HOME))
                tried.append(f"eclipse-sumo wheel ({_sumo_wheel.SUMO_HOME})")
        except ImportError:
            tried.append("eclipse-sumo wheel (not installed)")
        env_home = os.environ.get("SUMO_HOME")
        if env_home:
            homes.append(env_home)
            tried.append(f"$SUMO_HOME={env_home!r}")
        else:
            tried.append("$SUMO_HOME (unset)")
    home = next((h for h in homes if os.path.isdir(h)), None)
    if home is None:
        raise SumoNotFoundError(
            "SUMO installation not found; tried " + ", ".join(tried) + ". Install it with `pip install eclipse-sumo libsumo` "
            "or set the env config key sumo.sumo_home to the SUMO root folder."
        )
    binary = sumo_binary if sumo_binary is not None else (_exe(os.path.join(home, "bin"), "sumo") or shutil.which("sumo"))
    if binary is None or not os.path.isfile(binary):
        raise SumoNotFoundError(
            f"SUMO binary not found (config sumo.sumo_binary={sumo_binary!r}, looked in {os.path.join(home, 'bin')} and PATH)."
        )
    netconvert = _exe(os.path.dirname(os.path.abspath(binary)), "netconvert") or _exe(os.path.join(home, "bin"), "netconvert")
    if netconvert is None:
        raise SumoNotFoundError(f"netconvert not found beside {binary!r} nor in {os.path.join(home, 'bin')}.")
    return SumoPaths(sumo_home=home, sumo_binary=binary, netconvert=netconvert)


def import_libsumo() -> ModuleType:
    """Import libsumo, swallowing its import-time pyarrow version banner (printed on stdout, harmless here).

    :raises SumoNotFoundError: if libsumo is not installed
    """
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            import libsumo
    except ImportError as exc:  # pragma: no cover - depends on the installation
        raise SumoNotFoundError("libsumo is not installed (`pip install libsumo`); edsac/SumoHighway-v0 needs it.") from exc
    return libsumo


# Process-wide guard: (pid, id of the owning SumoSession) of the simulation libsumo currently holds.
_OWNER: tuple[int, int] | None = None


class SumoSession:
    """One libsumo simulation, with a one-instance-per-process guard.

    ``start`` launches the simulation (or, when this session already runs one, reloads it with new arguments through
    ``libsumo.load``, which is what resets use: ~10-30 ms, no new process); ``close`` ends it. A session that had a fatal
    error can be restarted with ``restart``.

    :param paths: where SUMO lives (see :func:`find_sumo`)
    """

    paths: SumoPaths
    libsumo: ModuleType
    running: bool

    def __init__(self, paths: SumoPaths) -> None:
        self.paths = paths
        self.libsumo = import_libsumo()
        self.running = False

    @staticmethod
    def active_in_process() -> bool:
        """Whether some session of this process currently holds the libsumo simulation."""
        return _OWNER is not None and _OWNER[0] == os.getpid()

    def owns_simulation(self) -> bool:
        """Whether this session holds the process's libsumo simulation."""
        return _OWNER == (os.getpid(), id(self))

    def start(self, args: Sequence[str]) -> None:
        """Start (or reload) the simulation with SUMO command-line ``args`` (without the binary).

        :param args: SUMO options, e.g. ``["-n", net, "--step-length", "0.1", "--seed", "7"]``
        :raises SumoInstanceError: if another session of this process holds the libsumo simulation
        """
        global _OWNER
        if self.active_in_process() and not self.owns_simulation():
            raise SumoInstanceError(
                "libsumo runs one simulation per process and another SUMO env in this process already holds it. "
                "Close that env first, or run each SUMO env in its own process (gymnasium AsyncVectorEnv or "
                "stable_baselines3 SubprocVecEnv; not SyncVectorEnv/DummyVecEnv)."
            )
        if self.running and self.owns_simulation():
            try:
                self.libsumo.load(list(args))
                return
            except (self.libsumo.FatalTraCIError, self.libsumo.TraCIException):  # it died under us: start afresh
                self.running = False
        self.libsumo.start([self.paths.sumo_binary, *args])
        self.running = True
        _OWNER = (os.getpid(), id(self))

    def restart(self, args: Sequence[str]) -> None:
        """Close whatever is left of the simulation and start a fresh one (after a fault).

        :param args: SUMO options as for :meth:`start`
        """
        self.close()
        self.start(args)

    def close(self) -> None:
        """End the simulation if this session holds it (idempotent, never raises)."""
        global _OWNER
        if self.owns_simulation():
            with contextlib.suppress(Exception):
                self.libsumo.close()
            _OWNER = None
        self.running = False
