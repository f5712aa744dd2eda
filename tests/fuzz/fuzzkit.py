"""The frame of rocky7's own fuzz suite: run the real CLI on hostile input and judge what it did.

Every fuzz test in tests/fuzz/ asserts the same four things of each case (issue 14):

* the exit code is 0, 1 or 2 (never a crash code, never a signal);
* no Python traceback in stdout or stderr;
* no hang: the case ends within a timeout (the child is killed past it);
* peak memory under a stated bound (:data:`PEAK_RSS_MB`, the child's own peak: ``VmHWM`` of its
  ``/proc/self/status``; the child also runs under ``RLIMIT_AS`` = :data:`ADDRESS_SPACE_MB` so runaway
  growth stops early).  Not the ``ru_maxrss`` that ``wait4`` reports: Linux counts in it the memory the
  child shared with its parent at the fork, so a child of a pytest process grown to 1.2 GB by earlier
  tests (as under pytest-xdist) "peaked" at 1.2 GB whatever it did itself.

Two ways to run the CLI:

* :func:`run_cli` — one case, one child process (``python -c 'rocky7.cli.main()'``), exactly what a
  user's shell gets.  About 0.3–1 s a case (the interpreter and imports).
* :func:`run_cli_many` — many cases in one child process that calls ``rocky7.cli.main(argv)`` for each
  in turn, with its own stdout/stderr buffers and a per-case ``SIGALRM`` timeout.  Imports are paid once,
  so hundreds of cases cost seconds.  Its memory figure is the child's peak so far (an upper bound for
  the case).

Case counts: a test asks :func:`fuzz_cases` for its count with its small default; ``ROCKY7_FUZZ_CASES=N``
(``make fuzz`` sets it) raises every test to at least N.  Random draws come from :func:`fuzz_rng`
(seeded from ``ROCKY7_FUZZ_SEED``, default 0, and the test's name): a failing case is reproduced by its seed.

This module is importable from any test below tests/ as ``from fuzzkit import ...`` once
tests/fuzz/conftest.py is loaded (pytest puts tests/fuzz on ``sys.path``); tests/fuzz/README.md lists it.
"""

from __future__ import annotations

import json
import os
import resource
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

ROOT = Path(__file__).resolve().parents[2]

CASES_ENV = "ROCKY7_FUZZ_CASES"
SEED_ENV = "ROCKY7_FUZZ_SEED"

TIMEOUT_S = 30.0  # one case in its own child: past this it is a hang (imports included)
CASE_TIMEOUT_S = 10.0  # one case inside run_cli_many's child (imports already paid)
PEAK_RSS_MB = 1024  # stated bound on a case's peak resident memory (the CLI's imports take ~150-300 MB)
ADDRESS_SPACE_MB = 8192  # RLIMIT_AS of the child: a backstop that turns runaway growth into MemoryError
OK_CODES = (0, 1, 2)
TRACEBACK_MARK = "Traceback (most recent call last)"

# ---- case counts and random draws ---------------------------------------------------------------


def fuzz_cases(default: int) -> int:
    """How many cases a fuzz test runs: ``default`` in the normal suite, at least ``ROCKY7_FUZZ_CASES``
    when that is set (``make fuzz``)."""
    env = os.environ.get(CASES_ENV, "").strip()
    if not env:
        return default
    try:
        return max(default, int(env))
    except ValueError:
        raise ValueError(f"{CASES_ENV}={env!r} is not a whole number") from None


def large_run() -> bool:
    """True under ``make fuzz`` (``ROCKY7_FUZZ_CASES`` set)."""
    return bool(os.environ.get(CASES_ENV, "").strip())


def fuzz_seed() -> int:
    return int(os.environ.get(SEED_ENV, "0") or 0)


def fuzz_rng(name: str) -> np.random.Generator:
    """A generator seeded from ``ROCKY7_FUZZ_SEED`` and ``name`` (the test's name): reproducible, and
    different tests draw different cases."""
    return np.random.default_rng([fuzz_seed(), zlib.crc32(name.encode("utf-8"))])


def hypothesis_settings(default: int, **extra):
    """Hypothesis settings for a fuzz property: :func:`fuzz_cases` examples, no deadline, derandomized
    (reproducible) in the normal suite, random under ``make fuzz``."""
    from hypothesis import HealthCheck, settings

    return settings(max_examples=fuzz_cases(default), deadline=None, derandomize=not large_run(),
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture,
                                           HealthCheck.data_too_large, HealthCheck.filter_too_much],
                    database=None, **extra)


# ---- what a case did ------------------------------------------------------------------------------


@dataclass
class CliResult:
    args: list[str]
    returncode: int | None  # None: killed (timeout) or never run
    stdout: str
    stderr: str
    seconds: float
    peak_rss_mb: float
    timed_out: bool = False
    crashed: str = ""  # run_cli_many: an exception that escaped rocky7.cli.main (its traceback is in stderr)

    @property
    def output(self) -> str:
        return self.stdout + self.stderr

    def describe(self, tail: int = 1500) -> str:
        out = self.output
        if len(out) > tail:
            out = "…" + out[-tail:]
        return (f"rocky7 {' '.join(map(repr, self.args))}: exit {self.returncode}, {self.seconds:.2f} s, "
                f"peak {self.peak_rss_mb:.0f} MB{', TIMED OUT' if self.timed_out else ''}\n{out}")


def problems(r: CliResult, *, codes: Sequence[int] = OK_CODES, peak_rss_mb: float = PEAK_RSS_MB) -> list[str]:
    """What is wrong with a case's result (empty: it behaved)."""
    bad = []
    if r.timed_out:
        bad.append("hang: killed at the timeout")
    elif r.returncode not in codes:
        bad.append(f"exit code {r.returncode} (allowed: {', '.join(map(str, codes))})")
    if TRACEBACK_MARK in r.output or r.crashed:
        bad.append("a traceback in the output")
    if "MemoryError" in r.output or "RecursionError" in r.output:
        bad.append("MemoryError/RecursionError in the output")
    if r.peak_rss_mb > peak_rss_mb:
        bad.append(f"peak memory {r.peak_rss_mb:.0f} MB over the bound of {peak_rss_mb:.0f} MB")
    return bad


def assert_clean(r: CliResult, *, codes: Sequence[int] = OK_CODES, peak_rss_mb: float = PEAK_RSS_MB,
                 note: str = "") -> CliResult:
    """Fail the test unless the case exited 0/1/2 (or ``codes``), printed no traceback, did not hang and
    stayed under the memory bound.  Returns ``r`` for further asserts."""
    bad = problems(r, codes=codes, peak_rss_mb=peak_rss_mb)
    if bad:
        raise AssertionError(f"{'; '.join(bad)}{' [' + note + ']' if note else ''}\n{r.describe()}")
    return r


def assert_all_clean(results: Iterable[CliResult], *, codes: Sequence[int] = OK_CODES,
                     peak_rss_mb: float = PEAK_RSS_MB, note: str = "") -> None:
    """:func:`assert_clean` over many cases, reporting every bad one (up to 5) at once."""
    failures = []
    for r in results:
        bad = problems(r, codes=codes, peak_rss_mb=peak_rss_mb)
        if bad:
            failures.append(f"- {'; '.join(bad)}\n{r.describe(600)}")
    if failures:
        head = f"{len(failures)} bad case(s){' [' + note + ']' if note else ''} (seed {SEED_ENV}={fuzz_seed()}):\n"
        raise AssertionError(head + "\n".join(failures[:5]))


# ---- running the CLI ------------------------------------------------------------------------------


def child_env(extra: dict[str, str] | None = None) -> dict[str, str]:
    """The environment of a CLI child: the test's, with the repository importable and the terrain
    cache off (as tests/conftest.py sets it for in-process tests)."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH", "")]))
    env.setdefault("ROCKY7_TERRAIN_CACHE", "off")
    env.setdefault("OPENBLAS_NUM_THREADS", "1")
    if extra:
        env.update(extra)
    return env


def _limits(address_space_mb: float, cpu_s: float):
    def apply() -> None:
        lim = int(address_space_mb * 2**20)
        resource.setrlimit(resource.RLIMIT_AS, (lim, lim))
        cpu = int(cpu_s) + 1
        resource.setrlimit(resource.RLIMIT_CPU, (cpu, cpu + 5))
        resource.setrlimit(resource.RLIMIT_CORE, (0, 0))

    return apply


def _run_child(cmd: list[str], *, cwd: Path | str | None, timeout: float, address_space_mb: float,
               stdin_bytes: bytes | None, env: dict[str, str] | None) -> tuple[int | None, bytes, bytes, float, float, bool]:
    """Run ``cmd``; returns (exit code or None when killed, stdout, stderr, seconds, peak RSS MB, timed out)."""
    t0 = time.perf_counter()
    p = subprocess.Popen(cmd, cwd=cwd, env=child_env(env), stdin=subprocess.PIPE if stdin_bytes is not None
                         else subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         preexec_fn=_limits(address_space_mb, timeout), start_new_session=True)
    chunks: dict[str, list[bytes]] = {"out": [], "err": []}

    def drain(stream, key: str) -> None:
        chunks[key].append(stream.read())

    readers = [threading.Thread(target=drain, args=(p.stdout, "out"), daemon=True),
               threading.Thread(target=drain, args=(p.stderr, "err"), daemon=True)]
    for t in readers:
        t.start()
    if stdin_bytes is not None:
        try:
            p.stdin.write(stdin_bytes)
            p.stdin.close()
        except BrokenPipeError:
            pass
    killed = threading.Event()

    def kill() -> None:
        killed.set()
        try:
            os.killpg(p.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass

    timer = threading.Timer(timeout, kill)
    timer.start()
    try:
        _, status, usage = os.wait4(p.pid, 0)
    finally:
        timer.cancel()
    p.returncode = os.waitstatus_to_exitcode(status)
    for t in readers:
        t.join(5)
    seconds = time.perf_counter() - t0
    peak = usage.ru_maxrss / 1024.0  # KiB on Linux
    code = None if killed.is_set() else p.returncode
    return code, b"".join(chunks["out"]), b"".join(chunks["err"]), seconds, peak, killed.is_set()


def run_cli(args: Sequence[str | os.PathLike], *, cwd: Path | str | None = None, timeout: float = TIMEOUT_S,
            address_space_mb: float = ADDRESS_SPACE_MB, stdin_bytes: bytes | None = None,
            env: dict[str, str] | None = None) -> CliResult:
    """``rocky7 ARGS`` in a child process of its own (cwd: the repository unless given)."""
    argv = [os.fspath(a) for a in args]
    cmd = [sys.executable, "-c", _ONE_CHILD, *argv]
    with tempfile.TemporaryDirectory(prefix="rocky7-fuzz-") as tmp:
        peak_path = Path(tmp) / "peak"
        code, out, err, seconds, peak, timed_out = _run_child(
            cmd, cwd=cwd or ROOT, timeout=timeout, address_space_mb=address_space_mb, stdin_bytes=stdin_bytes,
            env={**(env or {}), PEAK_FILE_ENV: str(peak_path)})
        try:  # the child's own peak; wait4's figure (an upper bound) when it was killed before writing it
            peak = float(peak_path.read_text(encoding="ascii"))
        except (OSError, ValueError):
            pass
    return CliResult(argv, code, out.decode("utf-8", "replace"), err.decode("utf-8", "replace"), seconds, peak,
                     timed_out)


# The children's own peak memory.  ``wait4``'s ``ru_maxrss`` would do but for one thing: Linux carries into a
# child's figure the parent's resident memory at the fork (measured: a 1.5 GB parent's `python -c pass`
# child "peaked" at 1.5 GB, its VmHWM 11 MB).  ``VmHWM`` is the high-water mark of the child's own address
# space since its exec.  Without /proc, ``ru_maxrss`` (an upper bound) is what there is.
_OWN_PEAK = r'''
def _own_peak_mb():
    try:
        with open("/proc/self/status", encoding="ascii") as status:
            for line in status:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024.0
    except (OSError, ValueError):
        pass
    import resource
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
'''

PEAK_FILE_ENV = "ROCKY7_FUZZ_PEAK_FILE"  # where run_cli's child writes its own peak [MB] as it ends

_ONE_CHILD = _OWN_PEAK + f'''
import os, sys
from rocky7.cli import main
try:
    code = main(sys.argv[1:])
finally:
    with open(os.environ["{PEAK_FILE_ENV}"], "w", encoding="ascii") as peak_file:
        peak_file.write(repr(_own_peak_mb()))
sys.exit(code)
'''

_MANY_CHILD = _OWN_PEAK + r'''
import io, json, signal, sys, time, traceback
from rocky7.cli import main
cases = json.loads(sys.stdin.read())
per_case = float(sys.argv[1])
out_path = sys.argv[2]

class Hang(BaseException):
    pass

def alarm(signum, frame):
    raise Hang()

signal.signal(signal.SIGALRM, alarm)
real_out, real_err = sys.stdout, sys.stderr
with open(out_path, "w", encoding="utf-8") as results:
    for argv in cases:
        o = io.TextIOWrapper(io.BytesIO(), encoding="utf-8", errors="replace", write_through=True)
        e = io.TextIOWrapper(io.BytesIO(), encoding="utf-8", errors="replace", write_through=True)
        sys.stdout, sys.stderr = o, e
        code, crashed, hung = None, "", False
        t0 = time.perf_counter()
        signal.setitimer(signal.ITIMER_REAL, per_case)
        try:
            try:
                code = main(argv)
            except SystemExit as ex:
                c = ex.code
                code = c if isinstance(c, int) else (0 if c is None else 1)
                if not isinstance(c, int) and c is not None:
                    print(c, file=sys.stderr)
            except Hang:
                hung = True
            except BaseException as ex:
                crashed = type(ex).__name__
                traceback.print_exc()
                code = 1
        except Hang:
            hung = True
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0)
        sys.stdout, sys.stderr = real_out, real_err
        seconds = time.perf_counter() - t0
        peak = _own_peak_mb()
        results.write(json.dumps({"code": code, "out": o.buffer.getvalue().decode("utf-8", "replace"),
                                  "err": e.buffer.getvalue().decode("utf-8", "replace"), "seconds": seconds,
                                  "peak": peak, "hung": hung, "crashed": crashed}) + "\n")
        results.flush()
'''


def run_cli_many(cases: Sequence[Sequence[str | os.PathLike]], *, cwd: Path | str | None = None,
                 case_timeout: float = CASE_TIMEOUT_S, total_timeout: float | None = None,
                 address_space_mb: float = ADDRESS_SPACE_MB, env: dict[str, str] | None = None) -> list[CliResult]:
    """Each of ``cases`` (argv lists, without ``rocky7``) run by ``rocky7.cli.main`` in one child process,
    in order.  A case past ``case_timeout`` is stopped (SIGALRM) and reported as a hang; if the whole
    child dies or passes ``total_timeout`` (default: cases × case_timeout + 30 s), the cases without a
    result are reported as hangs (``returncode`` None).  ``peak_rss_mb`` is the child's peak up to the end
    of that case."""
    argvs = [[os.fspath(a) for a in c] for c in cases]
    if not argvs:
        return []
    total = total_timeout if total_timeout is not None else len(argvs) * case_timeout + 30.0
    with tempfile.TemporaryDirectory(prefix="rocky7-fuzz-") as tmp:
        out_path = Path(tmp) / "results.jsonl"
        cmd = [sys.executable, "-c", _MANY_CHILD, str(case_timeout), str(out_path)]
        code, out, err, seconds, peak, timed_out = _run_child(
            cmd, cwd=cwd or ROOT, timeout=total, address_space_mb=address_space_mb,
            stdin_bytes=json.dumps(argvs).encode("utf-8"), env=env)
        rows = []
        if out_path.exists():
            for line in out_path.read_text(encoding="utf-8").splitlines():
                try:
                    rows.append(json.loads(line))
                except json.JSONDecodeError:  # the line being written when the child was killed
                    break
    results = []
    for i, argv in enumerate(argvs):
        if i < len(rows):
            r = rows[i]
            results.append(CliResult(argv, None if r["hung"] else r["code"], r["out"], r["err"], r["seconds"],
                                     r["peak"], timed_out=r["hung"], crashed=r["crashed"]))
        else:  # the child died or was killed on this case
            why = "killed at the total timeout" if timed_out else f"the child exited {code}"
            tail = err.decode("utf-8", "replace")[-2000:] if i == len(rows) else ""
            results.append(CliResult(argv, None, "", f"[{why} during this case]\n{tail}", 0.0, peak,
                                     timed_out=True))
    return results


# ---- hostile files ----------------------------------------------------------------------------------


def special_files(folder: Path, suffix: str = ".r7") -> dict[str, Path]:
    """Paths of every kind a file argument must survive, made in ``folder`` with names ending ``suffix``
    (so an extension check does not hide them):

    fifo (a named pipe nobody writes), socket (a bound Unix socket), dev_zero, dev_urandom, dev_null
    (symlinks named NAME+suffix to the devices), dev_zero_direct (``/dev/zero`` itself), symlink_loop
    (a -> b -> a), self_loop (a link to itself), dangling (a link to nothing), directory (a folder
    named like a file), empty (0 bytes), not_utf8 (Latin-1 bytes), nul (a NUL byte), sparse_huge (a
    sparse 200 MB file: st_size large, no disk used), unreadable (mode 000; root still reads it).
    """
    folder.mkdir(parents=True, exist_ok=True)
    out: dict[str, Path] = {}

    def p(name: str) -> Path:
        return folder / f"{name}{suffix}"

    fifo = p("fifo")
    os.mkfifo(fifo)
    out["fifo"] = fifo
    sock_path = p("socket")
    if len(os.fsencode(sock_path)) < 100:  # AF_UNIX paths are short
        s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        s.bind(os.fspath(sock_path))
        s.close()  # the socket file stays
        out["socket"] = sock_path
    for dev in ("zero", "urandom", "null"):
        link = p(f"dev_{dev}")
        link.symlink_to(f"/dev/{dev}")
        out[f"dev_{dev}"] = link
    out["dev_zero_direct"] = Path("/dev/zero")
    a, b = p("loop_a"), p("loop_b")
    a.symlink_to(b.name)
    b.symlink_to(a.name)
    out["symlink_loop"] = a
    selfl = p("self_loop")
    selfl.symlink_to(selfl.name)
    out["self_loop"] = selfl
    dangling = p("dangling")
    dangling.symlink_to(f"missing{suffix}")
    out["dangling"] = dangling
    d = p("directory")
    d.mkdir()
    out["directory"] = d
    empty = p("empty")
    empty.write_bytes(b"")
    out["empty"] = empty
    latin = p("not_utf8")
    latin.write_bytes("mission \"caf\xe9\"\n".encode("latin-1"))
    out["not_utf8"] = latin
    nul = p("nul")
    nul.write_bytes(b"mission \"t\"\n\x00\n")
    out["nul"] = nul
    sparse = p("sparse_huge")
    with open(sparse, "wb") as f:
        f.truncate(200 * 2**20)
    out["sparse_huge"] = sparse
    unreadable = p("unreadable")
    unreadable.write_bytes(b"mission \"t\"\n")
    unreadable.chmod(0)
    out["unreadable"] = unreadable
    return out


# ---- mutations ----------------------------------------------------------------------------------------

EXTREME_NUMBERS = (
    "1e999", "-1e999", "1e309", "1e308", "-1e308", "1.7976931348623157e308", "1e-320", "5e-324", "0", "-0",
    "0.0", "-1", "9007199254740993", "18446744073709551616", "99999999999999999999999999", "1" * 400,
    "0.000000001", "1e-9", "3.5", "nan", "inf", "-inf", "1e", ".5", "5.", "1_000", "0x10", "1e+30",
)
MARKUP = (
    "<script>alert(1)</script>", '"><img src=x onerror=alert(1)>', "</td></tr><tr><td>", "&amp;&lt;",
    "{{7*7}}", "${HOME}", "%s%n", "\u202e\u0000", "'; DROP TABLE runs; --",
)
PATH_TRICKS = (
    "../../../etc/passwd", "/etc/passwd", "/dev/zero", "/", "..", ".", "a/../../b", "~/x", "//", "\\..\\x",
    "x\x00y", "terrains/../../x", "C:\\x",
)


def random_bytes(rng: np.random.Generator, max_len: int = 4096) -> bytes:
    """Random bytes of a random length (0..max_len): noise, or printable ASCII, or UTF-8 text."""
    n = int(rng.integers(0, max_len + 1))
    kind = int(rng.integers(0, 3))
    if kind == 0:
        return rng.integers(0, 256, n, dtype=np.uint8).tobytes()
    if kind == 1:
        return rng.integers(9, 127, n, dtype=np.uint8).tobytes()
    chars = rng.integers(0, 0x3000, n)
    return "".join(chr(c) for c in chars if not 0xD800 <= c < 0xE000).encode("utf-8")


def mutate_text(text: str, rng: np.random.Generator, n_mutations: int | None = None,
                extra_tokens: Sequence[str] = ()) -> str:
    """``text`` after a few random edits: delete, duplicate or swap a slice or a line, insert a random
    character, an extreme number, markup or a path trick (or one of ``extra_tokens``), or replace a
    number in it by an extreme one."""
    import re

    tokens = list(EXTREME_NUMBERS) + list(MARKUP) + list(PATH_TRICKS) + list(extra_tokens)
    k = int(n_mutations if n_mutations is not None else rng.integers(1, 4))
    for _ in range(k):
        op = int(rng.integers(0, 8))
        n = len(text)
        i = int(rng.integers(0, n + 1))
        j = min(n, i + int(rng.integers(0, 40)))
        if op == 0:
            text = text[:i] + text[j:]
        elif op == 1:
            text = text[:j] + text[i:j] * int(rng.integers(1, 4)) + text[j:]
        elif op == 2:
            lines = text.split("\n")
            if len(lines) > 1:
                a, b = (int(x) for x in rng.integers(0, len(lines), 2))
                lines[a], lines[b] = lines[b], lines[a]
            text = "\n".join(lines)
        elif op == 3:
            text = text[:i] + chr(int(rng.integers(1, 0x2FFF))) + text[i:]
        elif op in (4, 5):
            nums = list(re.finditer(r"\d+(\.\d+)?([eE][-+]?\d+)?", text))
            if nums:
                m = nums[int(rng.integers(0, len(nums)))]
                text = text[:m.start()] + EXTREME_NUMBERS[int(rng.integers(0, len(EXTREME_NUMBERS)))] + text[m.end():]
        elif op == 6:
            text = text[:i] + tokens[int(rng.integers(0, len(tokens)))] + text[i:]
        else:
            lines = text.split("\n")
            a = int(rng.integers(0, len(lines)))
            lines.insert(a, lines[int(rng.integers(0, len(lines)))])
            text = "\n".join(lines)
    return text

