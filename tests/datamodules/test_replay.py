"""Episode storage: layout, persistence by lengths + fingerprint, crash safety."""

import subprocess
import sys

import numpy as np
import pytest

from jedi.datamodules.replay import EpisodeReplay, ReplayError
from tests.helpers import fill, frame


def test_episode_layout_keeps_the_final_observation(tmp_path):
    r = EpisodeReplay(tmp_path)
    fill(r, [3, 5])
    assert r.n_steps == 8 and r.n_episodes == 2 and r.n_frames == 10
    np.testing.assert_array_equal(r.lengths, [3, 5])
    ep = r.episode(1)
    assert ep["obs"].shape == (6, 64, 64, 3)
    np.testing.assert_array_equal(ep["obs"][:, 0, 0, 0], [2] * 6)
    np.testing.assert_array_equal(ep["obs"][:, 0, 0, 1], [0, 1, 2, 3, 4, 5])
    np.testing.assert_array_equal(ep["action"], [0, 1, 2, 0, 1])
    np.testing.assert_array_equal(ep["terminated"], [False, False, False, False, True])


def test_add_step_needs_an_open_episode(tmp_path):
    r = EpisodeReplay(tmp_path)
    fill(r, [2])
    with pytest.raises(ReplayError, match="start_episode"):
        r.add_step(0, 0.0, False, False, frame(0, 3))


def test_state_dict_is_small_and_round_trips(tmp_path):
    r = EpisodeReplay(tmp_path)
    fill(r, [40, 60, 7], close_last=False)
    state = r.state_dict()
    assert set(state) == {"n_steps", "n_episodes", "open", "fingerprint", "crc"}
    reopened = EpisodeReplay(tmp_path)
    reopened.load_state_dict(state)
    assert reopened.n_steps == 107 and reopened.n_episodes == 3
    np.testing.assert_array_equal(reopened.lengths, [40, 60, 7])
    np.testing.assert_array_equal(reopened.episode(2)["obs"], r.episode(2)["obs"])
    reopened.add_step(1, 1.0, True, False, frame(2, 8))  # the open episode goes on
    assert reopened.lengths[-1] == 8


def test_data_appended_after_a_checkpoint_is_ignored_on_load(tmp_path):
    r = EpisodeReplay(tmp_path)
    fill(r, [10, 10])
    state = r.state_dict()
    fill(r, [30], base=2)  # collected after the checkpoint, then the process died
    r.flush()
    reopened = EpisodeReplay(tmp_path)
    reopened.load_state_dict(state)
    assert reopened.n_steps == 20 and reopened.n_episodes == 2
    fill(reopened, [5], base=7)  # resumed collection overwrites the stale tail
    np.testing.assert_array_equal(reopened.episode(2)["obs"][:, 0, 0, 0], [8] * 6)
    np.testing.assert_array_equal(reopened.episode(2)["obs"][:, 0, 0, 1], [0, 1, 2, 3, 4, 5])


def test_a_checkpoint_whose_data_was_overwritten_is_refused(tmp_path):
    r = EpisodeReplay(tmp_path)
    fill(r, [10])
    early = r.state_dict()
    fill(r, [10], base=1)
    late = r.state_dict()
    resumed = EpisodeReplay(tmp_path)
    resumed.load_state_dict(early)
    fill(resumed, [10], base=5)  # different data where `late` expects episode 1
    resumed.flush()
    with pytest.raises(ReplayError, match="no longer holds the data"):
        EpisodeReplay(tmp_path).load_state_dict(late)


def test_missing_or_truncated_files_are_refused(tmp_path):
    r = EpisodeReplay(tmp_path)
    fill(r, [10])
    state = r.state_dict()
    (tmp_path / "frames.u8").write_bytes(b"")
    with pytest.raises(ReplayError, match="frames.u8 holds 0 items"):
        EpisodeReplay(tmp_path).load_state_dict(state)


@pytest.mark.parametrize(("name", "offset"), [("frames.u8", 64 * 64 * 3 * 3 + 5), ("action.bin", 8 * 2)])
def test_a_flipped_bit_older_than_the_fingerprinted_tail_is_refused_naming_the_file(tmp_path, name, offset):
    r = EpisodeReplay(tmp_path)
    fill(r, [200, 200])  # 402 frames and 400 steps: frame 3 and step 2 are older than the tails the fingerprint hashes
    state = r.state_dict()
    r.flush()
    with (tmp_path / name).open("r+b") as f:
        f.seek(offset)
        byte = f.read(1)[0]
        f.seek(offset)
        f.write(bytes([byte ^ 1]))
    n = 402 if name == "frames.u8" else 400
    with pytest.raises(ReplayError, match=f"{name}: corrupted: its first {n} items do not match the checkpoint's checksum"):
        EpisodeReplay(tmp_path).load_state_dict(state)


def test_the_checksums_extend_from_the_last_save(tmp_path):
    """Saving after more steps gives the CRC of the whole data, as a fresh replay computes it from scratch."""
    r = EpisodeReplay(tmp_path)
    fill(r, [200] * 20)
    r.state_dict()
    fill(r, [200] * 10, base=20)
    extended = r.state_dict()["crc"]
    fresh = EpisodeReplay(tmp_path)
    fresh.load_state_dict(r.state_dict())  # recomputes every CRC from item 0
    assert fresh.state_dict()["crc"] == extended


def test_frame_shape_mismatch_is_refused(tmp_path):
    EpisodeReplay(tmp_path, frame_shape=(64, 64, 3))
    with pytest.raises(ReplayError, match="does not match"):
        EpisodeReplay(tmp_path, frame_shape=(84, 84, 3))


def test_files_double_as_they_grow_and_their_space_is_allocated(tmp_path):
    r = EpisodeReplay(tmp_path)
    frame_bytes = 64 * 64 * 3
    sizes = []
    for episodes in (1, 35, 82, 82):  # 6, 1791, 5973, 10155 frames
        fill(r, [5] if episodes == 1 else [50] * episodes)
        sizes.append((tmp_path / "frames.u8").stat().st_size // frame_bytes)
    assert sizes == [1024, 2048, 8192, 8192 + (64 << 20) // frame_bytes]  # doubling, then 64 MB at a time
    stat = (tmp_path / "frames.u8").stat()
    assert stat.st_blocks * 512 >= stat.st_size  # allocated, not sparse: a full disk fails the growth, not a write


GROW_UNDER_LIMIT = """
import resource, sys
import subprocess
import sys

import numpy as np
from jedi.datamodules.storage import AppendOnlyArray, StorageFullError
resource.setrlimit(resource.RLIMIT_FSIZE, (2 << 20, 2 << 20))  # files of at most 2 MB
array = AppendOnlyArray(sys.argv[1], np.uint8, (1024,))
array.write(0, np.ones((1000, 1024), np.uint8))  # 1 MB of room
array.write(1000, np.ones((500, 1024), np.uint8))  # 2 MB: fits
try:
    array.write(1500, np.ones((600, 1024), np.uint8))  # 4 MB: over the limit
except StorageFullError as e:
    print(e)
print(array.capacity, int(array.read(slice(0, 1500)).min()))
"""


def test_a_file_that_cannot_grow_is_a_one_line_error_and_keeps_its_items(tmp_path):
    path = tmp_path / "frames.u8"
    done = subprocess.run([sys.executable, "-c", GROW_UNDER_LIMIT, str(path)], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    # one line, and the items written before are kept
    assert done.stdout.splitlines() == [f"{path}: cannot grow the replay file to 4.0 MB (File too large)", "2048 1"]
