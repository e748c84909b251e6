"""The compiled kernels (numba, ``cache=True``).

Numba keys a cached function on its own source file only: a kernel that
calls into another module keeps running the cached machine code of the old
callee after that module is edited.  So on import the kernels' sources are
hashed together and, when the hash differs from the one stored beside the
cache, every cached kernel of this package is dropped and recompiled.
"""

import hashlib
import os
from pathlib import Path

_HERE = Path(__file__).resolve().parent


def _drop_stale_cache(here=_HERE):
    """Remove the cached kernels in ``here/__pycache__`` unless the sources of
    ``here`` hash to the stamp stored there; then store the new stamp."""
    sources = sorted(here.glob("*.py"))
    digest = hashlib.sha256(b"".join(p.read_bytes() for p in sources)).hexdigest()
    cache = here / "__pycache__"
    stamp = cache / "kernels.sha256"
    try:
        if stamp.read_text() == digest:
            return
    except OSError:
        pass
    try:
        cache.mkdir(exist_ok=True)
        for f in cache.iterdir():
            if f.suffix in (".nbi", ".nbc"):
                f.unlink(missing_ok=True)
        tmp = cache / f"kernels.sha256.{os.getpid()}"
        tmp.write_text(digest)
        os.replace(tmp, stamp)
    except OSError:  # a read-only installation: numba then uses its own cache locator
        pass


_drop_stale_cache()

# announce first compilations on stderr (registers a numba event listener)
from . import notice  # noqa: E402,F401
