"""Import classic scheduling benchmarks as ``.spd`` models.

Two text formats are read:

* **Job shop** (:func:`import_jsp`), the OR-Library / ``JSPLIB`` format of ft06,
  la01, ...: a line ``n m`` (jobs, machines), then one line per job with ``m``
  pairs ``machine time``, machines numbered from 0.
* **Flexible job shop** (:func:`import_fjsp`), Brandimarte's ``.fjs`` format: a
  line ``n m [average machines per operation]``, then one line per job: the
  number of operations ``k`` and, per operation, the number ``c`` of machines
  that can run it followed by ``c`` pairs ``machine time``, machines numbered
  from 1.

Leading lines that do not start with a number are skipped (descriptions, the
OR-Library ``instance ft06`` and ``+++`` wrappers), and so are lines starting
with ``#`` and text after a ``#``. Reading stops at the first line not starting
with a number after the last job, so an instance cut out of a collection file
still reads. Anything else that does not fit (a wrong count, a non-integer, a
machine out of range, a truncated file) raises :class:`~spdl.diagnostics.SpdlError`
with one ``E801`` diagnostic at the offending token.

The encoding
------------

A processing time depends on the benchmark operation *and* the machine, while
a ``.spd`` duration is per (robot, operation). So every benchmark operation
gets an operation of its own, and the machines are robots with one ability
per operation they can run:

* benchmark job ``j``'s ``o``-th operation (both 1-based) is the spdl job
  ``j<j>_o<o>`` with the single plan ``plan { t<j>_<o> }`` and the type
  ``"job<j>"`` (so a Gantt chart colours it by benchmark job);
* machine ``i`` is the robot ``m<i>``, numbered as in the file (from 0 for a
  job shop, from 1 for a flexible job shop), with ``can t<j>_<o> = <time>;``
  for each operation it can run;
* each benchmark job is one chain ``precedence j1_o1 -> j1_o2 -> ...;``.

A plan operation without ``by`` may be done by any robot with the ability, so
the flexible routing is the choice of robot, with that robot's own time, and a
job-shop operation has exactly one capable robot. Nothing has a location or a
speed, so there is no travel; times are plain integers in ``s`` and the tick
is 1. A robot does one job at a time, so a schedule of the model is exactly a
schedule of the benchmark and the makespans agree. The output is in the
canonical layout of ``spdl fmt`` and loads without diagnostics.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

from spdl.diagnostics import Diagnostic, Span, SpdlError
from spdl.lang.parser import RESERVED
from spdl.lang.sources import read_source_file

__all__ = ["Instance", "import_file", "import_fjsp", "import_jsp", "read_fjsp", "read_jsp", "to_spd"]

CODE = "E801"
#: the longest processing time read: a benchmark's times are small integers, and ten digits
#: already overflow the integer backends' horizon (2^40 ticks) after a thousand operations
MAX_TIME = 10**9
#: machines and jobs one instance may declare (each becomes a robot or a line to read)
MAX_MACHINES = 10_000
MAX_JOBS = 1_000_000
_NUMBER = re.compile(r"[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?")
_INTEGER = re.compile(r"[+-]?\d+")
_WRAPPER = re.compile(r"[+=*~_\-\s]*")


@dataclass
class Instance:
    """A (flexible) job-shop instance: per job, per operation, the ``(machine, time)`` alternatives."""

    name: str
    kind: str  # "jsp" or "fjsp"
    #: machine labels as numbered in the file
    machines: list[int]
    jobs: list[list[list[tuple[int, int]]]]
    #: the file's description lines (comments and headers before the data)
    comments: list[str] = field(default_factory=list)

    @property
    def operations(self) -> int:
        return sum(len(job) for job in self.jobs)


@dataclass
class _Tok:
    text: str
    line: int
    column: int


class _Reader:
    """The content lines of a file as tokens, with positions for errors."""

    def __init__(self, text: str, filename: str):
        self.file = filename
        self.raw = text.splitlines()
        self.lines: list[tuple[int, list[_Tok], str]] = []
        for number, raw in enumerate(self.raw, start=1):
            body = raw.split("#", 1)[0]
            tokens = [_Tok(m.group(), number, m.start() + 1) for m in re.finditer(r"\S+", body)]
            if tokens:
                self.lines.append((number, tokens, body.rstrip()))
        self.comments: list[str] = []
        self.index = 0

    def error(self, message: str, line: int, column: int, length: int = 1) -> SpdlError:
        span = Span(self.file, line, column, line, column + max(1, length))
        return SpdlError([Diagnostic(CODE, message, span, help="see the format in the docstring of spdl.lang.importers")])

    def at(self, tok: _Tok, message: str) -> SpdlError:
        return self.error(message, tok.line, tok.column, len(tok.text))

    def after(self, line: tuple[int, list[_Tok], str], message: str) -> SpdlError:
        number, _, body = line
        return self.error(message, number, len(body) + 1)

    def end(self, message: str) -> SpdlError:
        """An error at the end of the last line with numbers (else of the file)."""
        if self.lines:
            return self.after(self.lines[-1], message)
        if self.raw:
            return self.error(message, len(self.raw), len(self.raw[-1].rstrip()) + 1)
        return self.error(message, 1, 1)

    def header(self, what: str) -> tuple[int, list[_Tok], str]:
        """Skip description lines up to the first line starting with a number."""
        while self.index < len(self.lines):
            line = self.lines[self.index]
            self.index += 1
            if _NUMBER.fullmatch(line[1][0].text):
                # what the file says about itself: comments and descriptions before the header
                for raw in self.raw[: line[0] - 1]:
                    note = raw.strip().lstrip("#").strip()
                    if note and not _WRAPPER.fullmatch(note):
                        self.comments.append(note)
                return line
        raise self.end(f"no `{what}` line: the file has no line starting with a number")

    def next_line(self) -> tuple[int, list[_Tok], str] | None:
        if self.index >= len(self.lines):
            return None
        self.index += 1
        return self.lines[self.index - 1]

    def integer(self, tok: _Tok, what: str, low: int | None = None, high: int | None = None,
                cap: int | None = None) -> int:
        """An integer token in ``low..high``; ``cap`` is a sanity limit said as such (no benchmark is near it)."""
        if not _INTEGER.fullmatch(tok.text):
            raise self.at(tok, f"expected an integer ({what}), found `{tok.text}`")
        limit = cap if cap is not None else high
        if len(tok.text) > 30:  # int() of a megabyte of digits is slow, and no count or time is that long
            raise self.at(tok, f"{what} has {len(tok.text):,} digits; " + (f"the limit is {limit:,}" if limit else "far too many"))
        value = int(tok.text)
        if cap is not None and value > cap:
            raise self.at(tok, f"{what} is {value:.3g}, far beyond any benchmark; the limit is {cap:,}")
        if low is not None and value < low or high is not None and value > high:
            if high is None:
                bound = f"at least {low}"
            elif low == high:
                bound = f"{low}"
            else:
                bound = f"between {low} and {high}"
            raise self.at(tok, f"{what} must be {bound}, found {value}")
        return value

    def trailing(self, jobs: int) -> None:
        """After the last job: more numeric lines mean the header's job count is wrong."""
        line = self.next_line()
        if line is not None and _NUMBER.fullmatch(line[1][0].text):
            raise self.at(line[1][0], f"more job lines than the {jobs} job{'s' * (jobs != 1)} the header declares")


class _Cursor:
    """The numbers of one line, taken one at a time."""

    def __init__(self, reader: _Reader, line: tuple[int, list[_Tok], str], early: str):
        self.reader, self.line, self.early = reader, line, early
        self.position = 0

    def peek(self) -> _Tok | None:
        tokens = self.line[1]
        return tokens[self.position] if self.position < len(tokens) else None

    def take(self, description: str, low: int | None = None, high: int | None = None, cap: int | None = None) -> int:
        tok = self.peek()
        if tok is None:
            raise self.reader.after(self.line, f"{self.early}: missing {description}")
        self.position += 1
        return self.reader.integer(tok, description, low, high, cap)


def _header(reader: _Reader, what: str, optional_third: bool) -> tuple[int, int]:
    line = reader.header(what)
    tokens = line[1]
    allowed = 3 if optional_third else 2
    if len(tokens) > allowed:
        raise reader.at(tokens[allowed], f"the header line must be `{what}`, found {len(tokens)} numbers")
    if len(tokens) < 2:
        raise reader.after(line, f"the header line must be `{what}`: the number of machines is missing")
    jobs = reader.integer(tokens[0], "the number of jobs", 1, cap=MAX_JOBS)
    machines = reader.integer(tokens[1], "the number of machines", 1, cap=MAX_MACHINES)
    if len(tokens) == 3 and not _NUMBER.fullmatch(tokens[2].text):
        raise reader.at(tokens[2], f"expected a number (the average machines per operation), found `{tokens[2].text}`")
    return jobs, machines


def _job_line(reader: _Reader, j: int, jobs: int, what: str) -> tuple[int, list[_Tok], str]:
    line = reader.next_line()
    if line is None:
        raise reader.end(f"the file ends after {j - 1} of {jobs} jobs (expected one line per job: {what})")
    if not _NUMBER.fullmatch(line[1][0].text):
        raise reader.at(line[1][0], f"expected the line of job {j} of {jobs} ({what}), found `{line[1][0].text}`")
    return line


def read_jsp(text: str, name: str = "jsp", filename: str | None = None) -> Instance:
    """Parse a job-shop instance (``n m``, then ``n`` lines of ``m`` pairs ``machine time``, machines from 0)."""
    reader = _Reader(text, filename or name)
    n, m = _header(reader, "<jobs> <machines>", optional_third=False)
    what = f"{m} pairs `machine time`"
    jobs = []
    for j in range(1, n + 1):
        line = _job_line(reader, j, n, what)
        tokens = line[1]
        if len(tokens) > 2 * m:
            raise reader.at(tokens[2 * m], f"job {j} has {len(tokens)} numbers, expected {2 * m} ({what})")
        operations = []
        for o in range(len(tokens) // 2):
            machine = reader.integer(tokens[2 * o], f"the machine of job {j}, operation {o + 1} (machines are 0 to {m - 1})", 0, m - 1)
            time = reader.integer(tokens[2 * o + 1], f"the time of job {j}, operation {o + 1}", 0, cap=MAX_TIME)
            operations.append([(machine, time)])
        if len(tokens) < 2 * m:
            if len(tokens) % 2:
                reader.integer(tokens[-1], f"the machine of job {j}, operation {len(tokens) // 2 + 1}")
            raise reader.after(line, f"job {j} has {len(tokens)} numbers, expected {2 * m} ({what})")
        jobs.append(operations)
    reader.trailing(n)
    return Instance(name, "jsp", list(range(m)), jobs, reader.comments)


def read_fjsp(text: str, name: str = "fjsp", filename: str | None = None) -> Instance:
    """Parse a Brandimarte ``.fjs`` flexible job-shop instance (machines from 1)."""
    reader = _Reader(text, filename or name)
    n, m = _header(reader, "<jobs> <machines> [<average machines per operation>]", optional_third=True)
    what = "`k`, then per operation `c` and c pairs `machine time`"
    jobs = []
    for j in range(1, n + 1):
        line = _job_line(reader, j, n, what)
        cursor = _Cursor(reader, line, f"the line of job {j} ends early")
        k = cursor.take(f"the number of operations of job {j}", 0)
        operations = []
        for o in range(1, k + 1):
            c = cursor.take(f"the number of machines of job {j}, operation {o}", 1, m)
            alternatives: list[tuple[int, int]] = []
            for _ in range(c):
                tok = cursor.peek()
                machine = cursor.take(f"a machine of job {j}, operation {o} (machines are 1 to {m})", 1, m)
                if any(machine == other for other, _ in alternatives):
                    assert tok is not None  # (take() read it)
                    raise reader.at(tok, f"machine {machine} is listed twice for job {j}, operation {o}")
                alternatives.append((machine, cursor.take(f"the time of job {j}, operation {o} on machine {machine}", 0, cap=MAX_TIME)))
            operations.append(alternatives)
        extra = cursor.peek()
        if extra is not None:
            raise reader.at(extra, f"job {j} has more numbers than its {k} operation{'s' * (k != 1)} need")
        jobs.append(operations)
    reader.trailing(n)
    return Instance(name, "fjsp", list(range(1, m + 1)), jobs, reader.comments)


def _identifier(name: str) -> str:
    """A model name the grammar accepts: other characters become `_`, a leading digit gets a prefix."""
    text = re.sub(r"[^A-Za-z0-9_]", "_", name) or "instance"
    if text[0].isdigit():
        text = "i" + text
    if text in RESERVED:
        text += "_"
    return text


def to_spd(instance: Instance, source: str | None = None) -> str:
    """The ``.spd`` text of an instance (see the module docstring for the encoding)."""
    title = "job-shop" if instance.kind == "jsp" else "flexible job-shop"
    jobs = instance.jobs
    out = [
        f"// Imported from the {title} benchmark {source or instance.name} by spdl.lang.importers:",
        f"// {len(jobs)} jobs, {len(instance.machines)} machines, {instance.operations} operations.",
    ]
    out += [f"// source: {line}" for line in instance.comments[:5] if line]
    out += [
        "// Job j's o-th operation is job `jj_oo` (type \"jobj\") running operation `tj_o`; machine i is robot `mi`",
        f"// (machines numbered from {instance.machines[0] if instance.machines else 0} as in the file).",
        f"model {_identifier(instance.name)} {{",
        "    unit time = s;",
        "}",
        "",
    ]
    for j, job in enumerate(jobs, start=1):
        if job:
            out.append("operation " + ", ".join(f"t{j}_{o}" for o in range(1, len(job) + 1)) + ";")
    out.append("")
    abilities: dict[int, list[str]] = {machine: [] for machine in instance.machines}
    for j, job in enumerate(jobs, start=1):
        for o, alternatives in enumerate(job, start=1):
            for machine, time in alternatives:
                abilities[machine].append(f"    can t{j}_{o} = {time};")
    for machine in instance.machines:
        if abilities[machine]:
            out += [f"robot m{machine} {{", *abilities[machine], "}"]
        else:
            out.append(f"robot m{machine} {{}}")
    out.append("")
    for j, job in enumerate(jobs, start=1):
        for o in range(1, len(job) + 1):
            out += [f"job j{j}_o{o} {{", f'    type = "job{j}";', f"    plan {{ t{j}_{o} }}", "}"]
    chains = [" -> ".join(f"j{j}_o{o}" for o in range(1, len(job) + 1)) for j, job in enumerate(jobs, start=1) if len(job) > 1]
    if chains:
        out.append("")
        out += [f"precedence {chain};" for chain in chains]
    return "\n".join(out) + "\n"


def import_jsp(text: str, name: str, filename: str | None = None) -> str:
    """A job-shop benchmark (OR-Library format) as ``.spd`` text; ``filename`` (default ``name``) is for errors."""
    return to_spd(read_jsp(text, name, filename), Path(filename).name if filename else None)


def import_fjsp(text: str, name: str, filename: str | None = None) -> str:
    """A Brandimarte ``.fjs`` flexible job-shop benchmark as ``.spd`` text."""
    return to_spd(read_fjsp(text, name, filename), Path(filename).name if filename else None)


def import_file(path: str | Path, name: str | None = None) -> str:
    """Import a benchmark file: ``.fjs`` as a flexible job shop, anything else as a job shop.
    Read like a source (regular files only, at most the source size limit; :class:`SpdlError` otherwise)."""
    p = Path(path)
    text = read_source_file(p)
    importer = import_fjsp if p.suffix.lower() == ".fjs" else import_jsp
    return importer(text, name or p.stem, str(path))
