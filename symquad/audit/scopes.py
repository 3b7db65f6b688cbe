"""All scopes of the audit, one module per chapter (sections of chapter 5 each their own scope)."""
from . import ch2, ch3, ch4, ch5

SCOPES = {s.id: s for s in (*ch2.SCOPES, *ch3.SCOPES, *ch4.SCOPES, *ch5.SCOPES)}
