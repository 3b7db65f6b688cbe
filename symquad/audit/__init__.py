"""``symquad check``: every numbered equation of the thesis (chapters 2–5) verified from its
transcription (``symquad/data/thesis_equations.toml``) against symquad's own derivation.

Modules: :mod:`.engine` (symbol tables, environments, numeric comparison, the transcription
reader), :mod:`.run` (verdicts, JSON), :mod:`.report` (docs/derivation_audit.md), one scope
module per chapter (:mod:`.ch2`, :mod:`.ch3`, :mod:`.ch4`, :mod:`.ch5`) and :mod:`.checks`
(symquad's own consistency checks, the source of ``fail``)."""
from .engine import DEFAULT_TRANSCRIPTION, STATUSES, TranscriptionError, load_transcription
from .run import Audit, as_json, clear_cache, summary

__all__ = ["Audit", "as_json", "summary", "clear_cache", "load_transcription", "DEFAULT_TRANSCRIPTION",
           "STATUSES", "TranscriptionError"]
