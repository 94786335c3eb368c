"""The native module builds, imports, and reports the workspace version."""

import re

import porefrac


def test_version_matches_cargo():
    cargo = open(__file__.rsplit("/python/", 1)[0] + "/Cargo.toml").read()
    expected = re.search(r'^version = "([^"]+)"', cargo, re.M).group(1)
    assert porefrac.__version__ == expected
