"""Game table, name lookup and HNS."""

import filecmp

import numpy as np
import pytest

from jedi.games import UnknownGameError, canonical_game, games
from jedi.scoring.hns import hns
from tests.helpers import SHARED_BASELINES


def test_26_games_with_reference_scores_and_metadata():
    table = games()
    assert len(table) == 26
    assert table["Breakout"].num_actions == 4 and table["Freeway"].num_actions == 3
    assert table["Seaquest"].shooter and not table["Pong"].shooter
    assert all(g.human > g.random for g in table.values())


@pytest.mark.skipif(not SHARED_BASELINES.is_dir(), reason="shared/baselines not beside the checkout")
def test_shipped_data_is_the_papers_tables():
    from importlib import resources

    data = resources.files("jedi") / "data"
    for src in SHARED_BASELINES.glob("*.csv"):
        assert filecmp.cmp(src, str(data / src.name), shallow=False), src.name


@pytest.mark.parametrize(
    "name, expected",
    [("MsPacman", "MsPacman"), ("mspacman", "MsPacman"), ("ms_pacman", "MsPacman"), ("Ms. Pac-Man", "MsPacman"),
     ("ALE/KungFuMaster-v5", "KungFuMaster"), ("KungFuMasterNoFrameskip-v4", "KungFuMaster"), ("private_eye", "PrivateEye")],
)
def test_canonical_names(name, expected):
    assert canonical_game(name) == expected


def test_unknown_game_suggests_closest():
    with pytest.raises(UnknownGameError, match="did you mean 'Breakout'"):
        canonical_game("Brekout")
    with pytest.raises(UnknownGameError, match="valid names: Boxing"):
        canonical_game("Minecraft")


def test_hns_endpoints_and_arrays():
    assert hns("Breakout", 1.7) == 0.0
    assert hns("Breakout", 30.5) == 1.0
    assert hns("Pong", -20.7 + 2 * (14.6 + 20.7)) == pytest.approx(2.0)
    np.testing.assert_allclose(hns("Boxing", np.array([0.1, 12.1, 24.1])), [0.0, 1.0, 2.0])
