"""The SUMO life cycle: finding SUMO, libsumo or TraCI per simulation, start / load / close.

libsumo runs SUMO inside the Python process, the fast route, but holds exactly **one** simulation per process: a
second ``libsumo.start`` silently replaces the first (time back to 0, no vehicles), and it is not thread-safe.
:class:`SumoSession` therefore keeps a process-wide guard: the first session started in a process takes libsumo,
every further session started while libsumo is held runs its own ``sumo`` subprocess through TraCI (the ``traci``
package: a socket connection, :class:`TraciHandle`) with the same options, so it simulates the same episode for the
same seed. TraCI costs a socket round trip per call (measured in BENCHMARKS.md); once the libsumo session is closed, the
next session started takes libsumo again. So a training env plus an ``EvalCallback`` env, or a notebook's second env,
work in one process, and so do ``SyncVectorEnv`` / ``DummyVecEnv`` with several SUMO envs (all but one on TraCI);
``AsyncVectorEnv`` / ``SubprocVecEnv`` (one process, hence libsumo, per env) stay the fast way to run several.
:class:`SumoInstanceError` is raised only when a second simulation is needed and ``traci`` is not installed.

Both routes look alike to the caller: :attr:`SumoSession.libsumo` is the libsumo module or the session's
:class:`TraciHandle`, which has the same attributes (``vehicle``, ``simulation``, ``simulationStep``, ``load``,
``start``, ``close``, ``TraCIException``, ``FatalTraCIError``, ...), so the backend's code and its ``except
(lib.TraCIException, lib.FatalTraCIError)`` clauses are the same for both.

The guard is keyed by the process id, so a child forked from a process that holds a session starts its own (the
parent's simulation memory is copied by ``fork`` and is replaced cleanly by the child's ``start``; a forked copy of a
TraCI session never talks to, closes or waits for the parent's ``sumo`` process).

Binary discovery (:func:`find_sumo`): an explicit ``sumo_home`` / ``sumo_binary`` wins, then the ``eclipse-sumo``
wheel (``sumo.SUMO_HOME``), then the ``SUMO_HOME`` environment variable; anything missing raises
:class:`SumoNotFoundError` naming what was tried.
"""

from __future__ import annotations

import contextlib
import io
import os
import shutil
import subprocess
import weakref
from collections.abc import Sequence
from dataclasses import dataclass
from types import ModuleType
from typing import Any

__all__ = [
    "SumoInstanceError",
    "SumoNotFoundError",
    "SumoPaths",
    "SumoSession",
    "TraciHandle",
    "find_sumo",
    "import_libsumo",
    "import_traci",
]


class SumoNotFoundError(FileNotFoundError):
    """SUMO (the ``sumo`` / ``netconvert`` binaries or libsumo) could not be found."""


class SumoInstanceError(RuntimeError):
    """A second simulation was requested in a process whose libsumo is taken, and ``traci`` is not installed."""


@dataclass(frozen=True)
class SumoPaths:
    """Where SUMO lives.

    :param sumo_home: the SUMO installation root (contains ``bin/`` and ``data/``)
    :param sumo_binary: the ``sumo`` executable (libsumo uses it as ``argv[0]``, TraCI runs it; netconvert sits beside it)
    :param netconvert: the ``netconvert`` executable used to build networks
    """

    sumo_home: str
    sumo_binary: str
    netconvert: str


def _exe(folder: str, name: str) -> str | None:
    """Path of the executable ``name`` in ``folder``, or ``None``.

    :param folder: folder to look in
    :param name: executable name (``.exe`` tried too)
    """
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
            # Optional here (SUMO may come from $SUMO_HOME instead), so imported only where the wheel is looked for.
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
            # Function level: heavy, prints a banner at import, and only the SUMO env needs it (not the numpy env).
            import libsumo
    except ImportError as exc:  # pragma: no cover - depends on the installation
        raise SumoNotFoundError("libsumo is not installed (`pip install libsumo`); edsac/SumoHighway-v0 needs it.") from exc
    return libsumo


def import_traci() -> ModuleType:
    """Import the ``traci`` package, the TraCI client that runs the simulations of a process beyond libsumo's one.

    :raises SumoInstanceError: if traci is not installed (a process can then run only libsumo's one simulation)
    """
    try:
        # Function level: only needed for a process's second and further SUMO simulations.
        import traci
    except ImportError as exc:  # pragma: no cover - depends on the installation
        raise SumoInstanceError(
            "libsumo runs one simulation per process and another SUMO env in this process already holds it; a further "
            "one runs through TraCI, which needs the traci package (`pip install traci`). Or close that env first, or "
            "run each SUMO env in its own process (gymnasium AsyncVectorEnv or stable_baselines3 SubprocVecEnv)."
        ) from exc
    return traci


#: Seconds between attempts to connect to a starting ``sumo``, and the most seconds to wait for it to listen.
_CONNECT_WAIT_S, _CONNECT_TIMEOUT_S = 0.02, 60.0
#: Seconds a closed ``sumo`` gets to exit before it is killed.
_EXIT_TIMEOUT_S = 10.0


def _end_sumo_process(conn: Any, proc: subprocess.Popen | None, pid: int) -> None:
    """Close a TraCI connection and reap its ``sumo`` process (never raises).

    In a process other than ``pid`` (a forked child holding a copy) only the copied socket is dropped: the parent's
    ``sumo`` is neither told to close nor waited for.

    :param conn: the ``traci.connection.Connection`` (or ``None``)
    :param proc: the ``sumo`` process (or ``None``)
    :param pid: the id of the process that started ``sumo``
    """
    mine = os.getpid() == pid
    if conn is not None:
        if mine:
            with contextlib.suppress(Exception):
                conn.close(wait=False)  # asks SUMO to end; raises if it is already gone
        sock = getattr(conn, "_socket", None)
        if sock is not None:
            with contextlib.suppress(Exception):
                sock.close()
            conn._socket = None
    if proc is not None and mine:
        with contextlib.suppress(Exception):
            try:
                proc.wait(timeout=_EXIT_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


class TraciHandle:
    """A ``sumo`` subprocess and its TraCI connection behind libsumo's module API (see the module docstring).

    ``start(cmd)`` launches ``cmd`` with ``--remote-port`` added (stdout discarded, stderr shown, as libsumo's) and
    connects; every other attribute (``vehicle``, ``simulation``, ``lane``, ``simulationStep``, ``load``, ...) is the
    connection's; ``close()`` ends the connection and reaps the process (also done when the handle is garbage
    collected or the interpreter exits). ``TraCIException`` / ``FatalTraCIError`` are the classes traci's connection
    raises (``traci.connection``'s; once libsumo is imported, ``traci.exceptions.TraCIException`` names libsumo's
    class instead); a lost socket (``OSError``) is raised as ``FatalTraCIError``, as libsumo reports a dead simulation.

    :param traci: the imported ``traci`` package (see :func:`import_traci`)
    """

    def __init__(self, traci: ModuleType) -> None:
        self._traci = traci
        self.TraCIException: type[Exception] = traci.connection.TraCIException
        self.FatalTraCIError: type[Exception] = traci.connection.FatalTraCIError
        self._conn: Any = None
        self._proc: subprocess.Popen | None = None
        self._finalizer: weakref.finalize | None = None
        self._cached: list[str] = []

    @property
    def process(self) -> subprocess.Popen | None:
        """The running ``sumo`` process (``None`` when closed)."""
        return self._proc

    def start(self, cmd: Sequence[str]) -> None:
        """Launch ``sumo`` and connect to it (replacing a simulation this handle still runs, as ``libsumo.start``).

        :param cmd: the binary then its options, e.g. ``[sumo, "-n", net, "--seed", "7"]``
        :raises FatalTraCIError: if ``sumo`` exits or does not listen within 60 s (its own message is on stderr)
        """
        self.close()
        traci = self._traci
        cmd = [str(c) for c in cmd]
        port = traci.getFreeSocketPort()
        if port is None:
            raise self.FatalTraCIError("no free local TCP port for a TraCI connection to SUMO")
        proc = subprocess.Popen([*cmd, "--remote-port", str(port)], stdout=subprocess.DEVNULL)
        try:
            with contextlib.redirect_stdout(io.StringIO()):  # traci prints every connection retry
                conn = traci.connect(
                    port,
                    numRetries=int(_CONNECT_TIMEOUT_S / _CONNECT_WAIT_S),
                    host="localhost",
                    proc=proc,
                    waitBetweenRetries=_CONNECT_WAIT_S,
                )
        except Exception as exc:
            if proc.poll() is None:
                proc.kill()
            proc.wait()
            raise self.FatalTraCIError(
                f"SUMO did not start for TraCI (exit code {proc.returncode}, port {port}, command {' '.join(cmd)!r}): {exc}"
            ) from exc
        inner, fatal = conn._sendExact, self.FatalTraCIError

        def send_exact() -> Any:  # every TraCI command goes through here
            """traci's command sender, with a lost socket raised as ``FatalTraCIError``."""
            try:
                return inner()
            except OSError as err:
                raise fatal(f"lost the TraCI connection to SUMO: {err}") from err

        conn._sendExact = send_exact
        self._conn, self._proc = conn, proc
        self._finalizer = weakref.finalize(self, _end_sumo_process, conn, proc, os.getpid())

    def close(self) -> None:
        """End the connection and reap ``sumo`` (idempotent, never raises)."""
        finalizer = self._finalizer
        for name in self._cached:
            self.__dict__.pop(name, None)
        self._cached = []
        self._conn, self._proc, self._finalizer = None, None, None
        if finalizer is not None:
            finalizer()

    def __getattr__(self, name: str) -> Any:
        """traci's attribute ``name`` (its domains and functions), as libsumo's.

        :param name: attribute of traci
        """
        if name.startswith("_"):
            raise AttributeError(name)
        conn = self.__dict__.get("_conn")
        if conn is None:
            raise self.FatalTraCIError(f"not connected to SUMO (the TraCI session is closed), cannot use {name!r}")
        value = getattr(conn, name)
        self.__dict__[name] = value  # cached (the next lookup skips __getattr__) until the connection changes
        self._cached.append(name)
        return value


# Process-wide guard: (pid, id of the owning SumoSession) of the simulation libsumo currently holds.
_OWNER: tuple[int, int] | None = None

LIBSUMO, TRACI = "libsumo", "traci"


class SumoSession:
    """One SUMO simulation: in-process libsumo when this process's libsumo is free, else a TraCI subprocess.

    ``start`` launches the simulation (or, when this session already runs one, reloads it with new arguments through
    ``load``, which is what resets use: no new process, ~10-30 ms on libsumo); ``close`` ends it. A session that had a
    fatal error can be restarted with ``restart``, on the same route as before. :attr:`api` says which route a
    session runs (or its next ``start`` takes), :attr:`libsumo` is that route's API.

    :param paths: where SUMO lives (see :func:`find_sumo`)
    """

    paths: SumoPaths
    running: bool

    def __init__(self, paths: SumoPaths) -> None:
        self.paths = paths
        self._libsumo = import_libsumo()
        self._traci: TraciHandle | None = None
        self._api: str | None = None  # the route of the running (or faulted, to be restarted) simulation
        self._lib: Any = self._libsumo
        self.running = False

    @staticmethod
    def active_in_process() -> bool:
        """Whether some session of this process currently holds the libsumo simulation."""
        return _OWNER is not None and _OWNER[0] == os.getpid()

    def owns_simulation(self) -> bool:
        """Whether this session holds the process's libsumo simulation."""
        return _OWNER == (os.getpid(), id(self))

    @property
    def api(self) -> str:
        """``"libsumo"`` or ``"traci"``: the route of this session's simulation, or the one its next ``start`` takes.

        A fresh (or closed) session takes libsumo when no other session of this process holds it, else TraCI; a
        running or restarted one keeps its route.
        """
        if self._api == TRACI or (self.active_in_process() and not self.owns_simulation()):
            return TRACI
        return LIBSUMO

    @property
    def libsumo(self) -> Any:
        """The simulation's API: the libsumo module or this session's :class:`TraciHandle` (same attribute names).

        Before a ``start``, the object the next ``start`` uses (so it can be fetched first, as the backend does).
        """
        if self.running:
            return self._lib
        return self._libsumo if self.api == LIBSUMO else self._traci_handle()

    def _traci_handle(self) -> TraciHandle:
        """The TraCI handle of this session (created on first use)."""
        if self._traci is None:
            self._traci = TraciHandle(import_traci())
        return self._traci

    def start(self, args: Sequence[str]) -> None:
        """Start (or reload) the simulation with SUMO command-line ``args`` (without the binary).

        :param args: SUMO options, e.g. ``["-n", net, "--step-length", "0.1", "--seed", "7"]``
        :raises SumoInstanceError: if libsumo is held by another session of this process and traci is not installed
        """
        global _OWNER
        if self.running:
            lib = self._lib
            try:
                lib.load(list(args))
                return
            except (lib.FatalTraCIError, lib.TraCIException):  # it died under us: start afresh (same route)
                self._shutdown()
        api = self.api
        if api == LIBSUMO:
            self._libsumo.start([self.paths.sumo_binary, *args])
            _OWNER = (os.getpid(), id(self))
            self._lib = self._libsumo
        else:
            handle = self._traci_handle()
            handle.start([self.paths.sumo_binary, *args])
            self._lib = handle
        self._api = api
        self.running = True

    def restart(self, args: Sequence[str]) -> None:
        """Close whatever is left of the simulation and start a fresh one on the same route (after a fault).

        :param args: SUMO options as for :meth:`start`
        """
        self._shutdown()
        self.start(args)

    def _shutdown(self) -> None:
        """End the simulation (libsumo's if this session holds it, the TraCI subprocess if any); keeps the route."""
        global _OWNER
        if self.owns_simulation():
            with contextlib.suppress(Exception):
                self._libsumo.close()
            _OWNER = None
        if self._traci is not None:
            self._traci.close()
        self.running = False

    def close(self) -> None:
        """End the simulation and free what it holds: libsumo, or the ``sumo`` subprocess (idempotent, never raises)."""
        self._shutdown()
        self._api = None
