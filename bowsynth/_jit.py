"""Where numba caches the compiled kernels, decided once before any kernel is defined.

numba looks for a writable cache folder in ``NUMBA_CACHE_DIR``, then the
``__pycache__`` next to the source, then a user-wide folder; when none is
writable (a read-only install run by a user without a writable home, a
read-only ``NUMBA_CACHE_DIR``) it raises ``RuntimeError`` at import.  Here the
same search is made first; without a writable place the cache moves to a
private folder under the system's temporary directory (created with mode 0700
and used only if this user owns it), and without that the kernels are compiled
on every start (``CACHE = False``).  Either way a :class:`BowsynthWarning`
says so once.
"""
from __future__ import annotations

import os
import stat
import tempfile
import warnings

import numba
from numba.core import caching

from .errors import BowsynthWarning

_KERNEL_FILE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "_kernels.py")


def _probe():                     # a function of this package for numba's locators to place
    return None


def _locatable(py_file: str) -> bool:
    """Whether one of numba's cache locators finds a writable folder for ``py_file``
    (True when this numba version keeps its locator list elsewhere: numba then decides)."""
    impl = getattr(caching, "CacheImpl", None) or getattr(caching, "_CacheImpl", None)
    if not hasattr(impl, "_locator_classes"):
        return True
    for cls in impl._locator_classes:
        try:
            if cls.from_function(_probe, py_file) is not None:
                return True
        except OSError:
            continue
    return False


def _private_tmp() -> str | None:
    """A cache folder under the temporary directory that only this user can write."""
    uid = os.getuid() if hasattr(os, "getuid") else 0
    path = os.path.join(tempfile.gettempdir(), f"bowsynth-numba-cache-{uid}")
    try:
        os.mkdir(path, 0o700)
    except FileExistsError:
        pass
    except OSError:
        return None
    try:
        st = os.lstat(path)
    except OSError:
        return None
    if not stat.S_ISDIR(st.st_mode) or (hasattr(os, "getuid") and st.st_uid != uid) \
            or st.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
        return None                 # someone else's folder: never load their cache
    return path


def choose_cache() -> bool:
    """Decide where the cache goes (see the module docstring); True when caching is on."""
    if _locatable(_KERNEL_FILE):
        return True
    where = numba.config.CACHE_DIR or "the package folder"
    tmp = _private_tmp()
    if tmp is not None:
        numba.config.CACHE_DIR = tmp
        if _locatable(_KERNEL_FILE):
            warnings.warn(f"numba cannot write its cache in {where}; caching the compiled "
                          f"kernels in {tmp}", BowsynthWarning, stacklevel=2)
            return True
    warnings.warn(f"numba cannot write its cache in {where} nor in a private temporary folder; "
                  "the kernels are compiled on every start (about a minute)", BowsynthWarning,
                  stacklevel=2)
    return False


#: the ``cache`` argument of every ``njit`` of bowsynth
CACHE = choose_cache()
