"""The loop's results bit for bit: a fixed set of runs (tests/run_digest.py) against their stored digests.

A change that moves code around (layouts, kernels, the loop's structure) must leave every digest as it is. A change
of the physics or of the numerics changes them on purpose: then run ``python tests/run_digest.py`` and store the new
digests here, saying in the commit why the runs changed.
"""

import pytest

from run_digest import runs, run_digest

DIGESTS = {
    "hexagonal": "9a77f90ab56dfafb81de25cf6d80c5e33042b2ef829f3ce0564d572c50e0609a",
    "cubic": "d5f048b0e31356ac63203682f1f95652386043d71f97063aa0d52e6bec79a564",
    "basset": "da0945fc769e1f70970321c13ad4ecf11605d2f33579ae8d80dbfeae6db64322",
    "wet": "2ed1e5f3b49c51ba274d4af347765c02f77e7210ff441c345f24aafa50443004",
    "fig4_sticks": "66b69ef49db15ac6615a597f4188132f4c96bc2d2e1e94fbd1becc08248d38f2",
    "sand_rolls": "c7428397b7d6d65e673ed7de1c2a85d388c5708892b472508e18495c2998e051",
    "yen_slope": "eb0ce12a8660f80db15aa323aaf634391023bef80c02759fd13b00cf51733540",
    "light_no_magnus": "850a3338362f33bbf75f529fa9f8b4a21e03defd32234631433c4d8bce0f973f",
    "fixed_pocket": "fa4e009c2d20d3d15a1d0c1357ba464a25e2761a5514f49667220602f3c5bc11",
}


@pytest.fixture(scope="module")
def digests():
    return {label: run_digest(run) for label, run in runs()}


@pytest.mark.parametrize("label", sorted(DIGESTS))
def test_runs_are_bitwise_unchanged(digests, label):
    assert digests[label] == DIGESTS[label]


def test_every_case_is_checked(digests):
    assert sorted(digests) == sorted(DIGESTS)
