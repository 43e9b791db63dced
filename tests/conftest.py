"""What every test shares: the companions the tests start keep their LQR designs in the
session's own folder, not in the user's cache (``cli/design_cache.py``)."""

from __future__ import annotations

import os
from collections.abc import Iterator

import pytest


@pytest.fixture(autouse=True, scope="session")
def design_cache(tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    before = os.environ.get("QBALL_FTC_CACHE")
    os.environ["QBALL_FTC_CACHE"] = str(tmp_path_factory.mktemp("design-cache"))
    yield
    if before is None:
        del os.environ["QBALL_FTC_CACHE"]
    else:
        os.environ["QBALL_FTC_CACHE"] = before
