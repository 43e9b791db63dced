"""A flight's processes, forked from a server that has imported their programs once.

Starting ``qball-companion`` is 0.3 s of imports (numpy, scipy.linalg, pymavlink, the
core) and ``qball-sitl`` 0.15 s: as long as a 2 s flight's flying, paid again by every
mode of ``qball-ftc run`` and ``demo`` and by every run of a campaign. The first flight
of a command starts a launch server (``python -m companion.flights.launch``), which
imports both programs (:data:`PROGRAMS`, by name: they are run, not used) and then, for
each process asked of it, forks a child (~5 ms) that takes the stdin, stdout, stderr,
working folder and environment it was sent and runs the program's ``main(argv)`` with
the arguments its console script would have had (and the environment variables the
programs set when imported). The server reaps its children and sends each one's exit
status back on the child's own pipe, and with the pid a pidfd (Linux), so a
:class:`Child` is driven as :class:`subprocess.Popen` drives a process (a pid to pin,
signals that never reach another process that took the pid, an exit code). The server
ignores Ctrl-C (the children get it) and leaves when the command does (its socket
closes); a child outlives it, its exit code then lost (counted 1).
"""

from __future__ import annotations

import atexit
import contextlib
import gc
import importlib
import json
import os
import select
import signal
import socket
import struct
import subprocess
import sys
import threading
import time
import traceback
from typing import IO, Any, NoReturn

PROGRAMS = ("companion.cli.companion", "sitl.cli")  # imported once, in this order
BLAS_THREADS = "OPENBLAS_NUM_THREADS"  # 1 for every flight: 2 on 2 cores, 4-5x worse p99
MAX_REQUEST = 1 << 20
_STATUS = struct.Struct("<i")
_server_lock = threading.Lock()
_server: _Server | None = None


class LaunchError(OSError):
    """The launch server could not start a process; the message says why."""


class Child:
    """A process the server forked, as :class:`subprocess.Popen` (text pipes) offers one:
    ``pid``, ``stdin``, ``stdout``, ``stderr``, ``returncode``, :meth:`poll`,
    :meth:`wait`, :meth:`send_signal`, :meth:`terminate`, :meth:`kill`,
    :meth:`communicate`, and ``with`` (closing the pipes, waiting)."""

    def __init__(
        self,
        pid: int,
        pidfd: int | None,
        status_fd: int,
        stdin: IO[str] | None,
        stdout: IO[str],
        stderr: IO[str] | None,
    ) -> None:
        self.pid = pid
        self.stdin, self.stdout, self.stderr = stdin, stdout, stderr
        self.returncode: int | None = None
        self._pidfd = pidfd  # signals reach this process, never one that took its pid after it
        self._status: int | None = status_fd

    def poll(self) -> int | None:
        return self._collect(0.0)

    def wait(self, timeout: float | None = None) -> int:
        code = self._collect(timeout)
        if code is None:
            raise subprocess.TimeoutExpired(f"pid {self.pid}", timeout or 0.0)
        return code

    def _collect(self, timeout: float | None) -> int | None:
        """The exit code, once the server has sent it (waiting up to ``timeout``)."""
        if self.returncode is not None:
            return self.returncode
        deadline = None if timeout is None else time.monotonic() + timeout
        if self._status is not None:
            ready, _, _ = select.select([self._status], [], [], timeout)
            if not ready:
                return None
            data = os.read(self._status, _STATUS.size)
            os.close(self._status)
            self._status = None
            if len(data) == _STATUS.size:
                return self._ended(_STATUS.unpack(data)[0])
        # The server died first: the code is lost. The child has ended (counted a failure)
        # once its pidfd says so.
        if self._pidfd is not None:
            left = None if deadline is None else max(deadline - time.monotonic(), 0.0)
            ready, _, _ = select.select([self._pidfd], [], [], left)
            if not ready:
                return None
        return self._ended(1)

    def _ended(self, code: int) -> int:
        self.returncode = code
        if self._pidfd is not None:
            os.close(self._pidfd)
            self._pidfd = None
        return code

    def send_signal(self, sig: int) -> None:
        if self.poll() is not None:
            return
        with contextlib.suppress(ProcessLookupError):  # it ended meanwhile
            if self._pidfd is not None:
                signal.pidfd_send_signal(self._pidfd, sig)
            else:
                os.kill(self.pid, sig)

    def terminate(self) -> None:
        self.send_signal(signal.SIGTERM)

    def kill(self) -> None:
        self.send_signal(signal.SIGKILL)

    def communicate(self) -> tuple[str, str]:
        """What is left on stdout and stderr, once the child has ended."""
        out = self.stdout.read()
        err = self.stderr.read() if self.stderr is not None else ""
        self.wait()
        return out, err

    def __enter__(self) -> Child:
        return self

    def __exit__(self, *exc: object) -> None:
        """As :class:`subprocess.Popen`'s: our ends of the pipes closed, the child waited for."""
        for stream in (self.stdin, self.stdout, self.stderr):
            if stream is not None:
                with contextlib.suppress(OSError):  # stdin: a child gone takes no more
                    stream.close()
        self.wait()


def start(
    program: str,
    argv: list[str],
    *,
    stdin: bool = False,
    stderr_to_stdout: bool = False,
    pass_fd: tuple[int, int] | None = None,
) -> Child:
    """Run ``program``'s ``main(argv)`` (one of :data:`PROGRAMS`) in a child forked by
    the launch server, with pipes for stdout, stderr (or stdout's) and, if ``stdin``,
    stdin (else ``/dev/null``), in this folder and environment. ``pass_fd`` ``(fd,
    index)``: ``fd`` goes to the child too, and ``argv[index]`` becomes its number there."""
    if program not in PROGRAMS:
        raise ValueError(f"{program}: not one of the launch server's programs")
    return warm().start(program, argv, stdin, stderr_to_stdout, pass_fd)


def warm() -> _Server:
    """The launch server, started now (its imports) if it is not running yet."""
    with _server_lock:
        global _server
        if _server is None or not _server.alive():
            _server = _Server()
        return _server


def close() -> None:
    """Stop the launch server, if one runs, and wait for it: its children's resource use
    (``RUSAGE_CHILDREN``: memory, CPU) then counts as this process's, as it did when this
    process started them itself. A command calls it before it leaves without teardown."""
    with _server_lock:
        global _server
        if _server is not None:
            _server.close()
            _server = None


class _Server:
    """The command's side of the launch server: its process and its socket."""

    def __init__(self) -> None:
        ours, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        with theirs:
            self.proc = subprocess.Popen(
                [sys.executable, "-m", "companion.flights.launch", str(theirs.fileno())],
                pass_fds=(theirs.fileno(),),
                stdin=subprocess.DEVNULL,
                env=dict(os.environ, **{BLAS_THREADS: "1"}),
            )
        self.sock = ours
        self.lock = threading.Lock()
        atexit.register(self.close)

    def alive(self) -> bool:
        return self.proc.poll() is None

    def start(
        self,
        program: str,
        argv: list[str],
        stdin: bool,
        stderr_to_stdout: bool,
        pass_fd: tuple[int, int] | None,
    ) -> Child:
        ours: list[int] = []  # our ends of the child's pipes
        theirs: list[int] = []  # its ends, sent: [stdin], stdout, status, [stderr]

        def pipe(child_writes: bool) -> int:
            r, w = os.pipe()
            ours.append(r if child_writes else w)
            theirs.append(w if child_writes else r)
            return ours[-1]

        try:
            in_w = pipe(child_writes=False) if stdin else None
            out_r = pipe(child_writes=True)
            status_r = pipe(child_writes=True)
            err_r = None if stderr_to_stdout else pipe(child_writes=True)
            request = {
                "program": program,
                "argv": argv,
                "cwd": os.getcwd(),
                "env": dict(os.environ),
                "stdin": stdin,
                "stderr_to_stdout": stderr_to_stdout,
                "fd_arg": None if pass_fd is None else pass_fd[1],
            }
            fds = [*theirs, *([pass_fd[0]] if pass_fd is not None else [])]
            with self.lock:
                try:
                    socket.send_fds(self.sock, [json.dumps(request).encode()], fds)
                    msg, pidfds, _, _ = socket.recv_fds(self.sock, 4096, 1)
                except OSError:  # the server is gone: said below
                    self.close()
                    msg = b""
                except BaseException:
                    self.close()  # a reply left unread would answer the next request
                    raise
            reply = msg.decode()
            if not reply.isdigit():
                gone = f"it stopped before it started {program} (its own error, if any, is above)"
                raise LaunchError(f"launch server: {reply or gone}")
        except BaseException:
            for fd in ours:
                os.close(fd)
            raise
        finally:
            for fd in theirs:
                os.close(fd)
        return Child(
            int(reply),
            pidfds[0] if pidfds else None,
            status_r,
            None if in_w is None else os.fdopen(in_w, "w", encoding="utf-8"),
            os.fdopen(out_r, "r", encoding="utf-8"),
            None if err_r is None else os.fdopen(err_r, "r", encoding="utf-8"),
        )

    def close(self) -> None:
        """Close the socket (the server leaves) and wait for the server."""
        with contextlib.suppress(OSError):
            self.sock.close()
        with contextlib.suppress(subprocess.TimeoutExpired):
            self.proc.wait(timeout=5)


# ---- the server -----------------------------------------------------------------------


def serve(sock: socket.socket) -> None:
    """Import the programs, then fork one child per request until the socket closes."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is for the children
    before = dict(os.environ)
    for program in PROGRAMS:
        importlib.import_module(program)
    # What the programs set at import (MAVLINK20, ...): theirs in every child's environment.
    imported = {k: v for k, v in os.environ.items() if before.get(k) != v}
    gc.freeze()  # the children's collections leave what is imported alone (no copy of it)
    statuses: dict[int, int] = {}  # pid -> the write end of its status pipe

    def reap(signum: int = 0, frame: Any = None) -> None:
        while statuses:
            try:
                pid, status = os.waitpid(-1, os.WNOHANG)
            except ChildProcessError:
                return
            if pid == 0:
                return
            fd = statuses.pop(pid, None)
            if fd is not None:
                with contextlib.suppress(OSError):
                    os.write(fd, _STATUS.pack(os.waitstatus_to_exitcode(status)))
                os.close(fd)

    signal.signal(signal.SIGCHLD, reap)
    while True:
        msg, fds, _, _ = socket.recv_fds(sock, MAX_REQUEST, 8)
        if not msg:
            break  # the command is gone
        try:
            request = json.loads(msg)
            stdio, status_fd, passed = _split(request, fds)
        except (ValueError, KeyError, IndexError) as exc:
            for fd in fds:
                os.close(fd)
            sock.send(f"bad request ({exc})".encode())
            continue
        received = {fd for fd in (*stdio, passed) if fd is not None and fd >= 0}
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGCHLD})  # reap() finds the pid
        try:
            pid = os.fork()
        except OSError as exc:
            pid, reply = -1, f"fork failed ({exc.strerror})"
        if pid == 0:
            try:
                sock.close()
                for fd in [status_fd, *statuses.values()]:
                    os.close(fd)
                signal.signal(signal.SIGCHLD, signal.SIG_DFL)
                signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGCHLD})
                _child(request, stdio, passed, imported)
            finally:
                os._exit(1)  # never back into this loop
        for fd in received:
            os.close(fd)
        pidfds = []
        if pid > 0:
            statuses[pid], reply = status_fd, str(pid)
            with contextlib.suppress(AttributeError, OSError):  # Linux 5.3 and later
                pidfds.append(os.pidfd_open(pid))  # not reaped yet: SIGCHLD is blocked
        else:
            os.close(status_fd)
        socket.send_fds(sock, [reply.encode()], pidfds)
        for fd in pidfds:
            os.close(fd)
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGCHLD})
        reap()


def _split(request: dict[str, Any], fds: list[int]) -> tuple[list[int], int, int | None]:
    """The received fds as (stdin, stdout, stderr) (-1: none), the status pipe, the
    passed fd, in the order :meth:`_Server.start` sends them."""
    fds = list(fds)
    stdin = fds.pop(0) if request["stdin"] else -1
    stdout = fds.pop(0)
    status = fds.pop(0)
    stderr = stdout if request["stderr_to_stdout"] else fds.pop(0)
    passed = fds.pop(0) if request["fd_arg"] is not None else None
    return [stdin, stdout, stderr], status, passed


def _child(
    request: dict[str, Any], stdio: list[int], passed: int | None, imported: dict[str, str]
) -> NoReturn:
    """In the forked child: its pipes as fds 0-2, its folder and environment, then the
    program's ``main(argv)`` and out with its code, as its console script leaves."""
    code = 1
    try:
        signal.signal(signal.SIGINT, signal.default_int_handler)
        stdin = stdio[0] if stdio[0] >= 0 else os.open(os.devnull, os.O_RDONLY)
        for fd, target in ((stdin, 0), (stdio[1], 1), (stdio[2], 2)):
            os.dup2(fd, target)
        for fd in {stdin, *stdio[1:]} - {0, 1, 2}:
            os.close(fd)
        sys.stdin = open(0, encoding="utf-8", closefd=False)  # noqa: SIM115
        sys.stdout = open(1, "w", buffering=1, encoding="utf-8", closefd=False)  # noqa: SIM115
        sys.stderr = open(  # noqa: SIM115
            2, "w", buffering=1, encoding="utf-8", errors="backslashreplace", closefd=False
        )
        os.chdir(request["cwd"])
        os.environ.clear()
        os.environ.update({**request["env"], **imported, BLAS_THREADS: "1"})
        argv = list(request["argv"])
        if passed is not None:
            argv[request["fd_arg"]] = str(passed)
        sys.argv = [request["program"], *argv]
        code = importlib.import_module(request["program"]).main(argv)
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        if isinstance(exc.code, str):
            print(exc.code, file=sys.stderr)
    except BaseException:
        traceback.print_exc()
        code = 1
    finally:
        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(OSError, ValueError):
                stream.flush()
        os._exit(code if isinstance(code, int) else 1)


if __name__ == "__main__":
    serve(socket.socket(fileno=int(sys.argv[1])))
    os._exit(0)  # nothing to flush: no interpreter teardown for the command to wait for
