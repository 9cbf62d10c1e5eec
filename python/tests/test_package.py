"""The installed package is the one built from this checkout."""

import tirefriction


def test_version_matches_the_rust_crate():
    import pathlib
    import re

    cargo = pathlib.Path(__file__).resolve().parents[2] / "Cargo.toml"
    m = re.search(r'^\[workspace\.package\][^\[]*?^version = "([^"]+)"', cargo.read_text(), re.M | re.S)
    assert m is not None
    assert tirefriction.__version__ == m.group(1)
