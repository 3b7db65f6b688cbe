"""The coverage map of the mutation run: which test executes which line of symquad/ and codegen/.

Copied into a scratch copy's site folder as ``_symquad_mut_cover`` (no import of the repository
needed, so that every subprocess a test starts can load it from ``PYTHONPATH``) and used two ways:

* as a pytest plugin (``pytest -p _symquad_mut_cover``) in the unmutated scratch copy: each test's
  setup, call and teardown is one *context* named by its node id; lines run outside a test
  (collection, imports) go to the context ``<collect>``;
* from ``sitecustomize`` in every Python subprocess a test starts (the CLI, ``symquad generate``):
  the plugin puts the running test's node id into ``SYMQUAD_MUT_COVER_TEST``, so what a subprocess
  executes is counted for that test too.

Lines executed by module or class bodies (import time: a module constant, a class attribute) are
also collected in ``import``: a mutant there runs every mapped test, since a module imported by
one test is not imported again by the next in the same process.

Each process writes ``<SYMQUAD_MUT_COVER_DIR>/<pid>.json`` = ``{"contexts": {ctx: {file: [line]}},
"import": {file: [line]}, "nodes": [...], "durations": {...}, "failed": [...]}`` at its end
(``nodes`` etc. only from the pytest process).  The tracer is ``sys.settrace`` with a global
function that traces only frames of files under ``SYMQUAD_MUT_ROOT``'s ``symquad/`` and
``codegen/``: no line event is produced for any other code.
"""
import atexit
import json
import os
import sys
import threading

_CO_OPTIMIZED = 0x0001
_ROOT = os.environ.get("SYMQUAD_MUT_ROOT", "")
_OUT = os.environ.get("SYMQUAD_MUT_COVER_DIR", "")
_PREFIXES = tuple(os.path.join(_ROOT, d) + os.sep for d in ("symquad", "codegen")) if _ROOT else ()

_rel_cache: dict = {}
_contexts: dict = {}
_imports: dict = {}
_state = {"ctx": None, "nodes": [], "durations": {}, "failed": [], "done": False}


def _rel(filename):
    r = _rel_cache.get(filename, 0)
    if r == 0:
        r = None
        if filename.startswith(_PREFIXES):
            r = os.path.relpath(filename, _ROOT).replace(os.sep, "/")
        _rel_cache[filename] = r
    return r


def _context(name):
    ctx = _contexts.get(name)
    if ctx is None:
        ctx = _contexts[name] = {}
    _state["ctx"] = ctx


def _global(frame, event, arg):
    rel = _rel(frame.f_code.co_filename)
    if rel is None:
        return None
    module_level = not frame.f_code.co_flags & _CO_OPTIMIZED
    target = _imports.setdefault(rel, set()) if module_level else None

    def local(frame, event, arg, rel=rel, target=target):
        if event == "line":
            ctx = _state["ctx"]
            s = ctx.get(rel)
            if s is None:
                s = ctx[rel] = set()
            s.add(frame.f_lineno)
            if target is not None:
                target.add(frame.f_lineno)
        return local

    return local(frame, "line", None)


def start(context):
    if not _ROOT or not _OUT:
        return
    _context(context)
    sys.settrace(_global)
    threading.settrace(_global)
    atexit.register(dump)


def dump():
    if _state["done"] or not _OUT:
        return
    _state["done"] = True
    sys.settrace(None)
    data = {"contexts": {c: {f: sorted(v) for f, v in files.items()} for c, files in _contexts.items()},
            "import": {f: sorted(v) for f, v in _imports.items()},
            "nodes": _state["nodes"], "durations": _state["durations"], "failed": _state["failed"]}
    os.makedirs(_OUT, exist_ok=True)
    tmp = os.path.join(_OUT, f".{os.getpid()}.tmp")
    with open(tmp, "w") as fh:
        json.dump(data, fh)
    os.replace(tmp, os.path.join(_OUT, f"{os.getpid()}.json"))


def from_site():
    """Called by sitecustomize: trace a subprocess of a test (its node id in the environment)."""
    test = os.environ.get("SYMQUAD_MUT_COVER_TEST")
    if test:
        start(test)


# ---------------------------------------------------------------- the pytest plugin
# loaded by `-p` before any conftest.py, so that what the conftests import is traced too: the
# pytest process is the one with the output folder and no test in its environment
if _OUT and not os.environ.get("SYMQUAD_MUT_COVER_TEST"):
    start("<collect>")


def pytest_collection_modifyitems(session, config, items):
    _state["nodes"] = [it.nodeid for it in items]


def pytest_runtest_setup(item):
    _context(item.nodeid)
    os.environ["SYMQUAD_MUT_COVER_TEST"] = item.nodeid


def pytest_runtest_logreport(report):
    d = _state["durations"]
    d[report.nodeid] = d.get(report.nodeid, 0.0) + report.duration
    if report.failed:
        _state["failed"].append(report.nodeid)
    if report.when == "teardown":
        _context("<collect>")
        os.environ.pop("SYMQUAD_MUT_COVER_TEST", None)


def pytest_sessionfinish(session, exitstatus):
    dump()
