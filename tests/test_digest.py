"""The loop's results bit for bit: a fixed set of runs (tests/run_digest.py) against their stored digests.

A change that moves code around (layouts, kernels, the loop's structure) must leave every digest as it is. A change
of the physics or of the numerics changes them on purpose: then run ``python tests/run_digest.py`` and store the new
digests here, saying in the commit why the runs changed.
"""

import pytest

from run_digest import runs, run_digest

DIGESTS = {
    "hexagonal": "d8885a5eea737e1aa6ac6349d8d4ce1f0c72895b610cbf751e6e7ba11c4c6706",
    "cubic": "d5f048b0e31356ac63203682f1f95652386043d71f97063aa0d52e6bec79a564",
    "basset": "da0945fc769e1f70970321c13ad4ecf11605d2f33579ae8d80dbfeae6db64322",
    "wet": "dc9068990d0d6e05049605a37b26e4cf1f2a72d0cf63c241eed7f8ef208435c0",
    "fig4_sticks": "a18c7801991716cbf40c3f6e54dc214e3b70fad8b475f4eaf85cd005faaf73bc",
    "sand_rolls": "44d4e8fa955abaf38b2cb3764e1a33805c40c5dd70f1523e9c1f422e836ed6a2",
    "yen_slope": "eb0ce12a8660f80db15aa323aaf634391023bef80c02759fd13b00cf51733540",
    "light_no_magnus": "c35085aae7f4a2471db3d7ba9d9911e2c53872b18d71dd446116bc3f1802a092",
    "fixed_pocket": "02b79270248e6f62a5b50413f0c87c39d47ac21afda5fdd1cf3a0c4c52820baf",
}


@pytest.fixture(scope="module")
def digests():
    return {label: run_digest(run) for label, run in runs()}


@pytest.mark.parametrize("label", sorted(DIGESTS))
def test_runs_are_bitwise_unchanged(digests, label):
    assert digests[label] == DIGESTS[label]


def test_every_case_is_checked(digests):
    assert sorted(digests) == sorted(DIGESTS)
