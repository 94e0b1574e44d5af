"""What the grading process (autograder.supervise) and the student's process (autograder.worker) say to each other.

The grading process writes one spec to the child's stdin, JSON (encode_spec / decode_spec):

    {"nonce", "timeout", "memory_bytes", "user": [uid, gid] or null, "lib", "jobs": [{"key", "submission",
     "tests": [ids], "given": {test id: encoded inputs}}], "hidden_sources": {module: source} (the hidden tests'
     process only)}

The child answers with events, one JSON line each on its results channel (line_encoder / read_event), every line
carrying the run's nonce, a random token only the two processes know:

    {"nonce", "event": READY, "rss_kb"}                  everything the grader needs is loaded, no student code yet
    {"nonce", "event": REFUSED, "kind", "detail"}        the audit hook refused something (autograder.confine)
    {"nonce", "event": START, "key", "test", "limit"}    before a test, or before an import (import_step(exercise))
    {"nonce", "event": RESULT, "key", "test", "status": OK | FAILED | NOT_ATTEMPTED, "message", "output",
     "seconds", "got": encoded data (when OK), "flags": [what the guard noticed], "import_failed"}
    {"nonce", "event": DONE}

OK only means that the test's run() returned: the grading process judges what it returned.
"""

from __future__ import annotations

import json
import secrets
from collections.abc import Callable

NONCE = "nonce"
EVENT = "event"
READY, REFUSED, START, RESULT, DONE = "ready", "refused", "start", "result", "done"
EVENTS = (READY, REFUSED, START, RESULT, DONE)
OK, FAILED, NOT_ATTEMPTED = "ok", "failed", "not_attempted"  # a result's status
STATUSES = (OK, FAILED, NOT_ATTEMPTED)
IMPORT = "import:"  # the test id of a START before an exercise's module is imported: "import:ex06"


def new_nonce() -> str:
    return secrets.token_hex(16)


def import_step(exercise: str) -> str:
    return IMPORT + exercise


def imported_exercise(test_id: str) -> str | None:
    """The exercise whose import a START's test id stands for ("import:ex06" -> "ex06"); None for a test."""
    return test_id[len(IMPORT) :] if test_id.startswith(IMPORT) else None


def encode_spec(spec: dict) -> bytes:
    return json.dumps(spec).encode()


def decode_spec(raw: bytes) -> dict:
    return json.loads(raw)


def line_encoder(nonce: str) -> Callable[..., bytes]:
    """line(event, **fields): one line of the results channel, ASCII JSON that carries the nonce. The encoder is bound
    here, before any submitted code runs, so that patching json later changes nothing a line says."""
    encode = json.JSONEncoder(ensure_ascii=True, separators=(",", ":")).encode
    head, event_key = {NONCE: nonce}, EVENT

    def line(event: str, **fields) -> bytes:
        return (encode({**head, event_key: event, **fields}) + "\n").encode("ascii")

    return line


def read_event(line: bytes, nonce: str) -> dict | None:
    """The event one line of the results channel carries; None when the child did not write it (not JSON, not an
    object, or without the run's nonce)."""
    try:
        event = json.loads(line)
    except (ValueError, RecursionError):
        return None
    return event if isinstance(event, dict) and event.get(NONCE) == nonce else None
