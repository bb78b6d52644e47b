"""Shared fixtures: the stablerl command built beside the module (for checks against
`stablerl run`), and a scratch folder."""

import os
import shutil

import pytest


@pytest.fixture(scope="session")
def stablerl_bin():
    path = os.environ.get("STABLERL_BIN") or shutil.which("stablerl")
    if not path:
        pytest.skip("the stablerl command is not built (set STABLERL_BIN)")
    return path
