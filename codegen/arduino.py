"""``symquad arduino-build``: the generated library's example sketch compiled for the Arduino
Mega 2560 with the real Arduino AVR core (Debian's ``arduino-core-avr``), as the IDE does it.

The compiler commands are the core's own recipes: ``platform.txt`` (``recipe.c.o.pattern``,
``recipe.cpp.o.pattern``, ``recipe.S.o.pattern``, ``recipe.ar.pattern``,
``recipe.c.combine.pattern``, ``recipe.objcopy.hex.pattern``, the size regexes) and the board's
``boards.txt`` entries (``mega`` with ``menu.cpu.atmega2560``), expanded with the IDE's warning
level "all" (``-Wall -Wextra``).  The sketch is turned into C++ the way the IDE does
(``#include <Arduino.h>`` and a ``#line`` directive; it needs no generated prototypes).

One departure: ``WString.cpp`` is left out of the core.  Debian's core 1.8.7 uses
``DECIMAL_DIG``, which avr-gcc 5.4's ``<float.h>`` does not define in C++11 mode, so the file
does not compile (the reason the stock ``arduino-mk``/IDE build fails on Debian 12); nothing
here uses ``String``.

The core archive is cached by the hash of its sources and commands (the IDE caches it too);
the library and the sketch are compiled every time, and every warning is collected: those
from symquad's files (the library's ``src/`` and the sketch) are counted apart.
"""
from __future__ import annotations

import hashlib
import os
import re
import shlex
import subprocess
import tempfile
from pathlib import Path

from . import generate

HARDWARE = Path(os.environ.get("SYMQUAD_ARDUINO_AVR", "/usr/share/arduino/hardware/arduino/avr"))
BOARD = "mega"
CPU = "atmega2560"
IDE_VERSION = "10819"          # -DARDUINO=: the Arduino IDE 1.8.19 that Debian 12 packages
WARNING_LEVEL = "all"
CORE_EXCLUDE = ("WString.cpp",)
APT_HINT = "install the Debian package as root: apt-get install -y arduino-core-avr"


class ArduinoError(RuntimeError):
    pass


def read_properties(path: Path) -> dict[str, str]:
    """``key=value`` lines of an Arduino properties file (``#`` comments, blank lines)."""
    props = {}
    for line in path.read_text(encoding="utf-8").splitlines():
        line = line.strip()
        if not line or line.startswith("#") or "=" not in line:
            continue
        k, v = line.split("=", 1)
        props[k.strip()] = v.strip()
    return props


def expand(text: str, props: dict[str, str], depth: int = 0) -> str:
    """Replace ``{key}`` by its property, recursively (unknown keys are an error)."""
    if depth > 20:
        raise ArduinoError(f"recursive property expansion in {text!r}")

    def sub(m):
        key = m.group(1)
        if key not in props:
            raise ArduinoError(f"platform recipe uses {{{key}}}, which is not defined")
        return expand(props[key], props, depth + 1)
    return re.sub(r"\{([A-Za-z0-9_.\-]+)\}", sub, text)


def board_properties(hardware: Path = HARDWARE) -> dict[str, str]:
    """platform.txt + the board's boards.txt entries (the cpu menu's override the board's)."""
    platform, boards = hardware / "platform.txt", hardware / "boards.txt"
    if not platform.is_file() or not boards.is_file():
        raise ArduinoError(f"no Arduino AVR core at {hardware}: {APT_HINT}")
    props = read_properties(platform)
    b = read_properties(boards)
    for prefix in (f"{BOARD}.", f"{BOARD}.menu.cpu.{CPU}."):
        props.update({k[len(prefix):]: v for k, v in b.items()
                      if k.startswith(prefix) and not k[len(prefix):].startswith("menu.")})
    props.update({
        "compiler.path": "",    # the Debian toolchain is on PATH
        "compiler.warning_flags": props[f"compiler.warning_flags.{WARNING_LEVEL}"],
        "runtime.ide.version": IDE_VERSION,
        "build.arch": "AVR",
        "build.extra_flags": props.get("build.extra_flags", ""),
        "build.core.path": str(hardware / "cores" / props["build.core"]),
        "build.variant.path": str(hardware / "variants" / props["build.variant"]),
    })
    return props


def _run(cmd: list[str], log: list[str]) -> str:
    r = subprocess.run(cmd, capture_output=True, text=True)
    out = r.stdout + r.stderr
    log.append(" ".join(shlex.quote(c) for c in cmd) + ("\n" + out if out else ""))
    if r.returncode != 0:
        raise ArduinoError(f"{cmd[0]} failed ({r.returncode}) on {cmd[-3] if len(cmd) > 3 else ''}:\n{out}")
    return out


def _recipe(props, name: str, **values) -> list[str]:
    return shlex.split(expand(props[name], {**props, **values}))


def _compile(props, src: Path, obj: Path, includes: str, log: list[str]) -> str:
    kind = {".c": "c", ".cpp": "cpp", ".S": "S"}[src.suffix]
    obj.parent.mkdir(parents=True, exist_ok=True)
    return _run(_recipe(props, f"recipe.{kind}.o.pattern", includes=includes,
                        source_file=str(src), object_file=str(obj)), log)


def _cache_dir() -> Path:
    d = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "symquad"
    d.mkdir(parents=True, exist_ok=True)
    return d


def core_archive(props, log: list[str]) -> tuple[Path, list[str]]:
    """The core (minus :data:`CORE_EXCLUDE`) as ``core.a``, cached with the compiler's
    messages; returns both."""
    core = Path(props["build.core.path"])
    srcs = sorted(p for p in core.iterdir() if p.suffix in (".c", ".cpp", ".S")
                  and p.name not in CORE_EXCLUDE)
    includes = f'"-I{core}" "-I{props["build.variant.path"]}"'
    h = hashlib.sha256()
    for k in ("recipe.c.o.pattern", "recipe.cpp.o.pattern", "recipe.S.o.pattern", "recipe.ar.pattern"):
        h.update(expand(props[k], {**props, "includes": includes, "source_file": "",
                                   "object_file": "", "archive_file_path": ""}).encode())
    for p in sorted(core.iterdir()) + sorted(Path(props["build.variant.path"]).iterdir()):
        h.update(p.name.encode() + b"\0" + p.read_bytes())
    archive = _cache_dir() / f"arduino-core-{BOARD}-{h.hexdigest()[:16]}.a"
    messages_file = archive.with_suffix(".log")
    if archive.is_file() and messages_file.is_file():
        return archive, messages_file.read_text(encoding="utf-8").split("\0")
    messages = []
    with tempfile.TemporaryDirectory(prefix="symquad-core-") as d:
        tmp = Path(d) / "core.a"
        for src in srcs:
            obj = Path(d) / (src.name + ".o")
            messages.append(_compile(props, src, obj, includes, log))
            _run(_recipe(props, "recipe.ar.pattern", archive_file_path=str(tmp), object_file=str(obj)), log)
        messages_file.write_text("\0".join(messages), encoding="utf-8")
        os.replace(tmp, archive)
    return archive, messages


def sketch_cpp(ino: Path) -> str:
    """The IDE's preprocessing of a sketch that needs no generated prototypes."""
    return f'#include <Arduino.h>\n#line 1 "{ino}"\n' + ino.read_text(encoding="utf-8")


def _symquad_warnings(text: str, roots: list[Path]) -> list[str]:
    lines = [ln for ln in text.splitlines() if "warning:" in ln]
    return [ln for ln in lines if any(str(r) in ln for r in roots)]


def build(fw_dir: str | Path = generate.DEFAULT_OUT, work_dir: str | Path | None = None,
          hardware: Path = HARDWARE) -> dict:
    """Compile the tree's example sketch with the core; returns sizes and warnings."""
    fw = Path(fw_dir).resolve()
    ino = fw / generate.SKETCH
    lib = generate.src(fw)
    if not ino.is_file() or not lib.is_dir():
        raise ArduinoError(f"{fw}: no {generate.SKETCH} or {generate.SRC_DIR}/: not a generated "
                           "symquad library (run `symquad generate`)")
    props = board_properties(hardware)
    log: list[str] = []
    with tempfile.TemporaryDirectory(prefix="symquad-arduino-") as tmp:
        work = Path(work_dir).resolve() if work_dir else Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        archive, core_msgs = core_archive(props, log)
        includes = " ".join(f'"-I{p}"' for p in (props["build.core.path"], props["build.variant.path"], lib))
        messages, objs = [], []
        cpp = work / "sketch" / (ino.name + ".cpp")
        cpp.parent.mkdir(parents=True, exist_ok=True)
        cpp.write_text(sketch_cpp(ino), encoding="utf-8")
        objs.append(work / "sketch" / (ino.name + ".cpp.o"))
        messages.append(_compile(props, cpp, objs[-1], includes, log))
        for src in sorted(p for p in lib.rglob("*") if p.suffix in (".c", ".cpp", ".S")):
            objs.append(work / "libraries" / generate.LIBRARY_NAME / (src.name + ".o"))
            messages.append(_compile(props, src, objs[-1], includes, log))
        name = ino.stem
        # the combine recipe wants the archive in the build folder, named relative to it
        core_a = work / "core.a"
        core_a.write_bytes(archive.read_bytes())
        vals = dict(build_path=str(work), archive_file="core.a", archive_file_path=str(core_a))
        vals["build.path"] = str(work)
        vals["build.project_name"] = name
        vals["object_files"] = " ".join(f'"{o}"' for o in objs)
        vals["compiler.libraries.ldflags"] = ""
        messages.append(_run(_recipe(props, "recipe.c.combine.pattern", **vals), log))
        _run(_recipe(props, "recipe.objcopy.hex.pattern", **vals), log)
        size = _run(_recipe(props, "recipe.size.pattern", **vals), log)
        flash = sum(int(m.group(1)) for m in re.finditer(props["recipe.size.regex"], size, re.M))
        sram = sum(int(m.group(1)) for m in re.finditer(props["recipe.size.regex.data"], size, re.M))
        text = "\n".join(messages)
        all_warnings = [ln for ln in ("\n".join(core_msgs) + "\n" + text).splitlines() if "warning:" in ln]
        hex_path = work / f"{name}.hex"
        result = {
            "board": f"{props['name'] if 'name' in props else BOARD} ({CPU})",
            "core": str(hardware), "core_excluded": list(CORE_EXCLUDE),
            "sketch": generate.SKETCH,
            "warning_flags": props["compiler.warning_flags"],
            "flash_bytes": flash, "flash_max": int(props["upload.maximum_size"]),
            "sram_bytes": sram, "sram_max": int(props["upload.maximum_data_size"]),
            "warnings": all_warnings,
            "symquad_warnings": _symquad_warnings(text, [lib, ino, cpp]),
            "hex_bytes": len(hex_path.read_bytes()),
            "commands": len(log),
        }
        if work_dir:
            result["elf"], result["hex"] = str(work / f"{name}.elf"), str(hex_path)
    return result
