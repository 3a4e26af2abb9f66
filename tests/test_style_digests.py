"""Every catalogue style gives the points it gave when ``tests/data/style_digests.json`` was
written (``tests/style_digests.py`` writes it): refactors of the style code change no style."""

from __future__ import annotations

import json

import pytest
from style_digests import (
    DIGESTS,
    ROOT_SEED,
    ROOTS,
    SAMPLES,
    TOLERANCE_MM,
    digest,
    setup,
    style_points,
)

from hairgraph.hair.styles import CATALOGUE

RECORDED = json.loads(DIGESTS.read_text())


@pytest.fixture(scope="module")
def standard():
    return setup()


def test_digest_file_matches_the_settings():
    assert (RECORDED["roots"], RECORDED["root_seed"], RECORDED["samples"]) == (ROOTS, ROOT_SEED,
                                                                               SAMPLES)
    assert RECORDED["tolerance_mm"] == TOLERANCE_MM
    assert sorted(RECORDED["styles"]) == sorted(CATALOGUE)


@pytest.mark.parametrize("name", sorted(CATALOGUE))
def test_style_points_are_unchanged(standard, name):
    head, sdf, roots = standard
    assert digest(*style_points(name, head, sdf, roots)) == RECORDED["styles"][name], name
